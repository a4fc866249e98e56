"""The dense certified engine that the sparse one replaced, kept only as a slow reference for tests and
benchmarks: it refines whole grids, halving every axis of the cells it refines at once, and floods dense
boolean grids to convergence. Same certificate as :func:`cagejax.check` (docs/conditions.md), so
wherever both are certain they must agree, and wherever this one is certain at a resolution the
sparse engine must be certain too when allowed the same finest level.

:func:`check_dense` / :func:`check_many_dense` take the scenes of :func:`cagejax.check`; their
``GridSpec.max_refinements`` counts the extra halvings of the whole grid allowed while the verdict
is unknown (the grid stops refining when its next level would exceed ``max_dense_cells``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from cagejax.caging import CSpace, _crop, _each, _evaluate_cells, _fill, _and3, _local_pose_tolerance, _samples, \
    pose_tolerance, prepare_many, verdict_of
from cagejax.cspace import clearance as _cl
from cagejax.cspace.grid import children, upsample


@dataclasses.dataclass(frozen=True)
class DenseResult:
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
    pose_tolerance_translation: float | None = None   # m
    pose_tolerance_rotation: float | None = None      # rad
    pose_tolerance_ball: float | None = None          # m, in the (x, y, ρ·θ) metric

    def to_json(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in ("verdict", "grasp", "caged", "soft_deformation", "interference",
                                           "escape_clearance", "capture_measure", "deformation_depth",
                                           "pose_tolerance_translation", "pose_tolerance_rotation",
                                           "pose_tolerance_ball", "resolution", "timings")}
        d.update(self.stats)
        return d


def _point_interference(geom: _cl.Geometry, q: np.ndarray, refinements: int) -> list:
    """Certified ``q[b] ∈ Cfree`` tests (hand ``b``): True = certainly interferes, False = certainly
    free, None = unknown after ``refinements`` finer boundary samplings."""
    out = [None] * len(q)
    todo = np.arange(len(q))
    for _ in range(refinements + 1):
        b = _cl.evaluate(geom, q[todo], todo, cells=(np.zeros(q.shape[1]), 0.0))   # points: zero-size cells
        for j, i in enumerate(todo):
            out[i] = True if b[2, j] < 0 else (False if b[0, j] > 0 else None)
        todo = np.array([i for i in todo if out[i] is None], np.int64)
        if len(todo) == 0:
            break
        h = geom.spacing / 4
        geom = dataclasses.replace(geom, spacing=h, samples=_samples(geom.shape, h))
    return out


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


def check_dense(scene, keep_fields: bool = True, max_dense_cells: int = 1 << 24) -> DenseResult:
    """The dense engine's check of one scene."""
    return check_many_dense([scene], keep_fields, max_dense_cells=max_dense_cells)[0]


def check_many_dense(scenes, keep_fields: bool = False, envelope: np.ndarray | None = None,
                     max_dense_cells: int = 1 << 24) -> list[DenseResult]:
    """Certified checks of scenes that share the object, the hand family, the hand pose and the grid
    spec (hand parameters and object poses may differ): one shared grid, every level's cells of all
    scenes evaluated together (in fixed-size chunks of one hand each), the scenes' fills and measures
    computed concurrently on the host's cores (:func:`_each`). Each result is what :func:`check`
    gives on that scene's grid; ``timings`` are those of the whole batch (``stats['batch_size']``).
    ``envelope``: a box the grid must cover as well (see :func:`prepare_many`)."""
    t_start = time.perf_counter()
    spec = scenes[0].grid
    prep = prepare_many(scenes, envelope)
    geom, q = prep.geom, prep.q
    n = len(scenes)
    cells = np.zeros(n, np.int64)
    sdf_evals = np.zeros(n, np.int64)
    stats = [dict() for _ in range(n)]
    timing = {"clearance": 0.0, "topology": 0.0}

    def evaluate(grid, idx, which):
        t0 = time.perf_counter()
        out = _evaluate_cells(geom, grid, idx, which)
        np.add.at(cells, which, 1)
        np.add.at(sdf_evals, which, _cl.sdf_evaluations_per_config(geom))
        timing["clearance"] += time.perf_counter() - t0
        return out

    t0 = time.perf_counter()
    interference = _point_interference(geom, q, spec.max_refinements + 2)
    np.add.at(cells, np.arange(n), 1)
    timing["clearance"] += time.perf_counter() - t0
    scale = 2 * math.pi / prep.period if prep.period else 2 * math.pi
    results: list[DenseResult | None] = [None] * n

    def common(b, grid, refinements, per_level):
        return dict(stats[b], cells_evaluated=int(cells[b]), sdf_evaluations=int(sdf_evals[b]), batch_size=n,
                    theta_period=prep.period, sample_spacing=geom.spacing, dense_cells=grid.size,
                    refinements=refinements, levels=list(per_level), cell_size=[float(v) for v in grid.cell_size])

    for b in range(n):
        if interference[b] is True:
            results[b] = DenseResult("interference", False, False, None, True, None, None, None,
                                    list(prep.target.shape), {}, common(b, prep.target, 0, []))

    def finish(b, fb, k_over_b, k_under_b, caged_b, soft_b, grid, refinements, per_level):
        """Measures from the nominal fill at this scene's finest level, and its result."""
        outer = grid.outer_ring()
        seed = grid.cells_containing(q[b])
        # warm start: cells of K⁻ are joined to q_obj through cells of positive clearance, so 0 is below
        # their nominal fill value. A certainly free q_obj has clearance >= 0 whatever its cell centre says.
        seed_value = np.maximum(fb[1], 0.0) if interference[b] is False else fb[1]
        start = np.where(seed, seed_value, np.where(k_under_b, 0.0, -np.inf))
        w_nom = _fill(fb[1], start, np.zeros(grid.shape, bool), np.inf, grid, stats[b])
        k_nom = w_nom >= 0
        enclosed = bool(np.any(k_nom)) and not bool(np.any(k_nom & outer))
        cs = CSpace(grid, fb, w_nom, k_over_b, k_under_b, q[b], tuple(float(v) for v in scenes[b].hand_pose)) \
            if keep_fields else None
        verdict = verdict_of(interference[b], caged_b, soft_b)
        tol = (None, None, None)
        if verdict == "grasp":
            # K⁻ at this level (a scene certain early carries only the coarser levels' K⁻)
            free = fb[0] > 0
            k_under_b = _fill(free, (seed | k_under_b) & free, np.zeros(grid.shape, bool), False, grid, stats[b],
                              k_over_b) | k_under_b
            tol = pose_tolerance(k_under_b, grid, q[b], geom.radius)
            local = _local_pose_tolerance(geom, grid, q[b], b, k_over_b)
            tol = tuple(max(x, y) for x, y in zip(tol, local))
        results[b] = DenseResult(
            verdict, _and3(caged_b, soft_b), caged_b, soft_b,
            interference[b], float(np.max(w_nom[outer])),
            float(np.count_nonzero(k_nom) * grid.cell_volume() * scale) if enclosed else None,
            float(-np.max(fb[4][k_nom])) if enclosed else None,
            list(grid.shape), {}, common(b, grid, refinements, per_level), cs, *tol)

    # the scenes still being refined ("live"), as rows of the arrays below
    live = [b for b in range(n) if results[b] is None]
    grid = prep.target.coarsened(spec.coarse_levels)
    m = len(live)
    fields = np.zeros((m, 6) + grid.shape, np.float32)
    if live:
        every = np.tile(np.arange(grid.size), m)
        which = np.repeat(np.array(live), grid.size)
        fields = evaluate(grid, every, which).reshape((6, m) + grid.shape).swapaxes(0, 1).copy()
    k_under = np.zeros((m,) + grid.shape, bool)
    k_over = np.zeros((m,) + grid.shape, bool)
    region = [None] * m
    caged, soft = [None] * m, [None] * m
    level = refinements = 0
    per_level = []
    while live:
        t0 = time.perf_counter()
        analysed = _each(lambda i: _analyse(fields[i], grid, q[live[i]], interference[live[i]], k_under[i],
                                            region[i], stats[live[i]]), range(len(live)))
        for i, row in enumerate(analysed):
            caged[i], soft[i], k_over[i], k_under[i] = row
        timing["topology"] += time.perf_counter() - t0
        if level >= spec.coarse_levels:                 # at or beyond the target resolution
            last = refinements >= spec.max_refinements or grid.refined().size > max_dense_cells
            done = {i for i, b in enumerate(live) if last or verdict_of(interference[b], caged[i], soft[i]) != "unknown"}
            t0 = time.perf_counter()
            _each(lambda i: finish(live[i], fields[i], k_over[i], k_under[i], caged[i], soft[i], grid, refinements,
                                   per_level), sorted(done))
            timing["topology"] += time.perf_counter() - t0
            keep = [i for i in range(len(live)) if i not in done]
            if not keep:
                break
            live = [live[i] for i in keep]
            fields, k_over, k_under = fields[keep], k_over[keep], k_under[keep]
            caged, soft = [caged[i] for i in keep], [soft[i] for i in keep]
            refinements += 1
            delta_next = grid.refined().motion_bound(geom.radius)
            if geom.spacing > delta_next:
                h = 0.5 * delta_next
                geom = dataclasses.replace(geom, spacing=h, samples=_samples(geom.shape, h))
        m = len(live)
        f = fields
        boundary = ~((f[:, 0] > 0) | (f[:, 2] < 0)) | ~((f[:, 3] > 0) | (f[:, 5] < 0))
        refine = boundary & k_over
        per_level.append({"shape": list(grid.shape), "refined_fraction": float(refine.mean())})
        parts = [children(grid, refine[i]) for i in range(m)]
        idx = np.concatenate(parts)
        which = np.repeat(np.array(live), [len(p) for p in parts])
        rows = np.repeat(np.arange(m), [len(p) for p in parts])
        k_under = upsample(k_under, batch_axes=1)
        region = [upsample(k_over[i]) for i in range(m)]
        k_over = upsample(k_over, batch_axes=1)
        grid = grid.refined()
        fields = upsample(fields, batch_axes=2).reshape((m, 6, grid.size))
        if len(idx):
            fields[rows, :, idx] = evaluate(grid, idx, which).T
        fields = fields.reshape((m, 6) + grid.shape)
        level += 1

    timings = {"total_s": time.perf_counter() - t_start, "clearance_s": timing["clearance"],
               "topology_s": timing["topology"]}
    return [dataclasses.replace(r, timings=timings) for r in results]
