"""YAML configs → :class:`~cagejax.caging.Scene`, with validation that names file, key and value.

Keys (DESIGN §4)::

    name: fig4_cross_parallel_gripper     # optional; default: the file's stem
    description: free text                # optional
    expect: grasp                         # optional: the documented verdict (tests check it)
    object: {shape: cross, params: {size: 0.04, thickness: 0.012}, pose: [x, y, theta]}
    hand:   {type: parallel_gripper, params: {width: 0.05, ...}, pose: [x, y, phi]}
    grid:   {resolution: [nx, ny, ntheta], coarse_levels: 2, max_refinements: 2,
             sample_spacing: null, max_cells: 16777216}
    sweep:  {width: {start: 0.04, stop: 0.06, num: 21}, pad_thickness: [0.004, 0.006]}   # optional

Every problem raises :class:`ConfigError` (one line: ``FILE: KEY = VALUE: what is allowed``); unknown
keys are errors, never ignored. ``--set KEY=VALUE`` overrides use dotted keys and YAML values.
"""

from __future__ import annotations

import copy
import math
import os
from typing import Any

import yaml

from .caging import VERDICTS, GridSpec, Scene, available_memory, finest_cells, memory_estimate, prepare, target_grid
from .hands import HANDS
from .shapes import SHAPES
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

_TOP = {"name", "description", "expect", "object", "hand", "grid", "sweep", "verify", "refine"}
_OBJECT = {"shape", "params", "pose"}
_HAND = {"type", "params", "pose"}
_GRID = {"resolution", "coarse_levels", "max_refinements", "sample_spacing", "max_cells"}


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
    )


def verify_spec(data: dict | None, source: str = "<config>"):
    """The config's ``verify:`` protocol (:class:`cagejax.sim.VerifySpec`; defaults where absent)."""
    from .sim.spec import parse_verify
    try:
        return parse_verify((data or {}).get("verify"))
    except ParamError as e:
        raise ConfigError(source, e.key, e.value, e.allowed) from None


def refine_spec(data: dict | None, source: str = "<config>", hand_cls=None):
    """The config's ``refine:`` settings (:class:`cagejax.refine.RefineSpec`; defaults where absent);
    with ``hand_cls``, parameter names are checked against the hand family too."""
    from .refine import parse_refine
    try:
        return parse_refine((data or {}).get("refine"), hand_cls)
    except ParamError as e:
        raise ConfigError(source, e.key, e.value, e.allowed) from None


def scene_from_dict(data: dict, source: str = "<config>", name: str | None = None) -> Scene:
    """Validate a config mapping and build its scene."""
    _mapping(source, "", data, _TOP)
    obj = _mapping(source, "object", data.get("object"), _OBJECT)
    hand = _mapping(source, "hand", data.get("hand"), _HAND)
    grid = _mapping(source, "grid", data.get("grid"), _GRID)

    shape_name = obj.get("shape")
    if shape_name not in SHAPES:
        raise ConfigError(source, "object.shape", shape_name, f"unknown shape; allowed: {', '.join(SHAPES)}")
    hand_name = hand.get("type")
    if hand_name not in HANDS:
        raise ConfigError(source, "hand.type", hand_name, f"unknown hand; allowed: {', '.join(HANDS)}")
    try:
        params = obj.get("params")
        if params is not None and not isinstance(params, dict):
            raise ParamError("params", params, "must be a mapping of shape parameters")
        shape = SHAPES[shape_name].from_params(params, prefix="object.params.")
        hparams = hand.get("params")
        if hparams is not None and not isinstance(hparams, dict):
            raise ParamError("hand.params", hparams, "must be a mapping of hand parameters")
        hand_obj = HANDS[hand_name].from_params(hparams, prefix="hand.params.")
    except ParamError as e:
        key = e.key if e.key.startswith(("object.", "hand.")) else f"object.{e.key}"
        raise ConfigError(source, key, e.value, e.allowed) from None

    if "sweep" in data:                       # checked here too: a typo never passes silently
        from .sweep import parse_sweep
        try:
            parse_sweep(data["sweep"], hand_obj)
        except ParamError as e:
            raise ConfigError(source, e.key, e.value, e.allowed) from None
    if "verify" in data:
        verify_spec(data, source)
    if "refine" in data:
        refine_spec(data, source, type(hand_obj))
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
    from .sweep import parse_sweep, point_scene
    data = apply_overrides(read(path), overrides or [], path)
    stem = os.path.splitext(os.path.basename(path))[0]
    scene = scene_from_dict(data, source=path, name=stem)
    if "sweep" not in data:
        raise ConfigError(path, "sweep", None, "is required for a sweep: PARAM: {start, stop, num} or [values]")
    try:
        spec = parse_sweep(data["sweep"], scene.hand)
        for point in spec.points():
            point_scene(scene, point)
    except ParamError as e:
        raise ConfigError(path, e.key, e.value, e.allowed) from None
    if chunk is not None:
        check_sweep_memory(path, scene, spec, chunk)
    return scene, spec, data


def check_sweep_memory(source: str, scene: Scene, spec, chunk: int) -> None:
    """ConfigError unless the batches of ``chunk`` points a sweep holds at once fit in memory."""
    from .sweep import IN_FLIGHT
    _check_memory(source, scene.grid, target_grid(scene), min(chunk, spec.size) * IN_FLIGHT)


def fitting_chunk(scene: Scene, spec, wanted: int) -> int:
    """The largest sweep chunk ``<= wanted`` points whose batches in flight fit in the memory
    available now by :func:`cagejax.caging.memory_estimate` (a worst case: every point of a batch
    refined to the finest grid), at least 1 (``load_sweep`` then refuses a grid too large even for
    one point at a time, with its message)."""
    from .sweep import IN_FLIGHT
    have = available_memory()
    if have is None:
        return wanted
    target = target_grid(scene)
    chunk = max(1, min(wanted, spec.size))
    while chunk > 1 and memory_estimate(scene.grid, target, chunk * IN_FLIGHT) > have:
        chunk -= 1
    return chunk
