"""YAML configs → :class:`~cagejax.caging.Scene`, with validation that names file, key and value.

Keys (docs/contracts.md)::

    name: fig4_cross_parallel_gripper     # optional; default: the file's stem
    description: free text                # optional
    expect: grasp                         # optional: the documented verdict (tests check it)
    object: {shape: cross, params: {size: 0.04, thickness: 0.012}, pose: [x, y, theta]}
    hand:   {type: parallel_gripper, params: {width: 0.05, ...}, pose: [x, y, phi]}
    grid:   {resolution: [nx, ny, ntheta], coarse_levels: 2, max_refinements: 6,
             sample_spacing: null, tolerance: 1e-4, max_cells: 2097152, max_seconds: 60}
    sweep:  {width: {start: 0.04, stop: 0.06, num: 21}, pad_thickness: [0.004, 0.006]}   # optional
    candidates: {controls: 3, control_margin: 0.001}   # optional: the negative controls (cagejax.candidates)

A 3D object (``object.shape`` in :data:`cagejax.shapes3d.SHAPES_3D`, each checked by
:func:`cagejax.caging3d.check3d`) takes a 3D hand (:data:`cagejax.hands3d.HANDS_3D`; the object's
dimension decides which ``primitives`` family is meant) and 3D poses and grid::

    object: {shape: sphere, params: {radius: 0.02}, pose: {pos: [x, y, z], quat: [w, x, y, z]}}
    hand:   {type: primitives, params: {rigid: [...], soft: [...]}, pose: {pos: [...], quat: [...]}}
    grid:   {resolution: [nx, ny, nz], coarse_levels: 2, max_refinements: 2, tolerance: 1e-4,
             max_cells: 4000000, max_seconds: 60, rotation_base: null, rotation_levels: null,
             sample_spacing: null, wall_zone: null, hand_spacing: null}

(``quat`` optional, unit within 1e-3 and then normalised.) A 3D ``sweep`` takes the hand's scalar
parameters (``width`` of a ``u_gripper``; ``theta1``, ``theta2`` of a ``finger_hand``, in rad) and the
offsets ``pose_x``, ``pose_y``, ``pose_z`` (m); every point is validated (the hand's own ranges, the
object's centre inside the box a check covers). ``verify`` is validated as in 2D; ``refine`` is refused
(the optax refinement works on 2D scenes only).

Every problem raises :class:`ConfigError` (one line: ``FILE: KEY = VALUE: what is allowed``); unknown
keys are errors, never ignored. ``--set KEY=VALUE`` overrides use dotted keys and YAML values.
"""

from __future__ import annotations

import copy
import math
import os
from typing import Any

import numpy as np
import yaml

from .caging import VERDICTS, GridSpec, Scene, available_memory, finest_cells, memory_estimate, prepare, target_grid
from .hands import HANDS
from .hands3d import HANDS_3D
from .shapes import SHAPES
from .shapes3d import SHAPES_3D
from .spec import ParamError


class ConfigError(ValueError):
    """A user mistake in a config: the message names the file, the key, the value and what is allowed."""

    def __init__(self, source: str, key: str, value: Any, allowed: str):
        self.source, self.key, self.value, self.allowed = source, key, value, allowed
        shown = "(missing)" if value is None else repr(value)
        super().__init__(f"{source}: {key} = {shown}: {allowed}" if key else f"{source}: {allowed}")


# The largest |x| or |y| of ``hand.pose`` (m). The check never uses the hand pose (it works in the hand
# frame), but its world-frame outputs (escape witness, plots) are the hand pose plus hand-frame values
# in float64: at |x| = 1e6 m their rounding is 1e6 · 2⁻⁵³ ≈ 1e-10 m per operation, a thousandth of the
# check's own float32 rounding allowance (~1e-7 m); far beyond it (1e9 m: 1e-7 m) the world outputs
# would err as much as the certificate allows. No robot works a thousand km from its frame's origin,
# so a larger value is taken for a unit mistake.
MAX_HAND_OFFSET = 1e6

# Boundary sample spacing limits, as multiples of the object's circumradius ρ. Above ρ the sampling
# slack h/2 of the certificate exceeds half the object's own size: no contact closer than that is
# ever certified free, and a disc is sampled by fewer than 2π points — answers would be unknown or
# meaningless. Below 2πρ / 1e6 the object has more than a million samples and every configuration
# costs a million SDF evaluations per part (a 64³ grid would take hours).
MAX_SPACING_RADII = 1.0
MIN_SPACING_RADII = 2 * math.pi / 1e6

_TOP = {"name", "description", "expect", "object", "hand", "grid", "sweep", "verify", "refine", "candidates"}
_OBJECT = {"shape", "params", "pose"}
_HAND = {"type", "params", "pose"}
_GRID = {"resolution", "coarse_levels", "max_refinements", "sample_spacing", "max_cells", "tolerance", "max_seconds"}


def read(path: str) -> dict:
    """The raw mapping of a YAML config file (ConfigError if unreadable or not a mapping)."""
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except FileNotFoundError:
        raise ConfigError(path, "", None, "no such file") from None
    except OSError as e:
        raise ConfigError(path, "", None, f"cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(path, "", None, f"not valid YAML{where}: {getattr(e, 'problem', e)}") from None
    if not isinstance(data, dict):
        raise ConfigError(path, "", None, "must be a YAML mapping with keys object, hand, grid")
    return data


def apply_overrides(data: dict, overrides: list[str], source: str) -> dict:
    """``data`` with ``KEY=VALUE`` overrides applied (dotted keys, YAML values)."""
    data = copy.deepcopy(data)
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(source, item, None, "an override must look like KEY=VALUE, e.g. hand.params.width=0.05")
        key, text = item.split("=", 1)
        key = key.strip()
        if not key or any(not p.strip() for p in key.split(".")):
            what = "the key before '=' is missing" if not key else f"key {key!r} has an empty part"
            raise ConfigError(source, "--set", item, f"{what}: an override must look like KEY=VALUE with a dotted "
                                                     "key, e.g. hand.params.width=0.05")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(source, key, text, "the value is not valid YAML") from None
        parts = key.split(".")
        if parts[0] == "sweep" and len(parts) > 2:    # a swept name may be a dotted path (rigid.3.box.center.0)
            tail = parts[-1:] if parts[-1] in ("start", "stop", "num") else []
            parts = ["sweep", ".".join(parts[1:len(parts) - len(tail)])] + tail
        node = data
        for i, p in enumerate(parts):
            if isinstance(node, list):                # an entry of a list (a primitives hand's parts), by index
                if not (p.isdigit() and int(p) < len(node)):
                    raise ConfigError(source, ".".join(parts[:i + 1]), value, f"{'.'.join(parts[:i])} is a list "
                                      f"of {len(node)}: index it with 0 to {len(node) - 1}")
                p = int(p)
            if i == len(parts) - 1:
                node[p] = value
                break
            nxt = node[p] if isinstance(node, list) else node.get(p)
            if nxt is None:
                nxt = {}
                node[p] = nxt
            if not isinstance(nxt, (dict, list)):
                raise ConfigError(source, ".".join(parts[:i + 1]), nxt, "is not a mapping, cannot set a key inside it")
            node = nxt
    return data


def _pose(source, key, value, default):
    if value is None:
        return default
    ok = isinstance(value, (list, tuple)) and len(value) == 3 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise ConfigError(source, key, value, "must be [x, y, theta] (m, m, rad)")
    return tuple(float(v) for v in value)


def _mapping(source, key, value, allowed_keys):
    if value is None:
        value = {}
    if not isinstance(value, dict):
        raise ConfigError(source, key, value, f"must be a mapping with keys {', '.join(sorted(allowed_keys))}")
    for k in value:
        if k not in allowed_keys:
            raise ConfigError(source, f"{key}.{k}" if key else k, value[k],
                              f"unknown key; allowed: {', '.join(sorted(allowed_keys))}")
    return value


def _positive(source: str, key: str, v, allowed: str) -> float:
    """``v`` as a positive, finite float (a YAML 1.1 string such as ``1e-4``, no dot, accepted), else a
    :class:`ConfigError` naming ``key`` and saying ``allowed``."""
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0:
        raise ConfigError(source, key, v, allowed)
    return float(v)


def _caps(source: str, g: dict, d) -> dict:
    """``grid.tolerance`` (m) and ``grid.max_seconds`` (s) of a grid mapping ``g`` (defaults from the
    spec ``d``): positive, finite numbers."""
    return {k: _positive(source, f"grid.{k}", g.get(k, getattr(d, k)),
                         "must be a positive, finite number" + (" (m)" if k == "tolerance" else " (s)"))
            for k in ("tolerance", "max_seconds")}


def _int(source, key, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(source, key, value, f"must be an integer >= {minimum}")
    return value


def _grid(source, g: dict) -> GridSpec:
    d = GridSpec()
    levels = _int(source, "grid.coarse_levels", g.get("coarse_levels", d.coarse_levels), 0)
    res = g.get("resolution", list(d.resolution))
    f = 2 ** levels
    if not (isinstance(res, (list, tuple)) and len(res) == 3 and all(
            isinstance(n, int) and not isinstance(n, bool) and n >= 4 * f and n % f == 0 for n in res[:2])
            and isinstance(res[2], int) and not isinstance(res[2], bool) and res[2] >= 1):
        raise ConfigError(source, "grid.resolution", res,
                          f"must be [nx, ny, ntheta]: nx, ny multiples of 2^coarse_levels = {f} and >= {4 * f}, "
                          "ntheta an integer >= 1")
    spacing = g.get("sample_spacing", d.sample_spacing)
    if spacing is not None and (isinstance(spacing, bool) or not isinstance(spacing, (int, float))
                                or not math.isfinite(spacing) or not spacing > 0):
        raise ConfigError(source, "grid.sample_spacing", spacing,
                          "must be a positive, finite length in metres, or null (auto)")
    return GridSpec(
        resolution=tuple(res),
        coarse_levels=levels,
        max_refinements=_int(source, "grid.max_refinements", g.get("max_refinements", d.max_refinements), 0),
        sample_spacing=None if spacing is None else float(spacing),
        max_cells=_int(source, "grid.max_cells", g.get("max_cells", d.max_cells), 1024),
        **_caps(source, g, d),
    )


def verify_spec(data: dict | None, source: str = "<config>"):
    """The config's ``verify:`` protocol (:class:`cagejax.sim.VerifySpec`; defaults where absent)."""
    from .sim.spec import parse_verify
    try:
        return parse_verify((data or {}).get("verify"))
    except ParamError as e:
        raise ConfigError(source, e.key, e.value, e.allowed) from None


def candidates_spec(data: dict | None, source: str = "<config>") -> dict:
    """The config's ``candidates:`` settings as keyword arguments of :func:`cagejax.candidates.pick`
    (``controls``, ``margin`` m; defaults where absent)."""
    from .candidates import parse
    try:
        return parse((data or {}).get("candidates"))
    except ParamError as e:
        raise ConfigError(source, e.key, e.value, e.allowed) from None


def refine_spec(data: dict | None, source: str = "<config>", hand_cls=None):
    """The config's ``refine:`` settings (:class:`cagejax.refinement.RefineSpec`; defaults where absent);
    with ``hand_cls``, parameter names are checked against the hand family too."""
    from .refinement import parse_refine
    try:
        return parse_refine((data or {}).get("refine"), hand_cls)
    except ParamError as e:
        raise ConfigError(source, e.key, e.value, e.allowed) from None


def _shape_and_hand(source, obj: dict, hand: dict, shape_cls, hand_cls):
    """The object's shape and the hand from their ``params`` (ConfigError naming the key)."""
    try:
        params = obj.get("params")
        if params is not None and not isinstance(params, dict):
            raise ParamError("params", params, "must be a mapping of shape parameters")
        shape = shape_cls.from_params(params, prefix="object.params.")
        hparams = hand.get("params")
        if hparams is not None and not isinstance(hparams, dict):
            raise ParamError("hand.params", hparams, "must be a mapping of hand parameters")
        return shape, hand_cls.from_params(hparams, prefix="hand.params.")
    except ParamError as e:
        key = e.key if e.key.startswith(("object.", "hand.")) else f"object.{e.key}"
        raise ConfigError(source, key, e.value, e.allowed) from None


def _check_sweep_keys(source, data: dict, hand) -> None:
    """ConfigError unless the config's ``sweep:`` (if any) names sweepable parameters of ``hand``."""
    if "sweep" not in data:
        return
    from .sweeps import parse_sweep
    try:
        parse_sweep(data["sweep"], hand)
    except ParamError as e:
        raise ConfigError(source, e.key, e.value, e.allowed) from None


def scene_from_dict(data: dict, source: str = "<config>", name: str | None = None) -> Scene:
    """Validate a config mapping and build its scene."""
    _mapping(source, "", data, _TOP)
    obj = _mapping(source, "object", data.get("object"), _OBJECT)
    hand = _mapping(source, "hand", data.get("hand"), _HAND)
    if obj.get("shape") in SHAPES_3D:         # the object's dimension decides (both have a primitives hand)
        return _scene_3d(data, source, name, obj, hand)
    grid = _mapping(source, "grid", data.get("grid"), _GRID)

    shape_name = obj.get("shape")
    if shape_name not in SHAPES:
        raise ConfigError(source, "object.shape", shape_name,
                          f"unknown shape; allowed: {', '.join(SHAPES)} (2D), {', '.join(SHAPES_3D)} (3D)")
    hand_name = hand.get("type")
    if hand_name not in HANDS:
        if hand_name in HANDS_3D:
            raise ConfigError(source, "hand.type", hand_name, f"a 3D hand cannot hold the 2D object {shape_name!r}; "
                              f"2D hands: {', '.join(HANDS)}")
        raise ConfigError(source, "hand.type", hand_name, f"unknown hand; allowed: {', '.join(HANDS)}")
    shape, hand_obj = _shape_and_hand(source, obj, hand, SHAPES[shape_name], HANDS[hand_name])
    _check_sweep_keys(source, data, hand_obj)        # checked here too: a typo never passes silently
    if "verify" in data:
        verify_spec(data, source)
    if "refine" in data:
        refine_spec(data, source, type(hand_obj))
    candidates_spec(data, source)
    grid_spec = _grid(source, grid)
    rho = shape.circumradius()
    h = grid_spec.sample_spacing
    if h is not None and not MIN_SPACING_RADII * rho <= h <= MAX_SPACING_RADII * rho:
        raise ConfigError(source, "grid.sample_spacing", h,
                          f"must lie between {MIN_SPACING_RADII * rho:.3g} m (a million boundary samples) and "
                          f"the object's circumradius {rho:.4g} m (coarser samples cannot resolve its shape), "
                          "or be null (auto)")
    hand_pose = _pose(source, "hand.pose", hand.get("pose"), (0.0, 0.0, 0.0))
    if max(abs(hand_pose[0]), abs(hand_pose[1])) > MAX_HAND_OFFSET:
        raise ConfigError(source, "hand.pose", list(hand_pose),
                          f"|x| and |y| must be at most {MAX_HAND_OFFSET:g} m: world-frame outputs computed so far "
                          "from the origin would lose the precision the check certifies (a unit mistake?)")
    expect = data.get("expect")
    if expect is not None and expect not in VERDICTS:
        raise ConfigError(source, "expect", expect, f"must be one of {', '.join(VERDICTS)}")
    if "pose" not in obj:
        raise ConfigError(source, "object.pose", None, "is required: [x, y, theta] of the object in the hand frame")
    scene = Scene(
        shape=shape,
        pose=_pose(source, "object.pose", obj.get("pose"), None),
        hand=hand_obj,
        grid=grid_spec,
        hand_pose=hand_pose,
        name=str(data.get("name") or name or "scene"),
        expect=expect,
        config=copy.deepcopy(data),
    )
    _check_memory(source, grid_spec, target_grid(scene))   # before anything of the grid's size exists
    prep = prepare(scene)
    if not prep.target.contains(prep.q):
        lo, hi = prep.target.lower, prep.target.upper
        raise ConfigError(source, "object.pose", list(scene.pose),
                          f"outside the grid around the hand: x in [{lo[0]:.4g}, {hi[0]:.4g}], "
                          f"y in [{lo[1]:.4g}, {hi[1]:.4g}] (m, hand frame)")
    return scene


_TOP_3D = {"name", "description", "expect", "object", "hand", "grid", "sweep", "verify", "candidates"}
_GRID_3D = {"resolution", "coarse_levels", "max_refinements", "tolerance", "max_cells", "max_seconds",
            "rotation_base", "rotation_levels", "sample_spacing", "wall_zone", "hand_spacing"}
QUAT_UNIT_TOLERANCE = 1e-3    # |‖q‖ − 1| accepted (then normalised): four-digit quaternions pass, typos do not


def _pose_3d(source, key, value, default):
    """A 3D pose ``{pos: [x, y, z], quat: [w, x, y, z]}`` as the 7-tuple ``(x, y, z, w, qx, qy, qz)``
    (m; MuJoCo's quaternion order). ``quat`` may be omitted (identity); it must be finite and unit
    within :data:`QUAT_UNIT_TOLERANCE`, and is then normalised (``q`` and ``−q`` are the same pose)."""
    if value is None:
        return default
    if not isinstance(value, dict):
        raise ConfigError(source, key, value,
                          "must be a mapping {pos: [x, y, z], quat: [w, x, y, z]} (m, unit quaternion)")
    _mapping(source, key, value, {"pos", "quat"})

    def numbers(k, v, n, what):
        if not (isinstance(v, (list, tuple)) and len(v) == n and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
            raise ConfigError(source, f"{key}.{k}", v, f"must be {what}")
        return [float(x) for x in v]

    if "pos" not in value:
        raise ConfigError(source, f"{key}.pos", None, "is required: [x, y, z] (m, hand frame)")
    pos = numbers("pos", value["pos"], 3, "[x, y, z]: three finite numbers (m)")
    quat = numbers("quat", value.get("quat", [1.0, 0.0, 0.0, 0.0]), 4, "[w, x, y, z]: four finite numbers (a unit "
                   "quaternion, MuJoCo order)")
    norm = math.sqrt(sum(x * x for x in quat))
    if not abs(norm - 1.0) <= QUAT_UNIT_TOLERANCE:
        raise ConfigError(source, f"{key}.quat", value["quat"] if "quat" in value else quat,
                          f"must be a unit quaternion [w, x, y, z] (norm within {QUAT_UNIT_TOLERANCE:g} of 1; "
                          f"this one has norm {norm:.6g})")
    return tuple(pos) + tuple(x / norm for x in quat)


def _grid_3d(source, g: dict):
    from .caging3d import GridSpec3D
    d = GridSpec3D()
    levels = _int(source, "grid.coarse_levels", g.get("coarse_levels", d.coarse_levels), 0)
    res = g.get("resolution", list(d.resolution))
    f = 2 ** levels
    if not (isinstance(res, (list, tuple)) and len(res) == 3 and all(
            isinstance(n, int) and not isinstance(n, bool) and n >= 4 * f and n % f == 0 for n in res)):
        raise ConfigError(source, "grid.resolution", res,
                          f"must be [nx, ny, nz]: multiples of 2^coarse_levels = {f} and >= {4 * f}")
    out = _caps(source, g, d)
    for k, least in (("rotation_base", 1), ("rotation_levels", 0)):
        if g.get(k) is not None:
            out[k] = _int(source, f"grid.{k}", g[k], least)
    if g.get("sample_spacing") is not None:
        out["sample_spacing"] = _positive(source, "grid.sample_spacing", g["sample_spacing"],
                                          "must be null (the mean root cell width) or a positive, finite length (m)")
    if g.get("wall_zone") is not None:
        out["wall_zone"] = _positive(source, "grid.wall_zone", g["wall_zone"],
                                     "must be null (no zone) or a positive, finite number of root cell widths")
    if g.get("hand_spacing") is not None:
        allowed = "must be null (1/4) or a fraction of the sample spacing in (0, 1]"
        out["hand_spacing"] = _positive(source, "grid.hand_spacing", g["hand_spacing"], allowed)
        if out["hand_spacing"] > 1:
            raise ConfigError(source, "grid.hand_spacing", g["hand_spacing"], allowed)
    return GridSpec3D(resolution=tuple(res), coarse_levels=levels,
                      max_refinements=_int(source, "grid.max_refinements",
                                           g.get("max_refinements", d.max_refinements), 0),
                      max_cells=_int(source, "grid.max_cells", g.get("max_cells", d.max_cells), 1024), **out)


def _scene_3d(data: dict, source: str, name: str | None, obj: dict, hand: dict):
    """The :class:`~cagejax.caging3d.Scene3D` of a config whose object is a 3D shape. Certified 3D
    checks exist for the shapes of :data:`cagejax.caging3d.SUPPORTED_SHAPES`; other 3D shapes, 2D
    hands, and the keys of pipelines that do not exist in 3D yet (refine) are refused."""
    from .caging3d import SUPPORTED_SHAPES, Scene3D, box_contains
    for k in data:
        if k not in _TOP_3D:
            why = " (the optax refinement works on 2D scenes only)" if k == "refine" else ""
            raise ConfigError(source, k, data[k],
                              f"not available for a 3D object yet{why}; allowed: {', '.join(sorted(_TOP_3D))}")
    shape_name = obj.get("shape")
    if shape_name not in SUPPORTED_SHAPES:
        raise ConfigError(source, "object.shape", shape_name, "certified 3D checks currently support the sphere only "
                          f"(allowed: {', '.join(SUPPORTED_SHAPES)}; the other 3D shapes need rotation cells)")
    hand_name = hand.get("type")
    if hand_name not in HANDS_3D:
        if hand_name in HANDS:
            raise ConfigError(source, "hand.type", hand_name, f"a 2D hand cannot hold the 3D object {shape_name!r}; "
                              f"3D hands: {', '.join(HANDS_3D)}")
        raise ConfigError(source, "hand.type", hand_name, f"unknown 3D hand; allowed: {', '.join(HANDS_3D)}")
    grid = _mapping(source, "grid", data.get("grid"), _GRID_3D)
    shape, hand_obj = _shape_and_hand(source, obj, hand, SHAPES_3D[shape_name], HANDS_3D[hand_name])
    _check_sweep_keys(source, data, hand_obj)        # checked here too: a typo never passes silently
    if "verify" in data:
        verify_spec(data, source)
    candidates_spec(data, source)
    expect = data.get("expect")
    if expect is not None and expect not in VERDICTS:
        raise ConfigError(source, "expect", expect, f"must be one of {', '.join(VERDICTS)}")
    if "pose" not in obj:
        raise ConfigError(source, "object.pose", None, "is required: {pos: [x, y, z], quat: [w, x, y, z]} of the "
                          "object in the hand frame")
    pose = _pose_3d(source, "object.pose", obj["pose"], None)
    hand_pose = _pose_3d(source, "hand.pose", hand.get("pose"), (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    if max(abs(v) for v in hand_pose[:3]) > MAX_HAND_OFFSET:
        raise ConfigError(source, "hand.pose.pos", list(hand_pose[:3]), f"|x|, |y| and |z| must be at most "
                          f"{MAX_HAND_OFFSET:g} m (a unit mistake?)")
    scene = Scene3D(shape=shape, pose=pose, hand=hand_obj, grid=_grid_3d(source, grid), hand_pose=hand_pose,
                    name=str(data.get("name") or name or "scene"), expect=expect, config=copy.deepcopy(data))
    if not box_contains(scene, pose[:3]):
        raise ConfigError(source, "object.pose.pos", list(pose[:3]), "outside the box of translations around the "
                          "hand (its parts' bounding box grown by the object's circumradius)")
    return scene


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def _check_memory(source: str, spec: GridSpec, target, scenes: int = 1) -> None:
    """ConfigError unless the engine's dense grids fit: the target level within ``grid.max_cells``,
    and the finest grid's memory (:func:`cagejax.caging.memory_estimate`, ``scenes`` checked at
    once) within the memory available now."""
    res = list(spec.resolution)
    if target.size > spec.max_cells:
        raise ConfigError(source, "grid.resolution", res,
                          f"the grid would have {target.size:,} cells ({' x '.join(map(str, target.shape))}), more "
                          f"than grid.max_cells = {spec.max_cells:,}; lower the resolution (or raise grid.max_cells)")
    need, have = memory_estimate(spec, target, scenes), available_memory()
    if have is not None and need > have:
        cells = finest_cells(spec, target)
        key = "grid.resolution" if cells == target.size else "grid.max_cells"
        raise ConfigError(source, key, res if key == "grid.resolution" else spec.max_cells,
                          f"the finest grid would have {cells:,} cells, about {_gb(need)} of memory"
                          + (f" for {scenes} scenes held at once" if scenes > 1 else "")
                          + f", more than the {_gb(have)} available; lower grid.resolution, grid.max_refinements "
                          "or grid.max_cells" + (" (or the sweep's --chunk)" if scenes > 1 else ""))


def load_scene(path: str, overrides: list[str] | None = None) -> Scene:
    """Read, override and validate a config file."""
    data = apply_overrides(read(path), overrides or [], path)
    stem = os.path.splitext(os.path.basename(path))[0]
    return scene_from_dict(data, source=path, name=stem)


def load_sweep(path: str, overrides: list[str] | None = None, chunk: int | None = None):
    """Read a config with a ``sweep:`` key: ``(scene, spec, resolved mapping)``; every sweep point is
    validated (an impossible hand at some point is an error naming it). With ``chunk`` (points per
    batch), the memory of the batches a sweep holds at once is checked too."""
    from .sweeps import parse_sweep, point_scene
    data = apply_overrides(read(path), overrides or [], path)
    stem = os.path.splitext(os.path.basename(path))[0]
    scene = scene_from_dict(data, source=path, name=stem)
    if "sweep" not in data:
        raise ConfigError(path, "sweep", None, "is required for a sweep: PARAM: {start, stop, num} or [values]")
    try:
        spec = parse_sweep(data["sweep"], scene.hand)
        for point in spec.points():
            ps = point_scene(scene, point)
            if getattr(ps, "dimension", 2) == 3:
                _check_pose_3d(path, ps, point)
    except ParamError as e:
        raise ConfigError(path, e.key, e.value, e.allowed) from None
    if chunk is not None:
        check_sweep_memory(path, scene, spec, chunk)
    return scene, spec, data


def _check_pose_3d(source: str, scene, point: dict) -> None:
    """ConfigError unless the object's centre lies in the box of translations a 3D check covers around
    the hand of this sweep point."""
    from .caging3d import box_contains, translation_box
    if box_contains(scene, scene.pose[:3]):
        return
    lower, width, shape, _ = translation_box(scene.shape, scene.hand, scene.grid)
    upper = lower + width * np.asarray(shape)
    label = ", ".join(f"{k}={v:g}" for k, v in point.items())
    box = ", ".join(f"{a} in [{lo:.4g}, {hi:.4g}]" for a, lo, hi in zip("xyz", lower, upper))
    raise ConfigError(source, "object.pose.pos", list(scene.pose[:3]),
                      f"outside the box of translations around the hand at sweep point ({label}): {box} (m, hand "
                      "frame)")


def check_sweep_memory(source: str, scene: Scene, spec, chunk: int) -> None:
    """ConfigError unless the batches of ``chunk`` points a sweep holds at once fit in memory (a 3D
    sweep checks one point at a time per chunk in flight, each bounded by ``grid.max_cells``: nothing
    to check here)."""
    from .sweeps import IN_FLIGHT
    if getattr(scene, "dimension", 2) == 3:
        return
    _check_memory(source, scene.grid, target_grid(scene), min(chunk, spec.size) * IN_FLIGHT)


def fitting_chunk(scene: Scene, spec, wanted: int) -> int:
    """The largest sweep chunk ``<= wanted`` points whose batches in flight fit in the memory
    available now by :func:`cagejax.caging.memory_estimate` (a worst case: every point of a batch
    refined to the finest grid), at least 1 (``load_sweep`` then refuses a grid too large even for
    one point at a time, with its message)."""
    from .sweeps import IN_FLIGHT
    have = available_memory()
    if have is None or getattr(scene, "dimension", 2) == 3:
        return wanted
    target = target_grid(scene)
    chunk = max(1, min(wanted, spec.size))
    while chunk > 1 and memory_estimate(scene.grid, target, chunk * IN_FLIGHT) > have:
        chunk -= 1
    return chunk
