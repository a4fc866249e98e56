"""Signed distance functions (SDFs) in pure JAX, for 2D points.

Conventions: every SDF maps points ``p[..., 2]`` (metres) to ``[...]`` (metres), negative inside,
positive outside, zero on the boundary, and is 1-Lipschitz. Functions marked *exact* return the true
Euclidean signed distance; the others (union interiors, the ellipse) return a *bound*: a 1-Lipschitz
function with the right sign that vanishes on the boundary, hence ``|bound| <= |exact|`` everywhere.
The certified cell classes of :mod:`cagejax.cspace` need nothing more than that.

Combinators act on SDF values (``union(a, b) = min(a, b)`` …) or on functions (``transformed``).
Norms are "safe" (finite gradients at the origin) so that optax refinement never sees a NaN.
"""

from __future__ import annotations

from typing import Callable

import jax.numpy as jnp
from jax import lax

Array = jnp.ndarray
SDF = Callable[[Array], Array]


def safe_norm(v: Array, axis: int = -1) -> Array:
    """Euclidean norm with a finite (zero) gradient at ``v = 0``. For the short coordinate axes of
    points (2 or 3) it adds components explicitly: XLA:CPU's reductions are much slower than
    elementwise code."""
    n = v.shape[axis]
    if n <= 4:
        comps = [jnp.take(v, i, axis=axis) for i in range(n)]
        sq = comps[0] * comps[0]
        for c in comps[1:]:
            sq = sq + c * c
    else:
        sq = jnp.sum(v * v, axis=axis)
    pos = sq > 0.0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def apply_pose(pose: Array, p: Array) -> Array:
    """World coordinates of body points ``p[..., 2]`` for pose ``[x, y, theta]``."""
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    return jnp.stack([c * p[..., 0] - s * p[..., 1] + pose[0], s * p[..., 0] + c * p[..., 1] + pose[1]], -1)


def apply_inverse_pose(pose: Array, p: Array) -> Array:
    """Body coordinates of world points ``p[..., 2]`` for pose ``[x, y, theta]``."""
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    dx, dy = p[..., 0] - pose[0], p[..., 1] - pose[1]
    return jnp.stack([c * dx + s * dy, -s * dx + c * dy], -1)


# --- primitives --------------------------------------------------------------------------------
# Each primitive is implemented on separate coordinate arrays (``*_xy``): XLA:CPU runs such
# elementwise code several times faster than code on a trailing axis of size 2. The ``p[..., 2]``
# forms are thin wrappers.

def _norm_xy(x: Array, y: Array) -> Array:
    sq = x * x + y * y
    pos = sq > 0.0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def disc_xy(x: Array, y: Array, radius: Array) -> Array:
    """Exact SDF of a disc of ``radius`` centred at the origin."""
    return _norm_xy(x, y) - radius


def box_xy(x: Array, y: Array, hx: Array, hy: Array) -> Array:
    """Exact SDF of the axis-aligned box ``|x| <= hx, |y| <= hy``."""
    qx, qy = jnp.abs(x) - hx, jnp.abs(y) - hy
    return _norm_xy(jnp.maximum(qx, 0.0), jnp.maximum(qy, 0.0)) + jnp.minimum(jnp.maximum(qx, qy), 0.0)


def polygon_xy(px: Array, py: Array, vertices: Array) -> Array:
    """Exact SDF of a simple polygon with ``vertices[N, 2]`` (either orientation).

    The magnitude is the distance to the nearest edge, the sign comes from the crossing-number rule.
    A ``lax.scan`` over the edges keeps every step elementwise over the points (any number of
    vertices, one square root per point).
    """
    edges = jnp.concatenate([vertices, jnp.roll(vertices, -1, axis=0)], 1)

    def body(carry, e):
        dmin, inside = carry
        ax, ay, bx, by = e[0], e[1], e[2], e[3]
        ex, ey = bx - ax, by - ay
        wx, wy = px - ax, py - ay
        t = jnp.clip((wx * ex + wy * ey) / jnp.maximum(ex * ex + ey * ey, 1e-30), 0.0, 1.0)
        dx, dy = wx - t * ex, wy - t * ey
        dmin = jnp.minimum(dmin, dx * dx + dy * dy)
        crosses = (ay > py) != (by > py)
        x_at = ax + (py - ay) * ex / jnp.where(ey == 0.0, 1.0, ey)
        return (dmin, inside ^ (crosses & (px < x_at))), None

    init = (jnp.full(px.shape, jnp.inf, px.dtype), jnp.zeros(px.shape, bool))
    (dmin, inside), _ = lax.scan(body, init, edges)
    pos = dmin > 0
    d = jnp.where(pos, jnp.sqrt(jnp.where(pos, dmin, 1.0)), 0.0)
    return jnp.where(inside, -d, d)


def ellipse_bound_xy(x: Array, y: Array, a: Array, b: Array) -> Array:
    """A 1-Lipschitz signed bound for the ellipse ``(x/a)^2 + (y/b)^2 <= 1``.

    ``min(a, b) * (r - 1)`` with ``r = |(x/a, y/b)|``: its gradient has norm
    ``min(a, b) * |(x/a^2, y/b^2)| / r <= 1``, it vanishes exactly on the ellipse and has the sign of
    the exact SDF, so ``|bound| <= |exact|``. It is exact for a circle; for an elongated ellipse it
    underestimates the distance near the ends of the major axis by at most the factor ``b/a``.
    """
    return jnp.minimum(a, b) * (_norm_xy(x / a, y / b) - 1.0)


def ring(p: Array, inner_radius: Array, outer_radius: Array) -> Array:
    """Exact SDF of an annulus ``inner_radius <= |p| <= outer_radius``."""
    mid = 0.5 * (inner_radius + outer_radius)
    return jnp.abs(safe_norm(p) - mid) - 0.5 * (outer_radius - inner_radius)


def disc(p: Array, radius: Array) -> Array:
    return disc_xy(p[..., 0], p[..., 1], radius)


def box(p: Array, half_size: Array) -> Array:
    """Exact SDF of the axis-aligned box with ``half_size = [hx, hy]``."""
    return box_xy(p[..., 0], p[..., 1], half_size[..., 0], half_size[..., 1])


def polygon(p: Array, vertices: Array) -> Array:
    return polygon_xy(p[..., 0], p[..., 1], vertices)


def ellipse_bound(p: Array, a: Array, b: Array) -> Array:
    return ellipse_bound_xy(p[..., 0], p[..., 1], a, b)


# --- combinators -------------------------------------------------------------------------------

def union(*values: Array) -> Array:
    """Union of shapes given by SDF values: exact outside, a bound inside."""
    out = values[0]
    for v in values[1:]:
        out = jnp.minimum(out, v)
    return out


def intersection(*values: Array) -> Array:
    """Intersection of shapes given by SDF values: exact inside, a bound outside."""
    out = values[0]
    for v in values[1:]:
        out = jnp.maximum(out, v)
    return out


def difference(a: Array, b: Array) -> Array:
    """Shape ``a`` minus shape ``b`` (SDF values): a bound."""
    return jnp.maximum(a, -b)


def transformed(sdf: SDF, pose: Array) -> SDF:
    """The SDF of the body ``sdf`` placed at ``pose = [x, y, theta]`` (exact if ``sdf`` is)."""
    return lambda p: sdf(apply_inverse_pose(pose, p))
