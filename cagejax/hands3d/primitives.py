"""``primitives`` (3D): a hand written down as lists of rigid and soft primitives, for fixtures and rigs.

``params: {rigid: [...], soft: [...]}``, each list of one-key mappings (hand frame, m):

- ``box {center: [x, y, z], half_size: [hx, hy, hz]}``, axis-aligned, or rotated by an optional
  ``quat: [w, x, y, z]`` (the box frame in the hand frame; unit within 1e-3, then normalised; the zero
  quaternion is an error);
- ``sphere {center, radius}``;
- ``capsule {from, to, radius}`` (a ball swept along the segment; ``from == to`` is a ball);
- ``cylinder {from, to, radius}`` (solid, flat caps; ``from`` and ``to`` must differ);
- ``torus {center, axis, major_radius, minor_radius}`` (a ball of ``minor_radius`` swept along the
  circle of ``major_radius`` about ``axis``, any non-zero direction, normalised).

Sizes and radii may be 0 (that part is then absent), ``major_radius`` must be positive. Every number
inside the lists can be swept by its dotted path (``rigid.3.capsule.radius``, ``soft.0.box.center.2``):
:meth:`sweepable_paths` lists them and ``from_params`` takes such a dotted key beside ``rigid``/``soft``
as an override of that number (see :mod:`cagejax.hands.primitives`, which shares the machinery).
Nothing is swept by default.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ..geometry.parts3d import Parts3D
from ..hands.primitives import Field, PrimitiveHand, _rows
from ..spec import Param, ParamError
from .base import Hand3D, pytree_hand

SCHEMA_3D = {
    "box": (Field("center", 3, "coordinate"), Field("half_size", 3, "size"), Field("quat", 4, "quat", True)),
    "sphere": (Field("center", 3, "coordinate"), Field("radius", 1, "size")),
    "capsule": (Field("from", 3, "coordinate"), Field("to", 3, "coordinate"), Field("radius", 1, "size")),
    "cylinder": (Field("from", 3, "coordinate"), Field("to", 3, "coordinate"), Field("radius", 1, "size")),
    "torus": (Field("center", 3, "coordinate"), Field("axis", 3, "axis"), Field("major_radius", 1, "positive"),
              Field("minor_radius", 1, "size")),
}


@pytree_hand(static=("structure",))
class Primitives3D(PrimitiveHand, Hand3D):
    values: jnp.ndarray
    structure: tuple

    name = "primitives"
    SCHEMA = SCHEMA_3D
    STATIC = ("structure",)
    PARAMS = {
        "rigid": Param("primitives", (), "rigid parts: box {center, half_size, quat}, sphere {center, radius}, "
                                         "capsule {from, to, radius}, cylinder {from, to, radius}, "
                                         "torus {center, axis, major_radius, minor_radius}; hand frame (m)"),
        "soft": Param("primitives", (), "soft parts, the same primitives as rigid"),
    }

    @classmethod
    def entry_check(cls, key: str, kind: str, fields: dict) -> None:
        if kind == "cylinder":
            if math.dist(fields["from"], fields["to"]) == 0:
                raise ParamError(f"{key}.to", fields["to"], "must differ from from (a cylinder needs an axis; "
                                 "use a sphere or a capsule for a ball)")

    def _parts(self, which: str) -> Parts3D:
        rows = {k: [] for k in SCHEMA_3D}
        for kind, f in self._entries(which):
            if kind == "box":
                quat = f.get("quat", jnp.array([1.0, 0.0, 0.0, 0.0], jnp.float32))
                rows[kind].append(jnp.concatenate([f["center"], f["half_size"], quat]))
            elif kind == "sphere":
                rows[kind].append(jnp.concatenate([f["center"], f["radius"][None]]))
            elif kind in ("capsule", "cylinder"):
                rows[kind].append(jnp.concatenate([f["from"], f["to"], f["radius"][None]]))
            else:
                rows[kind].append(jnp.concatenate([f["center"], f["axis"], f["major_radius"][None],
                                                   f["minor_radius"][None]]))
        return Parts3D.make(boxes=_rows(rows["box"], 10), spheres=_rows(rows["sphere"], 4),
                            capsules=_rows(rows["capsule"], 7), cylinders=_rows(rows["cylinder"], 7),
                            tori=_rows(rows["torus"], 8))

    def rigid_parts(self) -> Parts3D:
        """The ``rigid`` list, per kind in list order (quaternions and axes normalised)."""
        return self._parts("rigid")

    def soft_parts(self) -> Parts3D:
        """The ``soft`` list, as for :meth:`rigid_parts`."""
        return self._parts("soft")
