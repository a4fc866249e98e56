"""The caging-based-grasp check (DESIGN §1, paper eqs. 4–10) with certified three-valued verdicts.

Pipeline of :func:`check`:

1. Place the hand (at ``hand_pose``) and the object in the world frame; build the C-space grid:
   translations over the parts' bounding box grown by the object's circumradius ρ plus a margin, and
   the rotation axis over one period of the object's rotational symmetry (dropped altogether for a
   shape with continuous symmetry, such as a disc).
2. Decide ``q_obj ∈ Cfree`` by a point certificate (refining the boundary sampling if needed).
3. Evaluate the certified clearance bounds on a coarse grid, then refine only the cells that are
   *boundary* (neither certainly free nor certainly blocked, for the rigid or the rigid+soft parts)
   and that lie in the over-approximated component of ``q_obj``; repeat down to the requested
   resolution, and further (up to ``max_refinements`` levels) while the answer is unknown.
4. At each level, flood fills (boolean, to convergence) from the cells containing ``q_obj`` give the
   over-approximated component ``K⁺`` (boundary counted free) and the under-approximated one ``K⁻``
   (boundary counted blocked). Caged is certain if ``K⁺`` misses ``Qdist``; escape is certain if ``K⁻`` reaches it.
   The soft condition ``C'free ∩ ICS(q_obj) = ∅`` is certain if every cell of ``K⁺`` is certainly
   blocked by rigid ∪ soft parts, certainly false if a cell of ``K⁻`` is certainly free of them.
5. Measures from the nominal clearance at the finest level: escape clearance (max-min bottleneck
   fill to ``Qdist``; negative = penetration needed to escape), capture measure (volume of the
   nominal ``ICS(q_obj)`` in m²·rad, counted over a full turn of θ), deformation depth (``-max c'``
   over it: how far the soft parts are squeezed at the best pose).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import jax.numpy as jnp
import numpy as np

from .cspace import clearance as _cl
from .cspace.grid import Grid, children, upsample
from .cspace.topology import bottleneck_fill
from .geometry import sampling, sdf as _sdf
from .hands.base import Hand
from .shapes.base import Shape

VERDICTS = ("grasp", "cage_only", "not_caged", "interference", "unknown")


@dataclasses.dataclass(frozen=True)
class GridSpec:
    """How finely to look. ``resolution``: cells along x, y and θ (θ counted over a full turn; the
    engine uses ``resolution[2] / k`` cells over the period ``2π/k`` of a ``k``-fold symmetric shape).
    ``coarse_levels``: halvings below ``resolution`` where the adaptive evaluation starts.
    ``max_refinements``: extra halvings allowed while the verdict is unknown. ``sample_spacing``: object
    boundary sample spacing ``h`` in metres (None: half the motion bound δ of a target cell).
    ``max_cells``: cap on the cells of the finest dense grid (memory)."""
    resolution: tuple[int, int, int] = (128, 128, 64)
    coarse_levels: int = 2
    max_refinements: int = 2
    sample_spacing: float | None = None
    max_cells: int = 1 << 24


@dataclasses.dataclass(frozen=True)
class Scene:
    """One hand configuration and object pose. ``pose`` = ``[x, y, θ]`` of the object in the hand
    frame (m, rad); ``hand_pose`` places the hand in the world (for invariance checks)."""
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


@dataclasses.dataclass(frozen=True)
class CSpace:
    """The finest C-space fields of a check, for plots: ``fields[6, *grid.shape]`` (lower, nominal,
    upper clearance for rigid, then rigid+soft parts), the nominal fill from ``q_obj`` and the
    certified component masks."""
    grid: Grid
    fields: np.ndarray
    fill: np.ndarray
    component_over: np.ndarray
    component_under: np.ndarray
    q_obj: np.ndarray


@dataclasses.dataclass(frozen=True)
class CageResult:
    verdict: str
    grasp: bool | None
    caged: bool | None
    soft_deformation: bool | None
    interference: bool | None
    escape_clearance: float | None
    capture_measure: float | None
    deformation_depth: float | None
    resolution: list[int]
    timings: dict
    stats: dict
    cspace: CSpace | None = dataclasses.field(default=None, repr=False, compare=False)

    def to_json(self) -> dict[str, Any]:
        """The JSON object of ``cagejax check --json`` (DESIGN §4). Lengths in m, capture in m²·rad."""
        d = {k: getattr(self, k) for k in ("verdict", "grasp", "caged", "soft_deformation", "interference",
                                           "escape_clearance", "capture_measure", "deformation_depth",
                                           "resolution", "timings")}
        d.update(self.stats)
        return d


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
    q: np.ndarray            # object configuration in grid coordinates (x, y[, θ])
    period: float | None     # θ period (None: rotation axis dropped)


def prepare(scene: Scene) -> _Prepared:
    """World-frame geometry and the target grid of a scene (host side)."""
    hp = jnp.asarray(scene.hand_pose, jnp.float32)
    rigid = scene.hand.rigid_parts()
    soft = scene.hand.soft_parts()
    bb_r, bb_s = rigid.bounds(scene.hand_pose), soft.bounds(scene.hand_pose)
    bb_all = np.stack([np.minimum(bb_r[0], bb_s[0]), np.maximum(bb_r[1], bb_s[1])]) if bool(np.any(np.asarray(soft.active()))) else bb_r
    rho = scene.shape.circumradius()
    k = scene.shape.symmetry()
    res = scene.grid.resolution
    f = 2 ** scene.grid.coarse_levels
    lower, upper = [], []
    for a in range(2):
        n0 = res[a] // f
        core = (bb_all[1, a] - bb_all[0, a]) + 2 * rho
        total = core / (1.0 - 3.0 / n0)          # leaves a margin of 1.5 coarse cells around it
        m = 0.5 * (total - core)
        lower.append(float(bb_all[0, a] - rho - m))
        upper.append(float(bb_all[1, a] + rho + m))
    shape = [res[0], res[1]]
    x, y = np.asarray(_sdf.apply_pose(hp, jnp.asarray(scene.pose[:2], jnp.float32)))
    q = [float(x), float(y)]
    period = None
    if k != 0:
        period = 2 * math.pi / k
        n_theta = max(f, -(-int(math.ceil(res[2] / k)) // f) * f)
        t0 = -0.5 * period / n_theta        # θ = 0 is a cell centre at the target level
        lower.append(t0)
        upper.append(t0 + period)
        shape.append(n_theta)
        q.append(float(scene.hand_pose[2] + scene.pose[2]))
    target = Grid(tuple(lower), tuple(upper), tuple(shape), (False, False) + ((True,) if period else ()))
    q = target.wrap(np.asarray(q))
    h = scene.grid.sample_spacing or target.motion_bound(rho)
    geom = _cl.Geometry(scene.shape, rigid, soft, hp, _samples(scene.shape, h), h, rho, bb_r, bb_all)
    return _Prepared(geom, target, q, period)


def _samples(shape: Shape, spacing: float) -> jnp.ndarray:
    return jnp.asarray(sampling.pad_to_multiple(shape.boundary_samples(spacing)), jnp.float32)


def _point_interference(geom: _cl.Geometry, q: np.ndarray, refinements: int, counter: dict):
    """Certified ``q ∈ Cfree`` test: True = certainly interferes, False = certainly free, None."""
    for _ in range(refinements + 1):
        raw = _cl.evaluate(geom, q[None], counter)
        b = _cl.bounds(geom, raw, q[None], np.zeros(len(q)), 0.0)
        if b[2, 0] < 0:
            return True
        if b[0, 0] > 0:
            return False
        h = geom.spacing / 4
        geom = dataclasses.replace(geom, spacing=h, samples=_samples(geom.shape, h))
    return None


def _evaluate_cells(geom, grid: Grid, flat_idx: np.ndarray, counter: dict) -> np.ndarray:
    centres = grid.centres(np.stack(np.unravel_index(flat_idx, grid.shape), -1))
    raw = _cl.evaluate(geom, centres, counter)
    return _cl.bounds(geom, raw, centres, grid.half_widths(), grid.motion_bound(geom.radius))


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
    w, passes, _ = bottleneck_fill(jnp.asarray(sub(c), dtype), jnp.asarray(sub(start), dtype),
                                   jnp.asarray(sub(stop)), jnp.asarray(stop_above, dtype), periodic=grid.periodic)
    stats["fill_passes"] = stats.get("fill_passes", 0) + int(passes)
    if box is None:
        return np.asarray(w)
    full = np.full(grid.shape, False if dtype == bool else -np.inf, dtype)
    full[box] = np.asarray(w)
    return full


def _analyse(fields, grid: Grid, q, interference, known_under, region, stats):
    """Certain conditions at one level. ``known_under``: cells already known to be in ``K⁻`` (the
    upsampled ``K⁻`` of the coarser level: children of free cells are free and stay connected), used
    as extra seeds — the thresholded fills are the same, in fewer passes. ``region``: the upsampled
    ``K⁺`` of the coarser level (``K⁺`` only shrinks under refinement), or None."""
    lo_r, _, hi_r, lo_s, _, hi_s = fields
    outer = grid.outer_ring()
    seed = grid.cells_containing(q) | known_under
    never = np.zeros(grid.shape, bool)
    passable = hi_r >= 0                         # not certainly blocked
    k_over = _fill(passable, seed & passable, never, False, grid, stats, region)
    reach_over = bool(np.any(k_over & outer))
    soft_true = not bool(np.any(k_over & (hi_s >= 0)))
    caged = True if (interference is False and not reach_over) else None
    soft = True if soft_true else None
    k_under = known_under
    if caged is None or soft is None:
        free = lo_r > 0                          # certainly free
        k_under = _fill(free, seed & free, outer, False, grid, stats, region) | known_under
        escapes = bool(np.any(k_under & outer))
        if escapes:
            caged, soft = False, False       # Qdist cells are certainly free of every part
        elif soft is None and np.any(k_under & (lo_s > 0)):
            soft = False
    return caged, soft, k_over, k_under


def check(scene: Scene, keep_fields: bool = True) -> CageResult:
    """Certified caging-based-grasp check of one scene (see the module docstring)."""
    t_start = time.perf_counter()
    spec = scene.grid
    prep = prepare(scene)
    geom, q = prep.geom, prep.q
    counter: dict = {}
    stats: dict = {}
    t_clear = 0.0
    t0 = time.perf_counter()
    interference = _point_interference(geom, q, spec.max_refinements + 2, counter)
    t_clear += time.perf_counter() - t0
    if interference is True:
        grid = prep.target
        stats.update(_stats(counter, grid, prep, geom, 0, []))
        return CageResult("interference", False, False, None, True, None, None, None, list(grid.shape),
                          _timings(t_start, t_clear, 0.0), stats)

    grid = prep.target.coarsened(spec.coarse_levels)
    t0 = time.perf_counter()
    fields = _evaluate_cells(geom, grid, np.arange(grid.size), counter).reshape((6,) + grid.shape)
    t_clear += time.perf_counter() - t0
    t_fill = 0.0
    level = 0
    refinements = 0
    per_level = []
    k_under = np.zeros(grid.shape, bool)
    region = None
    while True:
        t0 = time.perf_counter()
        caged, soft, k_over, k_under = _analyse(fields, grid, q, interference, k_under, region, stats)
        t_fill += time.perf_counter() - t0
        at_target = level >= spec.coarse_levels
        certain = verdict_of(interference, caged, soft) != "unknown"
        if at_target and (certain or refinements >= spec.max_refinements
                          or grid.refined().size > spec.max_cells):
            break
        boundary = ~((fields[0] > 0) | (fields[2] < 0)) | ~((fields[3] > 0) | (fields[5] < 0))
        refine = boundary & k_over
        per_level.append({"shape": list(grid.shape), "refined_fraction": float(refine.mean())})
        if at_target:
            refinements += 1
            delta_next = grid.refined().motion_bound(geom.radius)
            if geom.spacing > delta_next:
                h = 0.5 * delta_next
                geom = dataclasses.replace(geom, spacing=h, samples=_samples(geom.shape, h))
        t0 = time.perf_counter()
        idx = children(grid, refine)
        k_under = upsample(k_under)
        region = upsample(k_over)
        grid = grid.refined()
        fields = np.stack([upsample(f) for f in fields]).reshape(6, -1)
        fields[:, idx] = _evaluate_cells(geom, grid, idx, counter)
        fields = fields.reshape((6,) + grid.shape)
        t_clear += time.perf_counter() - t0
        level += 1

    t0 = time.perf_counter()
    outer = grid.outer_ring()
    seed = grid.cells_containing(q)
    # warm start: cells of K⁻ are joined to q_obj through cells of positive clearance, so 0 is below
    # their nominal fill value. A certainly free q_obj has clearance >= 0 whatever its cell centre says.
    seed_value = np.maximum(fields[1], 0.0) if interference is False else fields[1]
    start = np.where(seed, seed_value, np.where(k_under, 0.0, -np.inf))
    w_nom = _fill(fields[1], start, np.zeros(grid.shape, bool), np.inf, grid, stats)
    t_fill += time.perf_counter() - t0
    k_nom = w_nom >= 0
    enclosed = bool(np.any(k_nom)) and not bool(np.any(k_nom & outer))
    escape_clearance = float(np.max(w_nom[outer]))
    scale = 2 * math.pi / prep.period if prep.period else 2 * math.pi
    capture = float(np.count_nonzero(k_nom) * grid.cell_volume() * scale) if enclosed else None
    depth = float(-np.max(fields[4][k_nom])) if enclosed else None
    grasp = _and3(caged, soft)
    stats.update(_stats(counter, grid, prep, geom, refinements, per_level))
    cs = CSpace(grid, fields, w_nom, k_over, k_under, q) if keep_fields else None
    return CageResult(verdict_of(interference, caged, soft), grasp, caged, soft, interference,
                      escape_clearance, capture, depth, list(grid.shape), _timings(t_start, t_clear, t_fill), stats, cs)


def _stats(counter, grid, prep, geom, refinements, per_level):
    return {
        "cells_evaluated": counter.get("configs", 0),
        "sdf_evaluations": counter.get("sdf_evals", 0),
        "dense_cells": grid.size,
        "theta_period": prep.period,
        "refinements": refinements,
        "sample_spacing": geom.spacing,
        "cell_size": [float(v) for v in grid.cell_size],
        "levels": per_level,
    }


def _timings(t_start, t_clear, t_fill):
    return {"total_s": time.perf_counter() - t_start, "clearance_s": t_clear, "topology_s": t_fill}
