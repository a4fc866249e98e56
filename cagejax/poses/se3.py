"""Rigid motions of space: unit quaternions and :class:`SE3` (jit/vmap-able, batch axes broadcast).

Quaternions are ``[..., 4]`` arrays ``[w, x, y, z]`` (MuJoCo's order), unit length; ``q`` and ``−q`` are
the same rotation. ``R(q) p = q p q⁻¹``. The dtype follows the input (float64 stays float64 when JAX's
x64 mode is on); no float32 constants are mixed in. The arithmetic is :mod:`cagejax.poses.quaternion`'s,
run with ``jax.numpy``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from . import quaternion as _q


def quat_multiply(p, q):
    """Hamilton product ``p·q`` of ``[..., 4]`` quaternions (the rotation ``q`` first, then ``p``)."""
    return _q.multiply(p, q, jnp)


def quat_conjugate(q):
    """Conjugate = inverse of a unit quaternion."""
    return _q.conjugate(q, jnp)


def quat_normalize(q):
    """``q / |q|`` (``[1, 0, 0, 0]`` where ``|q| = 0``)."""
    return _q.normalize(q, jnp)


def quat_rotate(q, p):
    """``R(q) p`` for points ``p[..., 3]`` (m): ``p + 2w (v×p) + 2 v×(v×p)``, ``v`` the vector part."""
    return _q.rotate(q, p, jnp)


def quat_from_axis_angle(axis, angle):
    """Rotation by ``angle`` (rad) about ``axis[..., 3]`` (normalised here)."""
    return _q.from_axis_angle(axis, angle, jnp)


def quat_to_matrix(q):
    """Rotation matrices ``[..., 3, 3]`` of unit quaternions ``q[..., 4]`` (``w x y z``). A NumPy array
    gives a NumPy array in its own dtype (the host's float64 geometry); anything else a JAX array."""
    return _q.to_matrix(q, np if isinstance(q, np.ndarray) else jnp)


def quat_angle(p, q):
    """Geodesic distance (rad, in ``[0, π]``) between the rotations ``p`` and ``q``: the angle of
    ``p⁻¹q``, ``2·atan2(|vec(p⁻¹q)|, |w(p⁻¹q)|)`` (the same for ``−q``; stable near 0 and π)."""
    r = quat_multiply(quat_conjugate(p), q)
    return 2 * jnp.arctan2(_q.norm(r[..., 1:], jnp), jnp.abs(r[..., 0]))


def rotation_between(a, b):
    """The shortest rotation (unit quaternion) taking the direction ``a[..., 3]`` to ``b[..., 3]`` (both
    normalised here): by the angle ``∠(a, b)`` about ``a × b``; for opposite directions (``1 + a·b < 1e-6``)
    a half turn about an axis ⟂ ``a`` (:func:`cagejax.poses.quaternion.between`)."""
    a, b = jnp.broadcast_arrays(jnp.asarray(a), jnp.asarray(b))
    a = a / _q.norm(a, jnp, keepdims=True)
    b = b / _q.norm(b, jnp, keepdims=True)
    return _q.between(a, b, jnp)


def rotation_from_z(direction):
    """The shortest rotation taking the z axis to ``direction[..., 3]`` (the pose of a body of revolution
    about z whose axis points along ``direction``)."""
    d = jnp.asarray(direction)
    return rotation_between(jnp.broadcast_to(jnp.asarray([0, 0, 1], d.dtype), d.shape), d)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SE3:
    """A rigid motion of space, ``T p = R(q) p + t``: one parameter array ``pos_quat[..., 7]`` =
    ``[x, y, z (m), w, qx, qy, qz]`` (MuJoCo's ``pos`` then ``quat``). ``a @ b`` composes (``b`` first),
    ``a @ points`` applies."""

    pos_quat: jax.Array

    @staticmethod
    def from_pos_quat(pos, quat) -> "SE3":
        """From ``pos[..., 3]`` (m) and ``quat[..., 4]`` ``[w, x, y, z]`` (normalised here)."""
        pos, quat = jnp.asarray(pos), quat_normalize(quat)
        shape = jnp.broadcast_shapes(pos.shape[:-1], quat.shape[:-1])
        return SE3(jnp.concatenate([jnp.broadcast_to(pos, shape + (3,)), jnp.broadcast_to(quat, shape + (4,))], -1))

    @staticmethod
    def identity(batch_shape: tuple[int, ...] = (), dtype=None) -> "SE3":
        return SE3(jnp.zeros(batch_shape + (7,), dtype).at[..., 3].set(1))

    @property
    def translation(self) -> jax.Array:
        return self.pos_quat[..., :3]

    @property
    def quat(self) -> jax.Array:
        return self.pos_quat[..., 3:]

    def apply(self, points) -> jax.Array:
        """``R p + t`` for ``points[..., 3]`` (m); batch axes broadcast with the pose's."""
        return quat_rotate(self.quat, points) + self.translation

    def compose(self, other: "SE3") -> "SE3":
        """``self ∘ other``: ``other`` applied first."""
        return SE3(jnp.concatenate([self.apply(other.translation), quat_multiply(self.quat, other.quat)], -1))

    def inverse(self) -> "SE3":
        qi = quat_conjugate(self.quat)
        return SE3(jnp.concatenate([-quat_rotate(qi, self.translation), qi], -1))

    def __matmul__(self, other):
        return self.compose(other) if isinstance(other, SE3) else self.apply(other)

    def normalize(self) -> "SE3":
        """The same pose with the quaternion re-normalised and ``w ≥ 0`` (a canonical sign)."""
        q = quat_normalize(self.quat)
        q = jnp.where(q[..., :1] < 0, -q, q)
        return SE3(jnp.concatenate([self.translation, q], -1))

    def rotation_matrix(self) -> jax.Array:
        return quat_to_matrix(self.quat)

    def as_matrix(self) -> jax.Array:
        """Homogeneous matrices ``[..., 4, 4]``."""
        r = self.rotation_matrix()
        top = jnp.concatenate([r, self.translation[..., None]], -1)
        bottom = jnp.broadcast_to(jnp.asarray([0, 0, 0, 1], r.dtype), r.shape[:-2] + (1, 4))
        return jnp.concatenate([top, bottom], -2)
