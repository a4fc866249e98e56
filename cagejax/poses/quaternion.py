"""Unit-quaternion arithmetic, written once for every array module.

Convention (MuJoCo's): a rotation is a unit quaternion ``[..., 4]`` = ``[w, x, y, z]``, scalar part first;
``q`` and ``−q`` are the same rotation. Products are Hamilton products: ``multiply(p, q)`` = ``p·q`` is the
rotation ``q`` first, then ``p``; a vector turns as ``R(q) v = q v q⁻¹`` (active, right-handed: a positive
angle about ``z`` takes ``x`` towards ``y``). Angles and rotation vectors are in rad; vectors ``[..., 3]``
keep their own units. Every function is batched over the leading axes (they broadcast).

Every function is pure and takes the array module ``xp`` last: ``numpy`` (the default) for the host's
float64 geometry, which then never goes through JAX, or ``jax.numpy`` in traced code (jit, vmap, grad).
The dtype follows the inputs: constants are Python scalars or made in the input's dtype, so float64 stays
float64 and float32 stays float32. :mod:`cagejax.poses.se3` wraps these with ``jax.numpy`` as its public
``quat_*`` functions.
"""

from __future__ import annotations

import numpy as np


def norm(v, xp=np, axis=-1, keepdims=False):
    """Euclidean norm of ``v`` along ``axis`` whose gradient is 0, not NaN, at ``v = 0`` (same units as ``v``)."""
    sq = xp.sum(v * v, axis=axis, keepdims=keepdims)
    positive = sq > 0
    return xp.where(positive, xp.sqrt(xp.where(positive, sq, 1)), 0)


def multiply(p, q, xp=np):
    """Hamilton product ``p·q`` of quaternions ``[..., 4]`` (``w x y z``): the rotation ``q`` first, then ``p``."""
    p, q = xp.asarray(p), xp.asarray(q)
    pw, px, py, pz = xp.moveaxis(p, -1, 0)
    qw, qx, qy, qz = xp.moveaxis(q, -1, 0)
    return xp.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        -1,
    )


def conjugate(q, xp=np):
    """``[w, −x, −y, −z]``: the inverse of a unit quaternion ``q[..., 4]``."""
    q = xp.asarray(q)
    return q * xp.asarray([1, -1, -1, -1], q.dtype)


def normalize(q, xp=np):
    """``q / |q|`` for ``q[..., 4]``; the identity ``[1, 0, 0, 0]`` where ``|q| = 0``."""
    q = xp.asarray(q)
    n = norm(q, xp, keepdims=True)
    return xp.where(n > 0, q / xp.where(n > 0, n, 1), xp.asarray([1, 0, 0, 0], q.dtype))


def rotate(q, v, xp=np):
    """``R(q) v`` for unit quaternions ``q[..., 4]`` and vectors ``v[..., 3]`` (any units):
    ``v + 2w (u×v) + 2 u×(u×v)``, ``u`` the vector part of ``q``."""
    q, v = xp.asarray(q), xp.asarray(v)
    w, u = q[..., :1], q[..., 1:]
    t = 2 * xp.cross(u, v)
    return v + w * t + xp.cross(u, t)


def to_matrix(q, xp=np):
    """Rotation matrices ``[..., 3, 3]`` of unit quaternions ``q[..., 4]``: ``to_matrix(q) @ v = rotate(q, v)``;
    column ``j`` is the image of the ``j``-th coordinate axis."""
    q = xp.asarray(q)
    w, x, y, z = (q[..., i] for i in range(4))
    rows = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return xp.stack([xp.stack(r, -1) for r in rows], -2)


def from_axis_angle(axis, angle, xp=np):
    """The rotation by ``angle[...]`` (rad, right-handed) about ``axis[..., 3]`` (normalised here; a zero axis
    gives the vector part 0), ``[..., 4]``."""
    axis, angle = xp.asarray(axis), xp.asarray(angle)
    n = norm(axis, xp, keepdims=True)
    axis = axis / xp.where(n > 0, n, 1)
    half = 0.5 * angle[..., None]
    return xp.concatenate([xp.cos(half), xp.sin(half) * axis], -1)


def from_rotvec(v, xp=np):
    """The rotation of rotation vectors ``v[..., 3]`` (axis × angle, rad), ``[..., 4]``; below 1e-9 rad the
    vector part is ``v / 2`` (the limit of ``sin(|v|/2) v / |v|``), so ``v = 0`` gives the identity."""
    v = xp.asarray(v)
    a = xp.sqrt(xp.sum(v * v, -1))
    half = xp.where(a > 1e-9, xp.sin(0.5 * a) / xp.where(a > 1e-9, a, 1.0), 0.5)
    return xp.concatenate([xp.cos(0.5 * a)[..., None], v * half[..., None]], -1)


def between(u, v, xp=np, *, tol=1e-6, half_turn_axis=None):
    """The shortest rotation taking the unit vector ``u[..., 3]`` onto the unit vector ``v[..., 3]`` (not
    normalised here), ``[..., 4]``: by the angle ``∠(u, v)`` about ``u × v``, i.e. ``(1 + u·v, u × v)``
    normalised (equal vectors give the identity). Where ``1 + u·v < tol`` (``v`` within about
    ``√(2 tol)`` rad of ``−u``, where ``u × v`` no longer fixes an axis) it is a half turn about
    ``half_turn_axis[..., 3]`` (a vector ⟂ ``u``, normalised here) or, when that is None, about ``u × e``,
    ``e`` the coordinate axis least aligned with ``u`` (the first of equals)."""
    u, v = xp.broadcast_arrays(xp.asarray(u), xp.asarray(v))
    w = 1 + xp.sum(u * v, -1, keepdims=True)
    if half_turn_axis is None:
        half_turn_axis = xp.cross(u, xp.eye(3, dtype=u.dtype)[xp.argmin(xp.abs(u), -1)])
    half_turn_axis = xp.broadcast_to(xp.asarray(half_turn_axis, u.dtype), u.shape)
    opposite = w[..., 0] < tol
    q = xp.where(opposite[..., None], xp.concatenate([xp.zeros_like(w), half_turn_axis], -1),
                 xp.concatenate([w, xp.cross(u, v)], -1))
    return normalize(q, xp)
