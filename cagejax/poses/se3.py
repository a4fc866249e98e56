"""Rigid motions of space: unit quaternions and :class:`SE3` (jit/vmap-able, batch axes broadcast).

Quaternions are ``[..., 4]`` arrays ``[w, x, y, z]`` (MuJoCo's order), unit length; ``q`` and ``−q`` are
the same rotation. ``R(q) p = q p q⁻¹``. The dtype follows the input (float64 stays float64 when JAX's
x64 mode is on); no float32 constants are mixed in.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np


def _safe_norm(v, axis=-1, keepdims=False):
    """Euclidean norm whose gradient is 0, not NaN, at ``v = 0``."""
    sq = jnp.sum(v * v, axis=axis, keepdims=keepdims)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1)), 0)


def quat_multiply(p, q):
    """Hamilton product ``p·q`` of ``[..., 4]`` quaternions (the rotation ``q`` first, then ``p``)."""
    p, q = jnp.asarray(p), jnp.asarray(q)
    pw, px, py, pz = jnp.moveaxis(p, -1, 0)
    qw, qx, qy, qz = jnp.moveaxis(q, -1, 0)
    return jnp.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        -1,
    )


def quat_conjugate(q):
    """Conjugate = inverse of a unit quaternion."""
    q = jnp.asarray(q)
    return q * jnp.asarray([1, -1, -1, -1], q.dtype)


def quat_normalize(q):
    """``q / |q|`` (``[1, 0, 0, 0]`` where ``|q| = 0``)."""
    q = jnp.asarray(q)
    n = _safe_norm(q, keepdims=True)
    ident = jnp.zeros_like(q).at[..., 0].set(1)
    return jnp.where(n > 0, q / jnp.where(n > 0, n, 1), ident)


def quat_rotate(q, p):
    """``R(q) p`` for points ``p[..., 3]`` (m): ``p + 2w (v×p) + 2 v×(v×p)``, ``v`` the vector part."""
    q, p = jnp.asarray(q), jnp.asarray(p)
    w, v = q[..., :1], q[..., 1:]
    t = 2 * jnp.cross(v, p)
    return p + w * t + jnp.cross(v, t)


def quat_from_axis_angle(axis, angle):
    """Rotation by ``angle`` (rad) about ``axis[..., 3]`` (normalised here)."""
    axis, angle = jnp.asarray(axis), jnp.asarray(angle)
    n = _safe_norm(axis, keepdims=True)
    axis = axis / jnp.where(n > 0, n, 1)
    half = 0.5 * angle[..., None]
    return jnp.concatenate([jnp.cos(half), jnp.sin(half) * axis], -1)


def quat_to_matrix(q):
    """Rotation matrices ``[..., 3, 3]`` of unit quaternions ``q[..., 4]`` (``w x y z``). A NumPy array
    gives a NumPy array in its own dtype (the host's float64 geometry); anything else a JAX array."""
    xp = np if isinstance(q, np.ndarray) else jnp
    q = xp.asarray(q)
    w, x, y, z = (q[..., i] for i in range(4))
    rows = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return xp.stack([xp.stack(r, -1) for r in rows], -2)


def quat_angle(p, q):
    """Geodesic distance (rad, in ``[0, π]``) between the rotations ``p`` and ``q``: the angle of
    ``p⁻¹q``, ``2·atan2(|vec(p⁻¹q)|, |w(p⁻¹q)|)`` (the same for ``−q``; stable near 0 and π)."""
    r = quat_multiply(quat_conjugate(p), q)
    return 2 * jnp.arctan2(_safe_norm(r[..., 1:]), jnp.abs(r[..., 0]))


def rotation_between(a, b):
    """The shortest rotation (unit quaternion) taking the direction ``a[..., 3]`` to ``b[..., 3]``: by the
    angle ``∠(a, b)`` about ``a × b``; for opposite directions a half turn about an axis ⟂ ``a``."""
    a, b = jnp.broadcast_arrays(jnp.asarray(a), jnp.asarray(b))
    a = a / _safe_norm(a, keepdims=True)
    b = b / _safe_norm(b, keepdims=True)
    # q = (1 + a·b, a × b) normalised is the half-angle form of the rotation a → b
    w = 1 + jnp.sum(a * b, -1, keepdims=True)
    v = jnp.cross(a, b)
    # a → −a: a half turn about the coordinate axis least aligned with a, made ⟂ a
    e = jnp.eye(3, dtype=a.dtype)[jnp.argmin(jnp.abs(a), -1)]
    perp = jnp.cross(a, e)
    opposite = w[..., 0] < 1e-6
    q = jnp.where(opposite[..., None], jnp.concatenate([jnp.zeros_like(w), perp], -1), jnp.concatenate([w, v], -1))
    return quat_normalize(q)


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
