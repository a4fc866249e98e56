"""Signed distance functions (SDFs) in pure JAX, for 3D points, and the rigid motions they need.

Conventions (as in :mod:`cagejax.geometry.sdf`): every SDF maps points ``p[..., 3]`` (metres) to
``[...]`` (metres), negative inside, positive outside, zero on the boundary, and is 1-Lipschitz.
Functions marked *exact* return the true Euclidean signed distance; a *bound* is a 1-Lipschitz function
with the sign of the exact SDF that vanishes exactly on the boundary. Such a bound never overstates the
distance: for ``p`` outside and ``s`` its nearest boundary point, ``0 < f(p) <= f(s) + |p - s| = d(p)``
(likewise inside), so ``|bound| <= |exact|`` everywhere, which is all the certified cell classes need.

Every primitive has a form on separate coordinate arrays (``*_xyz``; XLA:CPU runs such elementwise code
several times faster than code on a trailing axis of size 3) and a ``p[..., 3]`` wrapper.

Rotations are unit quaternions ``[w, x, y, z]`` (MuJoCo's order); a pose is ``(pos[3], quat[4])`` and
maps body points ``b`` to world points ``R(quat) b + pos``.

Norms are "safe": a zero vector has norm 0 with a finite (zero) gradient, so autodiff never sees a NaN
(e.g. at a sphere's centre or on a capsule's axis).
"""

from __future__ import annotations

import jax.numpy as jnp

from ..poses.se3 import quat_conjugate, quat_multiply, quat_normalize, quat_to_matrix  # noqa: F401 (re-exported)

Array = jnp.ndarray


# --- safe norms ----------------------------------------------------------------------------------

def _safe_sqrt(sq: Array) -> Array:
    pos = sq > 0.0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def norm2(x: Array, y: Array) -> Array:
    """``|(x, y)|`` with a zero gradient at the origin."""
    return _safe_sqrt(x * x + y * y)


def norm3(x: Array, y: Array, z: Array) -> Array:
    """``|(x, y, z)|`` with a zero gradient at the origin."""
    return _safe_sqrt(x * x + y * y + z * z)


def safe_norm(v: Array) -> Array:
    """Euclidean norm over the last axis (size 3) with a zero gradient at ``v = 0``."""
    return norm3(v[..., 0], v[..., 1], v[..., 2])


# --- quaternions and poses -----------------------------------------------------------------------

# the quaternion algebra is cagejax.poses' (imported above); the two rotations of points by a matrix

def quat_rotate(q: Array, v: Array) -> Array:
    """``R(q) v`` for unit ``q[..., 4]`` and ``v[..., 3]`` (broadcasting)."""
    return jnp.einsum("...ij,...j->...i", quat_to_matrix(q), v)


def quat_rotate_inverse(q: Array, v: Array) -> Array:
    """``R(q)ᵀ v``."""
    return jnp.einsum("...ji,...j->...i", quat_to_matrix(q), v)


def apply_pose(pos: Array, quat: Array, p: Array) -> Array:
    """World coordinates ``R(quat) p + pos`` of body points ``p[..., 3]``."""
    return quat_rotate(quat, p) + pos


def apply_inverse_pose(pos: Array, quat: Array, p: Array) -> Array:
    """Body coordinates ``R(quat)ᵀ (p − pos)`` of world points ``p[..., 3]``."""
    return quat_rotate_inverse(quat, p - pos)


def transformed(sdf, pos: Array, quat: Array):
    """The SDF of the body ``sdf`` placed at pose ``(pos, quat)`` (exact if ``sdf`` is: rigid motions
    preserve distances)."""
    return lambda p: sdf(apply_inverse_pose(pos, quat, p))


# --- primitives ----------------------------------------------------------------------------------

def sphere_xyz(x: Array, y: Array, z: Array, radius: Array) -> Array:
    """Exact SDF of the ball of ``radius`` centred at the origin."""
    return norm3(x, y, z) - radius


def box_xyz(x: Array, y: Array, z: Array, hx: Array, hy: Array, hz: Array) -> Array:
    """Exact SDF of the axis-aligned box ``|x| <= hx, |y| <= hy, |z| <= hz``."""
    qx, qy, qz = jnp.abs(x) - hx, jnp.abs(y) - hy, jnp.abs(z) - hz
    outside = norm3(jnp.maximum(qx, 0.0), jnp.maximum(qy, 0.0), jnp.maximum(qz, 0.0))
    return outside + jnp.minimum(jnp.maximum(jnp.maximum(qx, qy), qz), 0.0)


def segment_distance_xyz(x, y, z, a, b):
    """Distance from the points to the segment ``a[3] → b[3]`` (exact; a point if ``a = b``)."""
    ex, ey, ez = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1], b[..., 2] - a[..., 2]
    wx, wy, wz = x - a[..., 0], y - a[..., 1], z - a[..., 2]
    ee = ex * ex + ey * ey + ez * ez
    t = jnp.clip((wx * ex + wy * ey + wz * ez) / jnp.maximum(ee, 1e-30), 0.0, 1.0)
    return norm3(wx - t * ex, wy - t * ey, wz - t * ez)


def capsule_xyz(x, y, z, a, b, radius):
    """Exact SDF of the capsule of ``radius`` around the segment ``a[3] → b[3]``."""
    return segment_distance_xyz(x, y, z, a, b) - radius


def _axial_radial(x, y, z, c, u):
    """Axial coordinate ``t = (p − c)·u`` and distance ``ρ`` from the axis through ``c`` along the unit
    vector ``u``, computed from the perpendicular component (accurate near the axis)."""
    wx, wy, wz = x - c[..., 0], y - c[..., 1], z - c[..., 2]
    t = wx * u[..., 0] + wy * u[..., 1] + wz * u[..., 2]
    rho = norm3(wx - t * u[..., 0], wy - t * u[..., 1], wz - t * u[..., 2])
    return t, rho


def axis_frame(a: Array, b: Array):
    """Midpoint, unit direction and half length of the segment ``a → b``; the direction is ``+z`` for a
    segment of length 0."""
    d = b - a
    length = safe_norm(d)
    zero = length <= 0
    u = jnp.where(zero[..., None], jnp.array([0.0, 0.0, 1.0], d.dtype),
                  d / jnp.where(zero, 1.0, length)[..., None])
    return 0.5 * (a + b), u, 0.5 * length


def cylinder_z_xyz(x, y, z, radius, half_height):
    """Exact SDF of the solid cylinder ``x² + y² <= radius², |z| <= half_height`` (flat caps): a body of
    revolution, so the exact SDF is the 2D box SDF in the meridian half-plane ``(ρ, z)``."""
    qr, qz = norm2(x, y) - radius, jnp.abs(z) - half_height
    return norm2(jnp.maximum(qr, 0.0), jnp.maximum(qz, 0.0)) + jnp.minimum(jnp.maximum(qr, qz), 0.0)


def cylinder_xyz(x, y, z, a, b, radius):
    """Exact SDF of the solid cylinder of ``radius`` with flat caps through ``a[3]`` and ``b[3]``."""
    c, u, h = axis_frame(a, b)
    t, rho = _axial_radial(x, y, z, c, u)
    qr, qz = rho - radius, jnp.abs(t) - h
    return norm2(jnp.maximum(qr, 0.0), jnp.maximum(qz, 0.0)) + jnp.minimum(jnp.maximum(qr, qz), 0.0)


def torus_z_xyz(x, y, z, major_radius, minor_radius):
    """Exact SDF of the solid torus about the z axis: points within ``minor_radius`` of the circle of
    ``major_radius`` in the plane z = 0 (a ball swept along that circle). ``|(ρ − R, z)|`` is the
    distance to the circle, so the value is exact outside; inside it is exact when
    ``minor_radius <= major_radius`` (the normal discs of the circle do not reach the axis) and a
    bound for a self-intersecting torus."""
    return norm2(norm2(x, y) - major_radius, z) - minor_radius


def torus_xyz(x, y, z, center, axis, major_radius, minor_radius):
    """SDF of the solid torus with ``center[3]`` and unit ``axis[3]`` (exact as :func:`torus_z_xyz`)."""
    t, rho = _axial_radial(x, y, z, center, axis)
    return norm2(rho - major_radius, t) - minor_radius


def tube_z_xyz(x, y, z, inner_radius, outer_radius, half_height):
    """Exact SDF of the hollow cylinder (open tube) ``inner <= ρ <= outer, |z| <= half_height``: in the
    meridian half-plane a rectangle, so the 2D box SDF of ``(ρ − mid, z)`` is exact."""
    mid, half = 0.5 * (inner_radius + outer_radius), 0.5 * (outer_radius - inner_radius)
    qr, qz = jnp.abs(norm2(x, y) - mid) - half, jnp.abs(z) - half_height
    return norm2(jnp.maximum(qr, 0.0), jnp.maximum(qz, 0.0)) + jnp.minimum(jnp.maximum(qr, qz), 0.0)


def segment_distance_2d(u, v, u0, v0, u1, v1):
    """Distance from the points ``(u, v)`` to the planar segment ``(u0, v0) → (u1, v1)`` (exact). With
    ``u = ρ`` and ``v = z`` it is the distance in a meridian half-plane, used for the exact interior of
    bodies of revolution: the 3D distance from a point to a surface of revolution equals the 2D
    distance from its ``(ρ, z)`` to the meridian curve, because ``|P − Q|² = (ρ − ρ')² + (z − z')²
    + 2ρρ'(1 − cos Δφ)`` is least at ``Δφ = 0``."""
    eu, ev = u1 - u0, v1 - v0
    wu, wv = u - u0, v - v0
    t = jnp.clip((wu * eu + wv * ev) / jnp.maximum(eu * eu + ev * ev, 1e-30), 0.0, 1.0)
    return norm2(wu - t * eu, wv - t * ev)


def ellipsoid_bound_xyz(x, y, z, a, b, c):
    """A 1-Lipschitz signed bound for the ellipsoid ``(x/a)² + (y/b)² + (z/c)² <= 1``.

    ``f(p) = m (|D⁻¹p| − 1)`` with ``D = diag(a, b, c)``, ``m = min(a, b, c)``. Proof of the bound:
    ``p ↦ |D⁻¹p|`` is a norm with Lipschitz constant ``‖D⁻¹‖ = 1/m``, so ``f`` is 1-Lipschitz;
    ``f = 0`` exactly on the ellipsoid's surface, ``f < 0`` inside and ``f > 0`` outside. Hence (module
    docstring) ``|f| <= |exact SDF|``: it never overstates the distance. Conversely
    ``|f| >= (m / M) |exact SDF|`` with ``M = max(a, b, c)``: write ``p = λ e`` with ``e`` on the
    surface; then ``|f(p)| = m |λ − 1|`` while the distance to the surface is at most
    ``|p − e| = |λ − 1| |e| <= |λ − 1| M``. It is exact for a sphere.
    """
    m = jnp.minimum(jnp.minimum(a, b), c)
    return m * (norm3(x / a, y / b, z / c) - 1.0)


def sphere(p: Array, radius: Array) -> Array:
    return sphere_xyz(p[..., 0], p[..., 1], p[..., 2], radius)


def box(p: Array, half_size: Array, quat: Array | None = None, center: Array | None = None) -> Array:
    """Exact SDF of the box with ``half_size[3]`` centred at ``center`` (default origin) and rotated by
    the unit quaternion ``quat`` (box frame → this frame; default identity)."""
    if center is not None:
        p = p - center
    if quat is not None:
        p = quat_rotate_inverse(quat, p)
    return box_xyz(p[..., 0], p[..., 1], p[..., 2], half_size[..., 0], half_size[..., 1], half_size[..., 2])


def capsule(p: Array, a: Array, b: Array, radius: Array) -> Array:
    return capsule_xyz(p[..., 0], p[..., 1], p[..., 2], a, b, radius)


def cylinder(p: Array, a: Array, b: Array, radius: Array) -> Array:
    return cylinder_xyz(p[..., 0], p[..., 1], p[..., 2], a, b, radius)


def torus(p: Array, major_radius: Array, minor_radius: Array, center: Array | None = None,
          axis: Array | None = None) -> Array:
    """Exact SDF of a solid torus (axis z through the origin unless ``center``/``axis`` are given)."""
    if center is None and axis is None:
        return torus_z_xyz(p[..., 0], p[..., 1], p[..., 2], major_radius, minor_radius)
    center = jnp.zeros(3, p.dtype) if center is None else center
    axis = jnp.array([0.0, 0.0, 1.0], p.dtype) if axis is None else axis
    return torus_xyz(p[..., 0], p[..., 1], p[..., 2], center, axis, major_radius, minor_radius)


def ellipsoid_bound(p: Array, radii: Array) -> Array:
    return ellipsoid_bound_xyz(p[..., 0], p[..., 1], p[..., 2], radii[..., 0], radii[..., 1], radii[..., 2])


# --- combinators ---------------------------------------------------------------------------------
# Inputs are SDF values (exact or bounds). ``A, B`` the shapes, ``a, b`` their values at a point.

def union(*values: Array) -> Array:
    """``min``: the union. Exact outside the union when the inputs are exact there (the distance to a
    union is the least distance to a member); inside it is a bound (the distance to the union's
    complement is at least the distance to any member's complement)."""
    out = values[0]
    for v in values[1:]:
        out = jnp.minimum(out, v)
    return out


def intersection(*values: Array) -> Array:
    """``max``: the intersection. Exact inside when the inputs are exact (the complement of ``A ∩ B`` is
    the union of the complements); outside a bound (``A ∩ B ⊂ A``)."""
    out = values[0]
    for v in values[1:]:
        out = jnp.maximum(out, v)
    return out


def difference(a: Array, b: Array) -> Array:
    """``max(a, −b)``: ``A`` minus ``B`` = ``A ∩ complement(B)``, so as for :func:`intersection`: exact
    inside, a bound outside."""
    return jnp.maximum(a, -b)
