"""The motion bound of a cell of poses (SE(2) and SE(3) alike).

A cell is a box of translations (half-widths ``h``, m) times a set of rotations within geodesic radius
``α`` (rad) of its centre rotation ``R_c``. For a pose ``(R, t)`` of the cell and a body point ``p`` with
``|p| ≤ ρ``: ``|(R p + t) − (R_c p + t_c)| ≤ |t − t_c| + |R_c⁻¹R p − p|``. The first term is at most the
half-diagonal ``|h|``; ``R_c⁻¹R`` turns by an angle ``φ ≤ α`` about some axis, which moves ``p`` along a
chord of length ``2 r sin(φ/2) ≤ 2ρ sin(α/2)`` (``r ≤ ρ`` its distance from the axis). Hence

    δ = |h| + 2ρ·sin(min(α, π)/2)  (m),

with ``α ≥ π`` (every rotation) giving ``2ρ``. In 2D ``α`` is half the θ width. ``2ρ sin(α/2) ≤ ρα``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def rotation_factor(rotation_radius):
    """``κ = 2 sin(min(α, π)/2)``: the most a rotation within geodesic radius ``α`` (rad) moves a point,
    per metre of its distance from the rotation's centre (2 once ``α ≥ π``). NumPy, or ``jax.numpy``
    for a JAX array."""
    xp = jnp if isinstance(rotation_radius, jax.Array) else np
    return 2 * xp.sin(0.5 * xp.minimum(xp.asarray(rotation_radius), xp.pi))


def motion_bound(translation_half_widths, rotation_radius, radius):
    """δ (m): how far any point within ``radius`` (m) of the body's origin can be from where the cell's
    centre pose puts it, for a cell of translation half-widths ``translation_half_widths[..., d]`` (m) and
    rotations within geodesic radius ``rotation_radius`` (rad) of the centre's; arguments broadcast.
    NumPy (float64) on the host; ``jax.numpy`` when any argument is a JAX array (inside a kernel)."""
    args = (translation_half_widths, rotation_radius, radius)
    xp = jnp if any(isinstance(a, jax.Array) for a in args) else np
    h = xp.asarray(translation_half_widths)
    return xp.sqrt(xp.sum(h * h, axis=-1)) + xp.asarray(radius) * rotation_factor(xp.asarray(rotation_radius))
