"""``primitives`` (2D): a hand written down as lists of rigid and soft primitives, for fixtures and rigs.

``params: {rigid: [...], soft: [...]}``, each list of one-key mappings (hand frame, m, rad):

- ``box {center: [x, y], half_size: [hx, hy]}`` with an optional ``angle``: the 2D parts are
  axis-aligned boxes, so ``angle`` must be a multiple of π/2 (within 1e-7 rad); an odd multiple swaps
  the half sizes, exactly;
- ``disc {center: [x, y], radius}``;
- ``capsule {from: [x, y], to: [x, y], radius}``: only axis-aligned capsules (``from`` and ``to`` share
  x or y). Such a capsule is exactly the union of a box (the segment thickened by ``radius`` across)
  and two discs at its ends; a slanted one is not a union of axis-aligned boxes and discs, and is
  rejected rather than approximated. (As for every union of parts, the SDF is exact outside and a
  bound that never overstates the depth inside.)

Sizes and radii may be 0 (that part is then absent: a sweep may start at zero thickness). Every
number inside the lists can be swept by its dotted path, e.g. ``rigid.3.capsule.radius`` or
``soft.0.box.center.1`` (a component of a vector by its index): :meth:`PrimitiveHand.sweepable_paths`
lists them, and ``from_params`` accepts such a dotted key beside ``rigid``/``soft`` as an override of
that one number (so ``{**hand.params(), "rigid.3.capsule.radius": 0.01}`` is the swept hand).
Nothing is swept by default.

The schema machinery (:class:`Field`, :func:`parse_primitives`, :class:`PrimitiveHand`) is shared
with the 3D ``primitives`` hand.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any, Callable, ClassVar, Mapping

import jax.numpy as jnp
import numpy as np

from ..geometry import Parts
from ..spec import Param, ParamError, _is_number
from .base import Hand, pytree_hand

LISTS = ("rigid", "soft")
QUAT_TOLERANCE = 1e-3      # | |q| - 1 | allowed for a box quaternion (then normalised)
RIGHT_ANGLE_TOLERANCE = 1e-7


@dataclasses.dataclass(frozen=True)
class Field:
    """One field of a primitive: ``size`` numbers (1 = a scalar) of kind ``coordinate`` (any finite
    number, m), ``size`` (>= 0 m), ``positive`` (> 0 m), ``quat`` (a unit quaternion ``w x y z``),
    ``axis`` (a non-zero direction) or ``angle`` (rad)."""
    name: str
    size: int
    kind: str
    optional: bool = False

    def allowed(self) -> str:
        what = {"coordinate": "coordinates in metres", "size": "lengths >= 0 in metres",
                "positive": "positive lengths in metres", "quat": "a unit quaternion [w, x, y, z]",
                "axis": "a non-zero direction [x, y, z]", "angle": "an angle in radians"}[self.kind]
        if self.kind in ("quat", "axis"):
            return f"must be {what}"
        if self.size == 1:
            return "must be " + {"coordinate": "a coordinate in metres", "size": "a length >= 0 in metres",
                                 "positive": "a positive length in metres", "angle": "an angle in radians"}[self.kind]
        return f"must be a list of {self.size} {what}"

    def coerce(self, key: str, value: Any):
        """The checked value: a float (size 1) or a list of floats."""
        if self.size == 1:
            ok = _is_number(value)
            nums = [value] if ok else []
        else:
            ok = isinstance(value, (list, tuple)) and len(value) == self.size and all(_is_number(v) for v in value)
            nums = list(value) if ok else []
        if ok and self.kind == "size":
            ok = all(v >= 0 for v in nums)
        if ok and self.kind == "positive":
            ok = all(v > 0 for v in nums)
        if not ok:
            raise ParamError(key, value, self.allowed())
        norm = math.sqrt(sum(float(v) ** 2 for v in nums))
        if self.kind == "axis" and not norm > 0:
            raise ParamError(key, value, "must be a non-zero direction [x, y, z] (the zero vector has none)")
        if self.kind == "quat" and not abs(norm - 1.0) <= QUAT_TOLERANCE:
            raise ParamError(key, value, f"must be a unit quaternion [w, x, y, z] (|q| = {norm:.6g}; "
                                         f"allowed within {QUAT_TOLERANCE:g} of 1)")
        return float(nums[0]) if self.size == 1 else [float(v) for v in nums]


def parse_primitives(params: Mapping | None, schema: Mapping[str, tuple[Field, ...]],
                     entry_check: Callable[[str, str, dict], None], prefix: str = ""):
    """Checked ``(structure, values)`` of a primitives hand.

    ``params``: ``{rigid: [...], soft: [...]}`` plus optional dotted overrides (``rigid.3.capsule.radius:
    0.01``). ``structure`` is a static tuple with one ``(list, kind, ((field, offset, size), ...))`` per
    entry; ``values`` the flat list of every number, in that order. Every error is a ParamError naming
    the dotted key (``prefix + "rigid.3.capsule.radius"``) and what is allowed."""
    params = dict(params or {})
    lists = {}
    for name in LISTS:
        raw = params.pop(name, [])
        if raw is None:
            raw = []
        if not isinstance(raw, (list, tuple)):
            raise ParamError(prefix + name, raw, "must be a list of primitives, each a one-key mapping: "
                             + _kinds_text(schema))
        lists[name] = copy.deepcopy(list(raw))
    overrides = {}
    for key in params:
        if key.split(".")[0] not in LISTS or "." not in key:
            raise ParamError(prefix + key, params[key], "unknown parameter; allowed: rigid, soft, or the dotted "
                             "path of a number inside them (e.g. rigid.0.box.center.2)")
        overrides[key] = params[key]
    structure, values = [], []
    for name in LISTS:
        for i, entry in enumerate(lists[name]):
            key = f"{prefix}{name}.{i}"
            if not (isinstance(entry, Mapping) and len(entry) == 1 and next(iter(entry)) in schema):
                raise ParamError(key, entry, "must be a one-key mapping: " + _kinds_text(schema))
            kind, body = next(iter(entry.items()))
            key = f"{key}.{kind}"
            fields = schema[kind]
            if not isinstance(body, Mapping):
                raise ParamError(key, body, "must be a mapping of " + _fields_text(fields))
            names = [f.name for f in fields]
            for field_name in body:
                if field_name not in names:
                    raise ParamError(f"{key}.{field_name}", body[field_name],
                                     f"unknown field of a {kind}; allowed: {', '.join(names)}")
            lists[name][i] = {kind: dict(body)}
    for path, value in overrides.items():
        _apply_override(lists, schema, path, value, prefix)
    for name in LISTS:
        for i, entry in enumerate(lists[name]):
            kind, body = next(iter(entry.items()))
            key = f"{prefix}{name}.{i}.{kind}"
            layout, checked = [], {}
            for f in schema[kind]:
                if f.name not in body:
                    if f.optional:
                        continue
                    raise ParamError(f"{key}.{f.name}", None, f"is required: {f.name} {f.allowed()}")
                checked[f.name] = f.coerce(f"{key}.{f.name}", body[f.name])
                layout.append((f.name, len(values), f.size))
                values.extend(checked[f.name] if f.size > 1 else [checked[f.name]])
            entry_check(key, kind, checked)
            structure.append((name, kind, tuple(layout)))
    return tuple(structure), values


def _apply_override(lists, schema, path: str, value, prefix: str) -> None:
    bits = path.split(".")
    msg = "is not a number inside the lists; a path is LIST.INDEX.KIND.FIELD[.COMPONENT], e.g. rigid.0.box.center.2"
    try:
        entries = lists[bits[0]]
        index = int(bits[1])
        if not 0 <= index < len(entries) or len(bits) < 4:
            raise ValueError
        kind, body = next(iter(entries[index].items()))
        field = {f.name: f for f in schema[kind]}.get(bits[3])
        if bits[2] != kind or field is None or bits[3] not in body:
            raise ValueError
        if field.size == 1:
            if len(bits) != 4:
                raise ValueError
            body[bits[3]] = value
        else:
            comp = int(bits[4]) if len(bits) == 5 else -1
            vec = body[bits[3]]
            if not (isinstance(vec, (list, tuple)) and 0 <= comp < len(vec)):
                raise ValueError
            body[bits[3]] = [value if j == comp else v for j, v in enumerate(vec)]
    except (ValueError, IndexError, KeyError):
        raise ParamError(prefix + path, value, msg) from None


def _kinds_text(schema) -> str:
    return "; ".join(f"{k} {{{_fields_text(fs)}}}" for k, fs in schema.items())


def _fields_text(fields) -> str:
    return ", ".join(f.name + (" (optional)" if f.optional else "") for f in fields)


def _shortest(x) -> float:
    return float(str(np.float32(x)))


class PrimitiveHand:
    """The shared part of the 2D and 3D primitives hands: a flat float32 ``values`` leaf (every number
    of the lists, so any of them can be traced) and a static ``structure`` saying where each lies."""
    SCHEMA: ClassVar[Mapping[str, tuple[Field, ...]]]
    PARAMS: ClassVar[Mapping[str, Param]]
    SOFT_THICKNESS: ClassVar[str | None] = None
    STATIC: ClassVar[tuple[str, ...]] = ("structure",)

    @classmethod
    def entry_check(cls, key: str, kind: str, fields: dict) -> None:
        """Constraints between the fields of one entry (ParamError naming ``key.FIELD``)."""

    @classmethod
    def from_params(cls, params: Mapping | None, prefix: str = ""):
        structure, values = parse_primitives(params, cls.SCHEMA, cls.entry_check, prefix)
        return cls(values=jnp.asarray(values, jnp.float32).reshape(-1), structure=structure)

    def check(self, prefix: str = "") -> None:
        """Nothing beyond the per-entry checks of ``from_params``."""

    def params(self) -> dict:
        """The lists as a config writes them (numbers as the shortest float32 decimals)."""
        v = np.asarray(self.values)
        out = {name: [] for name in LISTS}
        for name, kind, layout in self.structure:
            body = {}
            for field, offset, size in layout:
                nums = [_shortest(x) for x in v[offset:offset + size]]
                body[field] = nums[0] if size == 1 else nums
            out[name].append({kind: body})
        return out

    def sweepable_paths(self) -> list[str]:
        """The dotted path of every number inside the lists (``rigid.0.box.center.2``,
        ``soft.1.disc.radius``), in storage order."""
        paths = []
        count = {name: 0 for name in LISTS}
        for name, kind, layout in self.structure:
            i = count[name]
            count[name] += 1
            for field, _, size in layout:
                base = f"{name}.{i}.{kind}.{field}"
                paths.extend([base] if size == 1 else [f"{base}.{j}" for j in range(size)])
        return paths

    def sweep_unit(self, path: str) -> str:
        """Unit of the number at dotted ``path``: ``"m"`` (coordinates, sizes), ``"rad"`` (angles) or
        ``""`` (quaternion and axis components)."""
        bits = path.split(".")
        fields = {f.name: f for f in self.SCHEMA.get(bits[2], ())} if len(bits) > 3 else {}
        kind = fields[bits[3]].kind if bits[3:4] and bits[3] in fields else None
        return {"coordinate": "m", "size": "m", "positive": "m", "angle": "rad"}.get(kind, "")

    def value(self, name: str):
        """``rigid`` or ``soft`` as in :meth:`params`, or the number at a dotted path (as a float)."""
        if name in LISTS:
            return self.params()[name]
        paths = self.sweepable_paths()
        if name not in paths:
            raise ParamError(name, None, "is not a number inside the lists; a path is LIST.INDEX.KIND.FIELD"
                             "[.COMPONENT], e.g. rigid.0.box.center.2")
        return _shortest(np.asarray(self.values)[paths.index(name)])

    def with_value(self, path: str, value: float, prefix: str = ""):
        """The hand with the number at ``path`` replaced (checked like ``from_params``)."""
        return type(self).from_params({**self.params(), path: value}, prefix)

    def _entries(self, which: str):
        """``(kind, {field: float32 array})`` of the entries of list ``which`` (traceable)."""
        out = []
        for name, kind, layout in self.structure:
            if name == which:
                out.append((kind, {f: (self.values[o] if s == 1 else self.values[o:o + s]) for f, o, s in layout}))
        return out


def _rows(rows: list, width: int):
    return jnp.stack(rows) if rows else jnp.zeros((0, width), jnp.float32)


SCHEMA_2D = {
    "box": (Field("center", 2, "coordinate"), Field("half_size", 2, "size"), Field("angle", 1, "angle", True)),
    "disc": (Field("center", 2, "coordinate"), Field("radius", 1, "size")),
    "capsule": (Field("from", 2, "coordinate"), Field("to", 2, "coordinate"), Field("radius", 1, "size")),
}


@pytree_hand(static=("structure",))
class Primitives(PrimitiveHand, Hand):
    values: jnp.ndarray
    structure: tuple

    name = "primitives"
    SCHEMA = SCHEMA_2D
    STATIC = ("structure",)
    PARAMS = {
        "rigid": Param("primitives", (), "rigid parts: box {center, half_size, angle}, disc {center, radius}, "
                                         "capsule {from, to, radius} (axis-aligned), hand frame (m, rad)"),
        "soft": Param("primitives", (), "soft parts, the same primitives as rigid"),
    }

    @classmethod
    def entry_check(cls, key: str, kind: str, fields: dict) -> None:
        if kind == "box" and "angle" in fields:
            a = fields["angle"]
            if not abs(a - round(a / (math.pi / 2)) * (math.pi / 2)) <= RIGHT_ANGLE_TOLERANCE:
                raise ParamError(f"{key}.angle", a, "must be a multiple of pi/2: 2D parts are axis-aligned "
                                 "boxes, so a box at another angle cannot be represented")
        if kind == "capsule":
            (x0, y0), (x1, y1) = fields["from"], fields["to"]
            if x0 != x1 and y0 != y1:
                raise ParamError(f"{key}.to", fields["to"], f"must share x or y with from = {fields['from']}: "
                                 "2D parts are axis-aligned boxes and discs, which cover only axis-aligned "
                                 "capsules exactly")

    def _parts(self, which: str) -> Parts:
        boxes, discs = [], []
        for kind, f in self._entries(which):
            if kind == "box":
                h = f["half_size"]
                if "angle" in f:
                    odd = jnp.mod(jnp.round(f["angle"] / (jnp.pi / 2)), 2) == 1
                    h = jnp.where(odd, h[::-1], h)
                boxes.append(jnp.concatenate([f["center"], h]))
            elif kind == "disc":
                discs.append(jnp.concatenate([f["center"], f["radius"][None]]))
            else:
                a, b, r = f["from"], f["to"], f["radius"]
                d = jnp.abs(b - a)
                along_x, along_y = (d[1] == 0) & (d[0] > 0), (d[0] == 0) & (d[1] > 0)
                hx = jnp.where(along_x, d[0] / 2, jnp.where(along_y, r, 0.0))
                hy = jnp.where(along_y, d[1] / 2, jnp.where(along_x, r, 0.0))
                boxes.append(jnp.stack([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, hx, hy]))
                discs.extend([jnp.concatenate([a, r[None]]), jnp.concatenate([b, r[None]])])
        return Parts.make(boxes=_rows(boxes, 4), discs=_rows(discs, 3))

    def rigid_parts(self) -> Parts:
        """The ``rigid`` list, boxes then discs (a capsule gives one box and two discs)."""
        return self._parts("rigid")

    def soft_parts(self) -> Parts:
        """The ``soft`` list, as for :meth:`rigid_parts`."""
        return self._parts("soft")

    def soft_part_thicknesses(self, samples_per_part: int = 400) -> np.ndarray:
        """``[count]`` thickness (m) of every soft part (boxes then discs, as :meth:`soft_parts`; 0 for
        an absent one): the largest distance from its free surface (its boundary outside the rigid
        parts) to the rigid parts, i.e. how far it can be squeezed before the rigid core is reached;
        capped by the part's own thickness (twice its smallest half size or its radius) where no
        rigid part is under it; 0 for a part that lies inside the rigid parts (it never touches
        first). Sampled at ``samples_per_part`` boundary points (host, float64)."""
        from ..geometry import sampling
        rigid, soft = self.rigid_parts(), self.soft_parts()
        boxes, discs = np.asarray(soft.boxes, np.float64), np.asarray(soft.discs, np.float64)
        active = np.asarray(soft.active())
        out = np.zeros(len(boxes) + len(discs))
        for k in np.nonzero(active)[0]:
            if k < len(boxes):
                cx, cy, hx, hy = boxes[k]
                corners = np.array([[cx - hx, cy - hy], [cx + hx, cy - hy],
                                    [cx + hx, cy + hy], [cx - hx, cy + hy]])
                pts = sampling.polyline(corners, 4 * (hx + hy) / samples_per_part)
                own = 2 * min(hx, hy)
            else:
                cx, cy, r = discs[k - len(boxes)]
                pts = sampling.ellipse(r, r, 2 * math.pi * r / samples_per_part) + np.array([cx, cy])
                own = 2 * r
            d = np.asarray(rigid.sdf(jnp.asarray(pts, jnp.float32)), np.float64)   # +inf without rigid parts
            free = d[d > 0]
            out[k] = min(float(free.max()), own) if len(free) else 0.0
        return out

    def mujoco_layout(self, open_factor: float) -> dict:
        """The MJCF layout (the contract of the 2D families' ``mujoco_layout``, see
        :func:`cagejax.sim.model.build_model`) of a fixed hand: one actuated anchor body ``base``
        (0.2 kg, slide joints x and y; the protocol moves the whole hand through it) carrying every
        part, rigid and soft, in the hand frame: boxes ``(cx, cy, hx, hy, soft)``, discs
        ``(cx, cy, r, soft)`` (a capsule is its box and two end discs, exactly as in the SDF parts).
        Nothing opens or closes (``open`` is zero whatever ``open_factor``): the object starts at its
        pose and the fixture holds it or not. Parts of zero size are left out, as are soft parts of
        thickness 0 (inside the rigid parts). ``soft_thickness``: the largest soft part's thickness
        (:meth:`soft_part_thicknesses`; 0 without soft parts), which sets the pad stiffness and the
        hold tolerance."""
        del open_factor                     # a fixed hand does not open
        parts = []
        thick = self.soft_part_thicknesses()
        for soft, group in ((False, self.rigid_parts()), (True, self.soft_parts())):
            boxes, discs = np.asarray(group.boxes, np.float64), np.asarray(group.discs, np.float64)
            active = np.asarray(group.active())
            for k, on in enumerate(active):
                if not on or (soft and not thick[k] > 0):
                    continue
                row = boxes[k] if k < len(boxes) else discs[k - len(boxes)]
                parts.append(tuple(_shortest(x) for x in row) + (soft,))
        base = {"name": "base", "pos": (0.0, 0.0), "open": (0.0, 0.0), "mass": 0.2, "parts": parts}
        return {"anchors": [base],
                "fingers": [], "soft_thickness": float(thick.max()) if len(thick) else 0.0, "floor": False}
