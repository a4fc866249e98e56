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


def rotation(theta: Array) -> Array:
    """2x2 rotation matrix (or a batch ``[..., 2, 2]``) for angle ``theta`` (rad)."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)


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

def disc(p: Array, radius: Array) -> Array:
    """Exact SDF of a disc of ``radius`` centred at the origin."""
    return safe_norm(p) - radius


def ring(p: Array, inner_radius: Array, outer_radius: Array) -> Array:
    """Exact SDF of an annulus ``inner_radius <= |p| <= outer_radius``."""
    mid = 0.5 * (inner_radius + outer_radius)
    return jnp.abs(safe_norm(p) - mid) - 0.5 * (outer_radius - inner_radius)


def box(p: Array, half_size: Array) -> Array:
    """Exact SDF of the axis-aligned box ``|x| <= hx, |y| <= hy`` (``half_size = [hx, hy]``)."""
    q = jnp.abs(p) - half_size
    outside = safe_norm(jnp.maximum(q, 0.0))
    inside = jnp.minimum(jnp.maximum(q[..., 0], q[..., 1]), 0.0)
    return outside + inside


def polygon(p: Array, vertices: Array) -> Array:
    """Exact SDF of a simple polygon with ``vertices[N, 2]`` (either orientation).

    The magnitude is the distance to the nearest edge, the sign comes from the crossing-number rule.
    A ``lax.scan`` over the edges keeps every step elementwise over the points (fast on CPU, any
    number of vertices, one square root per point).
    """
    px, py = p[..., 0], p[..., 1]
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


def ellipse_bound(p: Array, a: Array, b: Array) -> Array:
    """A 1-Lipschitz signed bound for the ellipse ``(x/a)^2 + (y/b)^2 <= 1``.

    ``min(a, b) * (r - 1)`` with ``r = |(x/a, y/b)|``: its gradient has norm
    ``min(a, b) * |(x/a^2, y/b^2)| / r <= 1``, it vanishes exactly on the ellipse and has the sign of
    the exact SDF, so ``|bound| <= |exact|``. It is exact for a circle; for an elongated ellipse it
    underestimates the distance near the ends of the major axis by at most the factor ``b/a``.
    """
    r = safe_norm(jnp.stack([p[..., 0] / a, p[..., 1] / b], -1))
    return jnp.minimum(a, b) * (r - 1.0)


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
