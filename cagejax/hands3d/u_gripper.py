"""``u_gripper`` (paper IV-B): two U-shaped fingers hanging from a palm plate, optionally two straight ones.

Hand frame: the palm is a plate (box) whose bottom face is ``z = 0``, ``palm_thickness`` thick, covering
the fingers' roots: ``|x| <= width/2 + link_radius``, ``|y| <= max(u_span/2, side_offset) + link_radius``
(``side_offset`` only counts with four fingers). The fingers hang down (−z); all rigid links are rods of
radius ``link_radius``, fixed to each other (the paper's "fixing joints").

Each U finger ``s = ±1`` (right, left) has
- a stem: a cylinder on the vertical line ``x = s·width/2, y = 0`` from the palm (``z = 0``) down to
  ``z = −finger_length``;
- a base bar: a capsule along y from ``(s·width/2, −u_span/2, −finger_length)`` to
  ``(s·width/2, +u_span/2, −finger_length)``; the capsule's end balls fill the corners where the prongs
  join, and it covers the stem's bottom cap, so the finger's parts meet without gaps;
- two prongs: cylinders in the plane ``z = −finger_length`` at ``y = ±u_span/2``, from the bar's axis
  ``x = s·width/2`` towards the other finger to their flat tips at ``x = s·(width/2 − prong_length)``.

So the U lies horizontally at the stem's foot and opens towards the other finger. Between the two
fingers' prong tips (tip face to tip face, along x) the gap is exactly ``width − 2·prong_length``; between
the stems' surfaces it is ``width − 2·link_radius``; the two prongs of one finger leave
``u_span − 2·link_radius`` between them. The four-finger variant adds two straight fingers, cylinders on
the vertical lines ``(0, ±side_offset)`` from ``z = 0`` down to ``z = −finger_length`` (flat ends), to close
the sides; no collision check is made between them and the prongs (keep ``side_offset`` clear of the
prong tips; overlapping parts are simply a union).

Soft parts: each rigid link carries a coaxial foam rod of radius ``soft_radius`` over the same extent
(stems, prongs and side fingers cylinders, base bars capsules, as for the rigid parts); with
``soft_radius <= link_radius`` the foam lies inside the rod and never touches first; 0 removes it.

Defaults (m) are those of a small gripper like the paper's simulated one: 4 mm steel rods with 3 mm of
foam (``soft_radius`` 7 mm), fingers 8 cm long, U bars 4 cm across with 1.5 cm prongs, side fingers
2 cm off the axis, a 1 cm palm plate; two fingers. Swept: ``width`` (distance between the two stem
axes).
"""

from __future__ import annotations

import jax.numpy as jnp

from ..geometry.parts3d import Parts3D
from ..spec import Param, ParamError
from .base import Hand3D, pytree_hand


@pytree_hand(static=("fingers",))
class UGripper(Hand3D):
    fingers: int
    width: jnp.ndarray
    finger_length: jnp.ndarray
    u_span: jnp.ndarray
    prong_length: jnp.ndarray
    link_radius: jnp.ndarray
    soft_radius: jnp.ndarray
    side_offset: jnp.ndarray
    palm_thickness: jnp.ndarray

    name = "u_gripper"
    SOFT_THICKNESS = "soft_radius"      # the foam rods' radius bounds their squeeze
    STATIC = ("fingers",)
    PARAMS = {
        "fingers": Param("count", 2, "number of fingers: 2 (U fingers) or 4 (plus two straight ones)", minimum=2),
        "width": Param("length", doc="distance between the two U fingers' stem axes, along x (m)"),
        "finger_length": Param("length", 0.08, "stem length from the palm down to the U's plane (m)"),
        "u_span": Param("length", 0.04, "length of each U's base bar along y, axis to axis (m)"),
        "prong_length": Param("length", 0.015, "inward reach of each prong from the bar's axis to its tip (m)"),
        "link_radius": Param("length", 0.004, "radius of every rigid rod (m)"),
        "soft_radius": Param("nonneg_length", 0.007, "radius of the foam rod around every link (m)"),
        "side_offset": Param("length", 0.02, "distance of the straight fingers from the x axis (m; 4 fingers)"),
        "palm_thickness": Param("length", 0.01, "palm plate thickness above z = 0 (m)"),
    }

    def check(self, prefix: str = "") -> None:
        v = self.value
        if self.fingers not in (2, 4):
            raise ParamError(prefix + "fingers", self.fingers, "must be 2 or 4")
        w, r = v("width"), v("link_radius")
        for key, limit, text in (("prong_length", w / 2, "width/2 (the prongs of the two fingers would meet)"),
                                 ("link_radius", w / 2, "width/2 (the stems would touch)"),
                                 ("soft_radius", w / 2, "width/2 (the two stems' foam would overlap)")):
            if not v(key) < limit:
                raise ParamError(prefix + key, v(key), f"must be less than {text} = {limit:g}")
        if not v("u_span") > 2 * r:
            raise ParamError(prefix + "u_span", v("u_span"),
                             f"must be greater than 2 link_radius = {2 * r:g} (a U's prongs would touch)")
        if self.fingers == 4 and not r < v("side_offset"):
            raise ParamError(prefix + "side_offset", v("side_offset"),
                             f"must be greater than link_radius = {r:g} (the side fingers would touch)")

    def links(self, radius) -> tuple[jnp.ndarray, jnp.ndarray]:
        """``(capsules[2, 7], cylinders[6 or 8, 7])`` rows of the links with rods of ``radius``: the two
        base bars (right, left); the stems (right, left), the prongs (right −y, right +y, left −y,
        left +y) and, with four fingers, the side fingers (−y, +y)."""
        w2, h, u2, p = self.width / 2, -self.finger_length, self.u_span / 2, self.prong_length
        z = jnp.zeros_like(w2)
        r = jnp.broadcast_to(radius, w2.shape)

        def row(a, b):
            return jnp.stack([*a, *b, r])

        bars, cyl = [], []
        for s in (1.0, -1.0):
            bars.append(row((s * w2, -u2, h), (s * w2, u2, h)))
            cyl.append(row((s * w2, z, z), (s * w2, z, h)))
        for s in (1.0, -1.0):
            for t in (-1.0, 1.0):
                cyl.append(row((s * w2, t * u2, h), (s * (w2 - p), t * u2, h)))
        if self.fingers == 4:
            for t in (-1.0, 1.0):
                cyl.append(row((z, t * self.side_offset, z), (z, t * self.side_offset, h)))
        return jnp.stack(bars), jnp.stack(cyl)

    def rigid_parts(self) -> Parts3D:
        """The palm plate (one box) and the rods of radius ``link_radius`` (see :meth:`links`)."""
        z = jnp.zeros_like(self.width)
        half_y = self.u_span / 2 if self.fingers == 2 else jnp.maximum(self.u_span / 2, self.side_offset)
        palm = jnp.stack([z, z, self.palm_thickness / 2, self.width / 2 + self.link_radius,
                          half_y + self.link_radius, self.palm_thickness / 2, z + 1, z, z, z])
        bars, cyl = self.links(self.link_radius)
        return Parts3D.make(boxes=palm[None], capsules=bars, cylinders=cyl)

    def soft_parts(self) -> Parts3D:
        """The foam rods: :meth:`links` with radius ``soft_radius`` (inactive when it is 0)."""
        bars, cyl = self.links(self.soft_radius)
        on = self.soft_radius > 0
        return Parts3D.make(capsules=bars, cylinders=cyl, capsule_active=jnp.broadcast_to(on, (2,)),
                            cylinder_active=jnp.broadcast_to(on, (cyl.shape[0],)))
