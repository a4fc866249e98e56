"""The caging-based-grasp check (docs/conditions.md, paper eqs. 4–10) with certified three-valued verdicts.

Pipeline of :func:`check` (the engine itself is :mod:`cagejax.cspace.sparse`; its docstring has the
details and docs/conditions.md the certificate):

1. Work in the hand frame (the object pose is given there; ``hand_pose`` only places the result in
   the world, see *Frames* below). The target grid: translations over the parts' bounding box grown
   by the object's circumradius ρ plus a margin, and the rotation axis over one period of the
   object's rotational symmetry (dropped altogether for a shape with continuous symmetry, such as a
   disc). Its cells coarsened ``coarse_levels`` times are the root cells.
2. Decide ``q_obj ∈ Cfree`` by a point certificate (refining the boundary sampling if needed).
3. Flood lazily from the cells containing ``q_obj``: only the cells the flood reaches are evaluated
   (certified clearance bounds for the rigid and the rigid+soft parts, batched in the jitted
   kernel). ``K⁺`` (cells not certainly blocked) reaching no distant cell ⇒ certainly caged; ``K⁻``
   (certainly free cells) reaching one ⇒ certainly escapes. The soft condition
   ``C'free ∩ ICS(q_obj) = ∅`` is certain if every cell of ``K⁺`` is certainly blocked by rigid ∪
   soft parts, certainly false if a cell of ``K⁻`` is certainly free of them.
4. While a condition is open, split the boundary cells it depends on, each only along the axes
   (or the sample spacing) whose term dominates its uncertainty, down to ``max_refinements``
   halvings beyond ``resolution``; stop when each condition is certain or its certified interval is
   narrower than ``grid.tolerance`` (or a cap is hit: ``unknown``, naming the open condition).
5. Measures from the nominal clearance of the final cells: escape clearance (bottleneck to the
   distant cells; negative = penetration needed to escape), capture measure (volume of the nominal
   ``ICS(q_obj)`` in m²·rad, counted over a full turn of θ), deformation depth (``-max c'`` over
   it), their certified intervals, and for a grasp the certified pose tolerances
   (:func:`pose_tolerance`).

**Frames.** Every certificate is computed in the hand frame: the cells, ``q_obj``, the hand parts and
the kernels' float32 arithmetic see only hand-frame coordinates, whose magnitudes are those of the
hand and the object (centimetres to a metre), never those of the hand's placement. The rounding
allowance added to every bound follows from those magnitudes
(:func:`cagejax.cspace.clearance.rounding_allowance`). So a verdict, and every measure, is the same
whatever ``hand_pose`` is (bit for bit). World-frame outputs (:meth:`CSpace.to_world`, the escape
witness in the world) are the hand pose applied to hand-frame values in float64 on the host.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .cspace import clearance as _cl
from .cspace import sparse as _sparse
from .cspace.grid import Grid
from .cspace.topology import bottleneck_fill, widest_path
from .geometry import Parts, sampling
from .hands.base import Hand
from .shapes.base import Shape

VERDICTS = ("grasp", "cage_only", "not_caged", "interference", "unknown")


@dataclasses.dataclass(frozen=True)
class GridSpec:
    """How finely to look. ``resolution``: cells along x, y and θ of the *target* grid (θ counted over
    a full turn; the engine uses ``resolution[2] / k`` cells over the period ``2π/k`` of a ``k``-fold
    symmetric shape); the plots' C-space fields are on it. ``coarse_levels``: halvings below
    ``resolution`` of the root cells, where the sparse evaluation starts. ``max_refinements``: halvings
    per axis allowed beyond ``resolution`` where a condition is still open (the finest level).
    ``sample_spacing``: object boundary sample spacing ``h`` in metres (None: half the motion bound δ
    of a target cell; halved further as cells get finer). ``tolerance`` (m): a condition whose
    certified interval around its threshold is narrower than this is not refined further (it stays
    ``unknown``, saying so). ``max_cells``: cap on the cells one check evaluates (memory, about
    :data:`BYTES_PER_CELL` each); ``max_seconds``: cap on one check's wall time. A cap hit leaves the
    open conditions ``unknown`` with the reason in ``stats['stopped']``."""
    resolution: tuple[int, int, int] = (128, 128, 64)
    coarse_levels: int = 2
    max_refinements: int = 6
    sample_spacing: float | None = None
    max_cells: int = 1 << 21
    tolerance: float = 1e-4
    max_seconds: float = 60.0


@dataclasses.dataclass(frozen=True)
class Scene:
    """One hand configuration and object pose. ``pose`` = ``[x, y, θ]`` of the object in the hand
    frame (m, rad); ``hand_pose`` = ``[x, y, φ]`` places the hand in the world (m, rad). The check
    itself works in the hand frame, so ``hand_pose`` changes no verdict and no measure; it only
    places world-frame outputs (:meth:`CSpace.to_world`)."""
    shape: Shape
    pose: tuple[float, float, float]
    hand: Hand
    grid: GridSpec = GridSpec()
    hand_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "scene"
    expect: str | None = None
    config: dict | None = None

    def replace(self, **kw) -> "Scene":
        return dataclasses.replace(self, **kw)


FIELD_ROWS = {"lower": _sparse.LOWER_R, "nominal": _sparse.NOMINAL_R, "upper": _sparse.UPPER_R,
              "lower_soft": _sparse.LOWER_S, "nominal_soft": _sparse.NOMINAL_S, "upper_soft": _sparse.UPPER_S}


@dataclasses.dataclass(frozen=True)
class CSpace:
    """The C-space of a check on its target grid, for plots and witnesses: the final sparse cells
    painted onto it (:func:`cagejax.cspace.sparse.rasterize`): ``fields[6, *grid.shape]`` (lower,
    nominal, upper clearance for rigid, then rigid+soft parts, in the rows :data:`FIELD_ROWS`,
    read by name with :meth:`row`; NaN where the engine never evaluated a cell: beyond the first
    blocked cells around the component of ``q_obj``), the nominal fill from ``q_obj`` and the
    certified component masks (``K⁺``, ``K⁻``). ``grid`` and ``q_obj`` are in the hand frame (object configurations
    ``[x, y(, θ)]`` relative to the hand; m, m, rad); ``hand_pose`` (the scene's, ``[x, y, φ]``)
    maps them to the world (:meth:`to_world`)."""
    grid: Grid
    fields: np.ndarray
    fill: np.ndarray
    component_over: np.ndarray
    component_under: np.ndarray
    q_obj: np.ndarray
    hand_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def row(self, name: str) -> np.ndarray:
        """One field by name: ``lower``, ``nominal``, ``upper`` (clearance to the rigid parts, m) or
        ``lower_soft``, ``nominal_soft``, ``upper_soft`` (to rigid ∪ soft parts); NaN where no cell
        was evaluated."""
        return self.fields[FIELD_ROWS[name]]

    def nominal_passable(self) -> np.ndarray:
        """The nominal clearance to the rigid parts with -inf where no cell was evaluated: the field
        the fills and widest paths run on (a NaN would never settle a fill)."""
        c = self.row("nominal")
        return np.where(np.isnan(c), -np.inf, c).astype(np.float32)

    def to_world(self, configs: np.ndarray) -> np.ndarray:
        """Hand-frame object configurations ``[..., d]`` (``d = 2``: x, y; ``d = 3``: x, y, θ) in the
        world frame, in float64 on the host: ``p_world = R(φ) p + t``, ``θ_world = θ + φ``."""
        return to_world(self.hand_pose, configs)

    def escape_path(self, world: bool = False):
        """The escape witness of the nominal fill: object configurations ``[L, d]`` (hand frame, or the
        world frame with ``world=True``; m, m, rad) of a shortest cell path from ``q_obj`` to the outer
        ring along which the nominal clearance to the rigid parts never drops below the escape
        clearance, and that value (m). A positive value is a free escape; a negative one is the least
        penetration of the rigid parts an escape needs. ``(None, None)`` if the fill never reaches the
        ring."""
        g = self.grid
        cells, value = widest_path(self.nominal_passable(), self.fill, g.cells_containing(self.q_obj), g.outer_ring(),
                                   g.periodic)
        if cells is None:
            return None, None
        path = g.centres(cells)
        return (self.to_world(path) if world else path), value


def to_world(hand_pose, configs: np.ndarray) -> np.ndarray:
    """Hand-frame object configurations ``configs[..., d]`` (x, y and, for ``d = 3``, θ; m, m, rad)
    placed by ``hand_pose = [x, y, φ]`` in the world, in float64 (host side)."""
    q = np.array(configs, np.float64)
    x, y, phi = (float(v) for v in hand_pose)
    c, s = math.cos(phi), math.sin(phi)
    px, py = q[..., 0].copy(), q[..., 1].copy()
    q[..., 0] = x + c * px - s * py
    q[..., 1] = y + s * px + c * py
    if q.shape[-1] > 2:
        q[..., 2] = q[..., 2] + phi
    return q


@dataclasses.dataclass(frozen=True)
class CageResult(_sparse.SparseResult):
    """The certified answer of :func:`check` (the fields of
    :class:`cagejax.cspace.sparse.SparseResult`: verdict, conditions, measures, their certified
    intervals, the open conditions, the escape witness), and: ``resolution`` — the target grid
    (cells per axis, θ over the symmetry period); ``cspace`` — the final cells painted onto that
    grid (with ``keep_fields``); for a grasp, certified pose-error tolerances of ``q_obj``."""
    resolution: list[int] = dataclasses.field(default_factory=list)
    cspace: CSpace | None = dataclasses.field(default=None, repr=False, compare=False)
    pose_tolerance_translation: float | None = None   # m
    pose_tolerance_rotation: float | None = None      # rad
    pose_tolerance_ball: float | None = None          # m, in the (x, y, ρ·θ) metric

    def to_json(self) -> dict[str, Any]:
        """The JSON object of ``cagejax check --json`` (docs/contracts.md). Lengths in m, capture in
        m²·rad, the rotation tolerance in rad, unbounded interval ends null."""
        d = super().to_json()
        d.update({k: getattr(self, k) for k in ("pose_tolerance_translation", "pose_tolerance_rotation",
                                                "pose_tolerance_ball", "resolution")})
        return d


_POOLS: dict[str, ThreadPoolExecutor] = {}
_POOL_LOCK = threading.Lock()


def _each(fn, items, pool: str = "scenes") -> list:
    """``[fn(x) for x in items]``, the items concurrently on the host's cores. A batch's per-scene
    work (flood fills, host bookkeeping) is independent between scenes, and XLA:CPU runs each small
    fill step on one core, so two scenes' fills on two threads take about 0.6× the time (measured).
    The results do not depend on the order: each call touches only its own scene's arrays.

    ``pool`` names the thread pool: work that may itself run inside a pool's task takes another pool
    (the 3D kernel's pieces, ``"kernels"``, run inside a batch's scene tasks), so no task waits for a
    thread its own pool can never free."""
    items = list(items)
    cores = workers()
    if min(len(items), cores) < 2:
        return [fn(x) for x in items]
    with _POOL_LOCK:                    # a sweep calls this from two chunk threads at once
        if pool not in _POOLS:
            _POOLS[pool] = ThreadPoolExecutor(max_workers=cores, thread_name_prefix=f"cagejax-{pool}")
        executor = _POOLS[pool]
    return list(executor.map(fn, items))


def _and3(a, b):
    if a is False or b is False:
        return False
    if a is True and b is True:
        return True
    return None


def verdict_of(interference, caged, soft) -> str:
    if interference is True:
        return "interference"
    if caged is False:
        return "not_caged"
    if caged is True and soft is True:
        return "grasp"
    if caged is True and soft is False:
        return "cage_only"
    return "unknown"


@dataclasses.dataclass(frozen=True)
class _Prepared:
    geom: _cl.Geometry
    target: Grid
    q: np.ndarray            # object configurations in grid coordinates: [d] for one scene, [B, d] for many
    period: float | None     # θ period (None: rotation axis dropped)


def _same_structure(scenes) -> None:
    """Scenes checked together share the object, the hand family and its static structure and the
    grid spec; they may differ in hand parameters, object pose and hand placement (which the check
    never uses: it works in the hand frame)."""
    s0 = scenes[0]
    leaves0, tree0 = jax.tree.flatten(s0.shape)
    for s in scenes[1:]:
        leaves, tree = jax.tree.flatten(s.shape)
        same_shape = tree == tree0 and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(leaves, leaves0))
        if not same_shape or jax.tree.structure(s.hand) != jax.tree.structure(s0.hand) \
                or s.grid != s0.grid:
            raise ValueError("scenes checked together must share the object, the hand family and its counts "
                             "and the grid spec")


def _union_box(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack([np.minimum(a[0], b[0]), np.maximum(a[1], b[1])])


@jax.jit
def hand_parts(hand: Hand) -> tuple:
    """``(rigid_parts, soft_parts)`` of a hand in one compiled call (building them op by op costs
    milliseconds per hand: a sweep builds thousands)."""
    return hand.rigid_parts(), hand.soft_parts()


def hand_bounds(scene: Scene) -> np.ndarray:
    """Hand-frame bounding box ``[[xmin, ymin], [xmax, ymax]]`` of a scene's rigid and soft parts (m;
    the frame of the C-space grid)."""
    return _parts_bounds(*jax.device_get(hand_parts(scene.hand)))


def _parts_bounds(rigid: Parts, soft: Parts) -> np.ndarray:
    box = rigid.bounds()
    return _union_box(box, soft.bounds()) if bool(np.any(np.asarray(soft.active()))) else box


def prepare_many(scenes: list[Scene], envelope: np.ndarray | None = None) -> _Prepared:
    """Hand-frame geometry and the target grid shared by scenes of one structure (host side): the
    grid covers the union of all their hands' bounding boxes (and ``envelope``, a hand-frame box that
    callers such as a sweep fix for all their batches), so every scene uses the same cells. Nothing
    here depends on the scenes' ``hand_pose``; the float32 rounding allowance of the kernels follows
    from the grid's, the parts' and the object's magnitudes (:func:`_cl.rounding_allowance`)."""
    _same_structure(scenes)
    s0 = scenes[0]
    rigids, softs = zip(*jax.device_get([hand_parts(s.hand) for s in scenes]))   # host copies, pruned below
    bb_r = np.stack([r.bounds() for r in rigids])
    bb_all = np.stack([_parts_bounds(r, s) for r, s in zip(rigids, softs)])
    own = np.stack([bb_all[:, 0].min(0), bb_all[:, 1].max(0)])
    envelope = own if envelope is None else _union_box(own, np.asarray(envelope, np.float64))
    target = target_grid(s0, envelope)
    rho = s0.shape.circumradius()
    q = np.array([s.pose for s in scenes], np.float64)[:, :target.ndim]
    q = target.wrap(q)
    period = target.upper[2] - target.lower[2] if target.ndim == 3 else None
    h = s0.grid.sample_spacing or target.motion_bound(rho)
    rigids, softs = _present(rigids), _present(softs)
    sampled = tuple((_cl.mirror_pairs(r), _cl.mirror_pairs(s)) for r, s in zip(rigids, softs))
    rigids, softs, sampled = jax.device_put((rigids, softs, sampled))
    rounding = _cl.rounding_allowance(target.lower, target.upper, bb_all, rho)
    geom = _cl.Geometry(s0.shape, rigids, softs, sampled, _samples(s0.shape, h), h, rho, bb_r, bb_all, rounding)
    return _Prepared(geom, target, q, period)


def target_grid(scene: Scene, envelope: np.ndarray | None = None) -> Grid:
    """The target-level C-space grid of ``scene`` (hand frame): translations over ``envelope`` (a
    hand-frame box ``[[xmin, ymin], [xmax, ymax]]``; default the scene's parts, :func:`hand_bounds`)
    grown by the object's circumradius and a margin of 1.5 coarse cells; θ over one symmetry period,
    θ = 0 a cell centre (no θ axis for a shape with continuous symmetry)."""
    envelope = hand_bounds(scene) if envelope is None else np.asarray(envelope, np.float64)
    rho = scene.shape.circumradius()
    k = scene.shape.symmetry()
    res = scene.grid.resolution
    f = 2 ** scene.grid.coarse_levels
    lower, upper = [], []
    for a in range(2):
        n0 = res[a] // f
        core = (envelope[1, a] - envelope[0, a]) + 2 * rho
        total = core / (1.0 - 3.0 / n0)          # leaves a margin of 1.5 coarse cells around it
        m = 0.5 * (total - core)
        lower.append(float(envelope[0, a] - rho - m))
        upper.append(float(envelope[1, a] + rho + m))
    shape = [res[0], res[1]]
    if k != 0:
        period = 2 * math.pi / k
        n_theta = max(f, -(-int(math.ceil(res[2] / k)) // f) * f)
        t0 = -0.5 * period / n_theta        # θ = 0 is a cell centre at the target level
        lower.append(t0)
        upper.append(t0 + period)
        shape.append(n_theta)
    return Grid(tuple(lower), tuple(upper), tuple(shape), (False, False) + ((True,) if k != 0 else ()))


def _present(parts: tuple[Parts, ...]) -> tuple[Parts, ...]:
    """The hands' parts without the primitives that no hand of the batch has (a pad of thickness 0):
    the kernel evaluates every primitive it is given, so this is less work for the same clearance."""
    kb = np.any([np.asarray(p.box_active) for p in parts], 0)
    kd = np.any([np.asarray(p.disc_active) for p in parts], 0)
    return tuple(Parts(p.boxes[kb], p.box_active[kb], p.discs[kd], p.disc_active[kd]) for p in parts)


BYTES_PER_CELL = 400   # host memory a check holds per cell of its tree (see memory_estimate)


def finest_cells(spec: GridSpec, target: Grid) -> int:
    """The most cells one check can hold: its root cells plus ``spec.max_cells`` evaluated ones, and
    never more than the uniform grid of the finest level (``target`` refined ``max_refinements``
    times along every axis)."""
    uniform = target.size * 2 ** (target.ndim * max(spec.max_refinements, 0))
    roots = target.size // 2 ** (target.ndim * spec.coarse_levels)
    return int(min(uniform, roots + spec.max_cells))


def workers() -> int:
    """Threads that check scenes at once (:func:`_each`): the host's cores."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def memory_estimate(spec: GridSpec, target: Grid, scenes: int = 1) -> int:
    """Bytes of host memory a check of ``scenes`` scenes may hold at once (a worst case: every scene
    checked at the same time — at most :func:`workers` — reaching its cap): ``finest_cells ×
    BYTES_PER_CELL`` each. Per cell of the tree: its levels, indices and integer box (~70 B), the six
    float32 bounds (24 B), links and flags (~20 B), about six face-adjacency edges (~100 B with their
    copies while the graph is rebuilt) and the float64 copies of the bounds the flood reads (~50 B),
    rounded up for the transient arrays of a kernel batch."""
    return finest_cells(spec, target) * BYTES_PER_CELL * min(scenes, workers())


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation on this host (``MemAvailable`` of
    ``/proc/meminfo``, else the physical memory), or None where neither can be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def prepare(scene: Scene) -> _Prepared:
    """Hand-frame geometry and the target grid of one scene (host side)."""
    p = prepare_many([scene])
    return dataclasses.replace(p, q=p.q[0])


def _samples(shape: Shape, spacing: float) -> jnp.ndarray:
    return jnp.asarray(sampling.pad_to_multiple(shape.boundary_samples(spacing), _cl._BLOCK), jnp.float32)


def _evaluate_cells(geom, grid: Grid, flat_idx: np.ndarray, which: np.ndarray) -> np.ndarray:
    centres = grid.centres(np.stack(np.unravel_index(flat_idx, grid.shape), -1))
    return _cl.evaluate(geom, centres, which, cells=(grid.half_widths(), grid.motion_bound(geom.radius)))


def _crop(region, grid: Grid, multiple: int = 8):
    """Slices of the translation axes around ``region`` (one cell of margin, sizes rounded up to a
    multiple of ``multiple`` to keep the jitted shapes few), or None if it touches the outer ring."""
    if region is None or np.any(region & grid.outer_ring()):
        return None
    t = grid.translation_axes
    out = []
    for a in range(t):
        other = tuple(b for b in range(grid.ndim) if b != a)
        idx = np.nonzero(region.any(axis=other))[0]
        if len(idx) == 0:
            return None
        n = grid.shape[a]
        lo, hi = max(idx[0] - 1, 0), min(idx[-1] + 2, n)
        size = min(n, -(-(hi - lo) // multiple) * multiple)
        hi = min(lo + size, n)
        lo = hi - size
        out.append(slice(lo, hi))
    return tuple(out) + (slice(None),) * (grid.ndim - t)


def _fill(c, start, stop, stop_above, grid: Grid, stats: dict, region=None):
    """Bottleneck fill; with ``region`` (a superset of every cell the fill can reach, e.g. the
    coarser level's ``K⁺``), only on the box around it: the result is the same."""
    box = _crop(region, grid)
    sub = (lambda a: a[box]) if box is not None else (lambda a: a)
    c = np.asarray(c)
    dtype = c.dtype if c.dtype == bool else np.float32
    host = lambda a: np.asarray(sub(a), dtype)  # noqa: E731  (converted here: jnp would convert op by op)
    w, passes, _ = bottleneck_fill(host(c), host(start), np.asarray(sub(stop)), np.asarray(stop_above, dtype),
                                   periodic=grid.periodic)
    stats["fill_passes"] = stats.get("fill_passes", 0) + int(passes)
    if box is None:
        return np.asarray(w)
    full = np.full(grid.shape, False if dtype == bool else -np.inf, dtype)
    full[box] = np.asarray(w)
    return full


def pose_tolerance(component: np.ndarray, grid: Grid, q: np.ndarray, radius: float) -> tuple[float, float, float]:
    """Certified pose-error tolerances of a grasp (lower bounds), from ``component`` = ``K⁻``: cells
    certainly free of the rigid parts and joined to ``q_obj`` through such cells. Every pose in the
    union of its cells lies in the caged free component of ``q_obj``, so an object placed anywhere
    within the returned distances of ``q_obj`` is still caged (and grasped: the soft condition is a
    property of that component). Returns, each the distance from ``q`` to the nearest cell outside
    the component:

    - translation (m): over poses with the same θ;
    - rotation (rad): over poses with the same x, y; at most π (any rotation), π for a grid without
      a θ axis (a disc);
    - ball (m): in the metric ``sqrt(dx² + dy² + (ρ dθ)²)`` (``radius`` = ρ, the object's
      circumradius: no object point moves farther than that distance).
    """
    q = np.asarray(q, np.float64)
    box = _crop(component, grid)
    box = box if box is not None else (slice(None),) * grid.ndim
    outside = ~component[box]
    if not outside.any():
        return 0.0, 0.0, 0.0
    size = grid.cell_size
    gaps = []
    for a in range(grid.ndim):
        n0 = box[a].start or 0
        centre = grid.lower[a] + (n0 + np.arange(outside.shape[a]) + 0.5) * size[a]
        d = q[a] - centre
        if grid.periodic[a]:
            period = grid.upper[a] - grid.lower[a]
            d = np.mod(d + 0.5 * period, period) - 0.5 * period
        gap = np.abs(d) - 0.5 * size[a]
        gaps.append(np.where(gap > 1e-9 * size[a], gap, 0.0))   # q on a cell face touches both cells
    t = grid.translation_axes
    shape1 = lambda a: [-1 if b == a else 1 for b in range(grid.ndim)]  # noqa: E731
    sq_t = sum(gaps[a].reshape(shape1(a)) ** 2 for a in range(t))
    if grid.ndim == t:
        r = float(np.sqrt(np.min(np.where(outside, sq_t, np.inf))))
        return r, math.pi, r
    g_th = gaps[t].reshape(shape1(t))
    same_theta = g_th == 0
    trans = float(np.sqrt(np.min(np.where(outside & same_theta, sq_t, np.inf))))
    same_xy = sq_t == 0
    rot = float(np.min(np.where(outside & same_xy, g_th, np.inf)))
    ball = float(np.sqrt(np.min(np.where(outside, sq_t + (radius * g_th) ** 2, np.inf))))
    return trans, min(rot, math.pi), ball


def _local_pose_tolerance(geom, grid: Grid, q: np.ndarray, hand: int, k_over: np.ndarray
                          ) -> tuple[float, float, float]:
    """Sharper pose tolerances from local refinements around ``q_obj``: the poses the tolerances can
    reach (the nearest cell outside ``K⁺`` bounds them: no pose there is in the component) are
    re-evaluated on cells 4× finer along θ and 2× along x, y (4× without a θ axis: the rotation term of
    δ dominates at the usual resolutions), with boundary samples to match — a block around ``q_obj``
    for the translation and ball tolerances, and a thin column along θ through ``q_obj`` for the
    rotation tolerance. In each, the certainly free cells joined to ``q_obj`` inside it form a smaller
    ``K⁻`` (a path inside is a path) and its border counts as outside. Same certificate, smaller δ."""
    reach = pose_tolerance(k_over, grid, q, geom.radius)            # upper bounds, per kind
    t = grid.translation_axes
    if grid.ndim == t:
        trans, _, _ = _block_tolerance(geom, grid, q, hand, reach[0], 0.0)
        return trans, math.pi, trans
    rho = max(geom.radius, 1e-12)
    trans, _, ball = _block_tolerance(geom, grid, q, hand, max(reach[0], reach[2]), reach[2] / rho)
    _, rot, _ = _block_tolerance(geom, grid, q, hand, 0.0, reach[1])
    return trans, rot, ball


def _block_tolerance(geom, grid: Grid, q, hand: int, radius_xy: float, radius_theta: float):
    """Pose tolerances on one refined block around ``q`` reaching ``radius_xy`` (m) and
    ``radius_theta`` (rad) beyond it (see :func:`_local_pose_tolerance`)."""
    size = grid.cell_size
    t = grid.translation_axes
    lower, upper, shape, periodic = [], [], [], []
    for a in range(grid.ndim):
        radius = radius_xy if a < t else radius_theta
        whole = grid.periodic[a] and 2 * radius >= grid.upper[a] - grid.lower[a]
        periodic.append(whole)
        f = 4 if (a >= t or grid.ndim == t) else 2
        if whole:                                                # the whole θ period, wrapping
            lo, n = grid.lower[a], grid.shape[a]
        else:
            k = int(np.floor((q[a] - grid.lower[a]) / size[a]))
            m = int(np.ceil(radius / size[a])) + 1
            step = 8 // f                                        # n * f a multiple of 8: few jitted shapes
            n = -(-(2 * m + 1) // step) * step
            lo = grid.lower[a] + (k - m) * size[a]
        lower.append(lo)
        upper.append(lo + n * size[a])
        shape.append(n * f)
    block = Grid(tuple(lower), tuple(upper), tuple(shape), tuple(periodic), t)
    if block.size > 2_000_000:                                   # too large to be worth it
        return 0.0, 0.0, 0.0
    h = min(geom.spacing, block.motion_bound(geom.radius))
    fine = dataclasses.replace(geom, spacing=h, samples=_samples(geom.shape, h))
    b = _evaluate_cells(fine, block, np.arange(block.size), np.full(block.size, hand))
    free = (b[0] > 0).reshape(block.shape)
    border = np.zeros(block.shape, bool)
    for a in range(block.ndim):
        if block.periodic[a]:
            continue
        idx = [slice(None)] * block.ndim
        idx[a] = [0, -1]
        border[tuple(idx)] = True
    free &= ~border
    seed = block.cells_containing(q) & free
    if not seed.any():
        return 0.0, 0.0, 0.0
    w, _, _ = bottleneck_fill(jnp.asarray(free), jnp.asarray(seed), jnp.zeros(block.shape, bool),
                              jnp.asarray(False), periodic=block.periodic)
    return pose_tolerance(np.asarray(w), block, q, geom.radius)


def check(scene: Scene, keep_fields: bool = True) -> CageResult:
    """Certified caging-based-grasp check of one scene (see the module docstring). A 3D scene
    (:class:`cagejax.caging3d.Scene3D`) goes to :func:`cagejax.caging3d.check3d` (its result
    has no C-space fields: ``keep_fields`` is ignored there)."""
    if getattr(scene, "dimension", 2) == 3:
        from .caging3d import check3d
        return check3d(scene)
    return check_many([scene], keep_fields)[0]


def check_many(scenes: list[Scene], keep_fields: bool = False, envelope: np.ndarray | None = None
               ) -> list[CageResult]:
    """Certified checks of scenes that share the object, the hand family and its static structure and
    the grid spec (hand parameters, object poses and hand placements may differ): the geometry of all
    their hands is prepared once, on one shared root grid (covering ``envelope`` too, see
    :func:`prepare_many`, so a sweep's results do not depend on how it is batched), and each scene is
    then checked on its own sparse cells (:func:`cagejax.cspace.sparse.run`), the scenes concurrently
    on the host's cores (:func:`_each`). Each result is what :func:`check` gives on that scene with the
    same envelope; ``timings`` are the scene's own, ``stats['batch_size']`` the batch's size.
    ``keep_fields``: also paint the final cells onto the target-resolution grid
    (:class:`CSpace`, for plots and witnesses)."""
    prep = prepare_many(scenes, envelope)
    return _each(lambda b: _finish(scenes[b], prep, b, len(scenes), keep_fields), range(len(scenes)))


def _finish(scene: Scene, prep: _Prepared, b: int, batch: int, keep_fields: bool) -> CageResult:
    """Scene ``b`` of ``prep``: the sparse check, then (for a grasp) the pose tolerances and (with
    ``keep_fields``) the C-space fields on the target grid."""
    spec = scene.grid
    out = _sparse.run(prep, b, spec)
    res = out.result
    stats = dict(res.stats, batch_size=batch)
    target, q = prep.target, prep.q[b]
    cs, tol = None, (None, None, None)
    if out.masks and (keep_fields or res.verdict == "grasp"):
        t0 = time.perf_counter()
        fields, masks = _sparse.rasterize(out.tree, target.shape, spec.coarse_levels, out.masks)
        if res.verdict == "grasp":
            tol = pose_tolerance(masks["under"], target, q, prep.geom.radius)
            local = _local_pose_tolerance(prep.geom, target, q, b, masks["over"])
            tol = tuple(max(x, y) for x, y in zip(tol, local))
        if keep_fields:
            cs = CSpace(target, fields, None, masks["over"], masks["under"], q, tuple(float(v) for v in scene.hand_pose))
            nominal = cs.nominal_passable()
            seed = target.cells_containing(q)
            seed_value = np.maximum(nominal, 0.0) if res.interference is False else nominal
            start = np.where(seed, seed_value, np.where(masks["under"], 0.0, -np.inf))
            fill = _fill(nominal, start, np.zeros(target.shape, bool), np.inf, target, {})
            cs = dataclasses.replace(cs, fill=fill)
        res.timings["total_s"] += time.perf_counter() - t0
    return CageResult(**dict({f.name: getattr(res, f.name) for f in dataclasses.fields(_sparse.SparseResult)},
                             stats=stats), resolution=list(target.shape), cspace=cs,
                      pose_tolerance_translation=tol[0], pose_tolerance_rotation=tol[1], pose_tolerance_ball=tol[2])
