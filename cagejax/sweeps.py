"""Parameter sweeps: where in hand-parameter space is the object grasped?

A config's ``sweep:`` key names hand parameters as they are written under ``hand.params`` (``width``;
``theta1``, ``theta2`` of a 3D ``finger_hand``, in rad like the hand's own parameters; for a
``primitives`` hand the dotted path of one number inside its lists, ``rigid.3.box.half_size.0``: the
hand's :meth:`~cagejax.hands.base.Hand.sweepable_paths`), and optionally offsets of the object pose
(2D: ``pose_x``, ``pose_y`` in m, ``pose_theta`` in rad; 3D: ``pose_x``, ``pose_y``, ``pose_z`` in m),
with a range ``{start, stop, num}`` (inclusive, like ``numpy.linspace``) or a list of values. Their
cartesian product, in C order over the axes as written, is checked in fixed-size chunks. A chunk is a
rectangular block of the sweep's grid (:func:`chunks`), so that the results store can keep the sweep
in its shape and write each chunk as one block of its own; two chunks are computed at a time
(:func:`_in_order`).

2D and 3D scenes take the same path; only :func:`run_chunk` differs. A 2D chunk is one call of
:func:`cagejax.caging.check_many` (one shared grid and the same jitted shapes for every chunk; a chunk
with fewer points is padded by repeating its last point, whose results are dropped). A 3D chunk
(:class:`cagejax.caging3d.Scene3D`) is :func:`cagejax.caging3d.check3d` per point, each on the box of
translations around its own hand, so every stored 3D point is exactly what ``cagejax check`` answers
for it. Pure orchestration: the results store and progress live in :mod:`cagejax.store` and the CLI.
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import math
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Iterator

import numpy as np

from .caging import VERDICTS, Scene, check_many, hand_bounds
from .spec import ParamError

POSE_AXES = {"pose_x": 0, "pose_y": 1, "pose_theta": 2}          # 2D: offsets of (x, y, theta)
POSE_AXES_3D = {"pose_x": 0, "pose_y": 1, "pose_z": 2}             # 3D: offsets of the object's centre
DEFAULT_CHUNK = 8
# the certified intervals a result may carry (``[lo, hi]``, m): stored as NAME_lo, NAME_hi
BOUNDS = ("interference_clearance", "escape_clearance", "deformation_depth")
BOUND_FIELDS = tuple(f"{b}_{end}" for b in BOUNDS for end in ("lo", "hi"))
# per point: verdict code (index in VERDICTS), three-valued conditions (1 true, 0 false, -1 unknown),
# measures and certified bounds (NaN where undefined or not given by the engine; ±inf where a bound
# is open on that side) and the work done
FLOAT_FIELDS = ("escape_clearance", "capture_measure", "deformation_depth",
                "pose_tolerance_translation", "pose_tolerance_rotation", "pose_tolerance_ball") + BOUND_FIELDS
FIELDS = ("verdict", "grasp", "caged", "soft_deformation", "interference") + FLOAT_FIELDS + ("cells_evaluated",)
NOT_COMPUTED = -2   # the integer fields of a point not computed (yet); the float fields hold NaN there


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """The swept axes: ``names[i]`` takes the values ``values[i]``, in ``units[i]`` (``"m"`` or
    ``"rad"``; empty where not known)."""
    names: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    units: tuple[str, ...] = ()

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.values)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def points(self) -> Iterator[dict]:
        for combo in itertools.product(*self.values):
            yield dict(zip(self.names, combo))


def parse_sweep(raw, hand, key: str = "sweep") -> SweepSpec:
    """Validate a ``sweep:`` mapping; errors are :class:`ParamError` naming ``sweep.NAME``.

    ``hand``: the scene's hand; its :meth:`~cagejax.hands.base.Hand.sweepable_paths` are the names a
    key may take (``width``; for a ``primitives`` hand dotted paths such as ``rigid.3.capsule.radius``),
    besides the pose offsets. Keys name the parameter as under ``hand.params`` (no ``hand.params.``
    prefix). A hand family (a class) allows the parameters every hand of it has."""
    if not isinstance(raw, dict) or not raw:
        raise ParamError(key, raw, "must be a mapping PARAM: {start, stop, num} or PARAM: [values]")
    if isinstance(hand, type):
        from .hands.base import SCALAR_KINDS
        paths = [k for k, p in hand.PARAMS.items() if p.kind in SCALAR_KINDS]
        unit = _class_unit(hand)
    else:
        paths, unit = list(hand.sweepable_paths()), hand.sweep_unit
    pose_axes = pose_axes_of(hand)
    allowed = paths + list(pose_axes)
    names, values, units = [], [], []
    for name, spec in raw.items():
        k = f"{key}.{name}"
        if name not in allowed:
            raise ParamError(k, spec, _not_sweepable(str(name), allowed))
        if isinstance(spec, dict):
            extra = set(spec) - {"start", "stop", "num"}
            if extra or set(spec) != {"start", "stop", "num"}:
                raise ParamError(k, spec, "a range is {start, stop, num}")
            if not all(_number(spec[x]) for x in ("start", "stop")):
                raise ParamError(k, spec, "start and stop must be numbers (m or rad)")
            if isinstance(spec["num"], bool) or not isinstance(spec["num"], int) or spec["num"] < 1:
                raise ParamError(f"{k}.num", spec["num"], "must be an integer >= 1")
            vals = tuple(float(f"{v:.12g}") for v in np.linspace(spec["start"], spec["stop"], spec["num"]))
        elif isinstance(spec, (list, tuple)) and spec and all(_number(v) for v in spec):
            vals = tuple(float(v) for v in spec)
        else:
            raise ParamError(k, spec, "must be {start, stop, num} or a non-empty list of numbers")
        names.append(name)
        values.append(vals)
        units.append("rad" if name == "pose_theta" else "m" if name in pose_axes else unit(name))
    return SweepSpec(tuple(names), tuple(values), tuple(units))


def dimension(obj) -> int:
    """2 or 3: the dimension of a scene, a hand or a hand family (3D ones say ``DIMENSION = 3``)."""
    return int(getattr(obj, "dimension", None) or getattr(obj, "DIMENSION", 2))


def pose_axes_of(hand_or_scene) -> dict:
    """The pose offsets a sweep of this hand (family) or scene may take: name -> index in the pose."""
    return POSE_AXES_3D if dimension(hand_or_scene) == 3 else POSE_AXES


def _class_unit(hand_cls):
    def unit(name):
        kind = hand_cls.PARAMS[name].kind
        return {"length": "m", "nonneg_length": "m", "angle": "rad"}.get(kind, "")
    return unit


def _not_sweepable(name: str, allowed: list[str]) -> str:
    """What a bad sweep key is told: the names it may take (and how a near miss is written)."""
    hint = ""
    if name.startswith("hand.params."):
        hint = f"write it without the hand.params. prefix ({name[len('hand.params.'):]}); "
    elif "." in name:
        hint = "a dotted path names one number inside the hand's lists (LIST.INDEX.KIND.FIELD[.COMPONENT]); "
    return f"cannot be swept; {hint}allowed: {', '.join(allowed)}"


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def point_scene(scene: Scene, point: dict, prefix: str = "sweep point ") -> Scene:
    """The scene at one sweep point (hand parameters replaced, pose offsets added), validated; a 2D
    :class:`~cagejax.caging.Scene` or a 3D :class:`~cagejax.caging3d.Scene3D` alike (a 3D pose is
    ``(x, y, z, qw, qx, qy, qz)``: the offsets move its centre)."""
    params = dict(scene.hand.params())
    pose = list(scene.pose)
    axes = pose_axes_of(scene)
    for name, v in point.items():
        if name in axes:
            pose[axes[name]] += v
        else:
            params[name] = v
    label = ", ".join(f"{k}={v:g}" for k, v in point.items())
    hand = type(scene.hand).from_params(params, prefix=f"{prefix}({label}): hand.params.")
    return dataclasses.replace(scene, hand=hand, pose=tuple(pose))


def encode(result) -> dict:
    """One check result (a 2D :class:`~cagejax.caging.CageResult` or a 3D
    :class:`~cagejax.caging3d.CageResult3D`) as the numbers stored per sweep point (see ``FIELDS``):
    a measure the result does not have (the pose tolerances of a 3D check) is NaN, and so is each
    end of a certified interval ``NAME_bounds = [lo, hi]`` the result does not carry (an open end,
    ±inf, or None in JSON, is stored as ±inf)."""
    tri = {True: 1, False: 0, None: -1}
    nan = float("nan")
    row = {
        "verdict": VERDICTS.index(result.verdict),
        "grasp": tri[result.grasp], "caged": tri[result.caged],
        "soft_deformation": tri[result.soft_deformation], "interference": tri[result.interference],
    }
    for f in FLOAT_FIELDS:
        if f in BOUND_FIELDS:
            continue
        v = getattr(result, f, None)
        row[f] = nan if v is None else float(v)
    for b in BOUNDS:
        pair = getattr(result, f"{b}_bounds", None)
        for end, v, open_end in zip(("lo", "hi"), pair if pair is not None else (None, None), (-math.inf, math.inf)):
            row[f"{b}_{end}"] = nan if pair is None else open_end if v is None else float(v)
    row["cells_evaluated"] = result.stats["cells_evaluated"]
    return row


def block_shape(shape: tuple[int, ...], chunk_size: int) -> tuple[int, ...]:
    """The shape of a sweep's chunks: the block of at most ``chunk_size`` points that tiles a grid
    of ``shape`` in the fewest blocks (each one kernel batch of ``chunk_size``), ties broken towards
    long blocks along the last axes (C order). One axis: ``min(n, chunk_size)``, flat ranges. Where
    the axes do not split evenly, blocks pad more than flat ranges would: 17 x 9 points at 8 per
    batch take 25 blocks of 4 x 2 (flat: 20 batches), at 9 per batch 17 blocks of 1 x 9."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, not {chunk_size}")
    options = [range(min(n, chunk_size), 0, -1) for n in shape]
    best_key, best = None, None

    def search(axis, block, points):
        nonlocal best_key, best
        if axis == len(shape):
            n_blocks = math.prod(-(-n // b) for n, b in zip(shape, block))
            key = (n_blocks, tuple(-b for b in reversed(block)))
            if best_key is None or key < best_key:
                best_key, best = key, tuple(block)
            return
        for b in options[axis]:
            if points * b <= chunk_size:
                search(axis + 1, block + [b], points * b)

    search(0, [], 1)
    return best


def chunks(spec: SweepSpec, chunk_size: int) -> list[tuple[slice, ...]]:
    """The chunks in order: blocks of :func:`block_shape` tiling the sweep's grid in C order (the
    blocks at the far edges are smaller), each as its slices of the grid."""
    block = block_shape(spec.shape, chunk_size)
    starts = itertools.product(*[range(0, n, b) for n, b in zip(spec.shape, block)])
    return [tuple(slice(s, min(s + b, n)) for s, b, n in zip(start, block, spec.shape)) for start in starts]


def chunk_points(spec: SweepSpec, region: tuple[slice, ...]) -> np.ndarray:
    """Flat (C-order) indices of the sweep points in the block ``region``, in C order within it."""
    grids = np.meshgrid(*[np.arange(r.start, r.stop) for r in region], indexing="ij")
    return np.ravel_multi_index([g.ravel() for g in grids], spec.shape)


def run_chunk(scenes: list[Scene], chunk_size: int, envelope: np.ndarray | None) -> list[dict]:
    """Check one chunk of point scenes and encode them. 2D: one :func:`~cagejax.caging.check_many`
    batch padded to ``chunk_size``, on the grid around ``envelope``. 3D: :func:`cagejax.caging3d.check3d`
    of each point in turn (no padding: its kernel calls follow the cells each check refines; the
    chunks in flight, :data:`IN_FLIGHT`, keep both cores busy)."""
    if dimension(scenes[0]) == 3:
        from .caging3d import check3d
        return [encode(check3d(s)) for s in scenes]
    padded = scenes + [scenes[-1]] * (chunk_size - len(scenes))
    return [encode(r) for r in check_many(padded, envelope=envelope)[:len(scenes)]]


def envelope(scenes: list[Scene]) -> np.ndarray | None:
    """The box around every point's hand: the grid of every chunk covers it, so all chunks share one
    grid (comparable results, the same jitted shapes). None for 3D scenes: each 3D check covers the
    box around its own hand (the answer of ``cagejax check`` at that point)."""
    if dimension(scenes[0]) == 3:
        return None
    boxes = np.stack([hand_bounds(s) for s in scenes])
    return np.stack([boxes[:, 0].min(0), boxes[:, 1].max(0)])


def my_chunks(n_chunks: int, process: tuple[int, int] | None = None) -> list[int]:
    """The chunks this process computes: all of them, or under ``jax.distributed`` (``process =
    (index, count)``, default from JAX) every ``count``-th one starting at ``index``."""
    if process is None:
        import jax
        process = (jax.process_index(), jax.process_count())
    index, count = process
    return list(range(index, n_chunks, count))


def sweep(scene: Scene, spec: SweepSpec | None = None, chunk_size: int = DEFAULT_CHUNK,
          on_chunk: Callable[[int, list[dict]], None] | None = None, skip=frozenset(),
          process: tuple[int, int] | None = None) -> dict:
    """Check every point of ``spec`` around ``scene``; returns ``{field: array of spec.shape}``.

    ``on_chunk(i, rows)`` is called after each chunk (the store writes it there; ``rows`` are the
    points of block ``chunks(spec, chunk_size)[i]`` in C order); chunks in ``skip`` are not computed
    (resume) and keep NaN / ``NOT_COMPUTED`` here, as do the chunks of other processes in a
    multi-process run (:func:`my_chunks`). Within a process, each chunk's configurations are sharded
    over the local devices (:func:`cagejax.cspace.clearance.evaluate`). ``spec`` defaults to the
    scene's config's ``sweep:`` key."""
    if spec is None:
        if not scene.config or "sweep" not in scene.config:
            raise ValueError("the scene's config has no sweep: key; pass a SweepSpec")
        spec = parse_sweep(scene.config["sweep"], scene.hand)
    scenes = [point_scene(scene, p) for p in spec.points()]
    box = envelope(scenes)
    out = {f: np.full(spec.size, np.nan if f in FLOAT_FIELDS else NOT_COMPUTED, np.float64) for f in FIELDS}
    points = [chunk_points(spec, region) for region in chunks(spec, chunk_size)]
    todo = [i for i in my_chunks(len(points), process) if i not in skip]
    for i, rows in _in_order(lambda i: run_chunk([scenes[j] for j in points[i]], chunk_size, box), todo):
        for j, row in zip(points[i], rows):
            for f in FIELDS:
                out[f][j] = row[f]
        if on_chunk is not None:
            on_chunk(i, rows)
    return {f: v.reshape(spec.shape) for f, v in out.items()}


IN_FLIGHT = 2   # chunks computed at once: one's host work (fills, bookkeeping) overlaps the other's kernel


def _in_order(work: Callable, items: list) -> Iterator:
    """``(item, work(item))`` in order, with up to ``IN_FLIGHT`` items computed at once on threads (the
    first alone: it compiles what the others reuse). Each chunk is computed on its own, so the
    results are those of a serial loop (13 % faster on the fig4 sweep, 2 cores). If the consumer
    stops (an error, Ctrl-C), chunks not yet started are cancelled."""
    if not items:
        return
    yield items[0], work(items[0])
    with ThreadPoolExecutor(IN_FLIGHT, thread_name_prefix="cagejax-chunk") as pool:
        window: collections.deque = collections.deque()
        try:
            for item in items[1:]:
                window.append((item, pool.submit(work, item)))
                if len(window) >= IN_FLIGHT:
                    item, fut = window.popleft()
                    yield item, fut.result()
            while window:
                item, fut = window.popleft()
                yield item, fut.result()
        finally:
            for _, fut in window:
                fut.cancel()
