"""Benchmark of the certified 3D check on the paper's spatial scenarios (docs/pipeline.md).

    python bench/check3d.py [--repeats N] [--configs GLOB] [--set KEY=VALUE ...] [--json FILE]

For every 3D config matching ``--configs`` (default: ``configs/fig9_*`` to ``configs/fig15_*`` of this
repository), at the config's own ``grid:`` (``--set grid.max_seconds=10`` etc. override config keys as
``cagejax check --set`` does), one *fresh worker process* (JAX's persistent compilation
cache disabled, nothing jitted yet) measures:

- **first call**: one :func:`cagejax.check`; ``compile s`` = first call − warm median;
- **warm**: ``--repeats`` (>= 5) further checks: median, min, max; the verdict of every call;
- **work against a uniform grid**: ``stats['cells_evaluated']`` and ``stats['sdf_evaluations']`` of the
  check against a uniform grid of cells of the check's *finest* cell size on every axis over the same
  box of translations, times the rotation cells a uniform grid at the finest rotation level needs (one
  for a sphere, whose rotations do not matter), at the same SDF evaluations per cell
  (:func:`uniform_grid`; the SDF evaluations per cell of the check, whose sample spacing is refined
  too, so the uniform figure is a lower bound of what a uniform grid at the finest spacing would cost);
  the target is at most 10 %;
- **kernel throughput**: :func:`cagejax.cspace.clearance3d.raw_clearance` alone on one full chunk
  (``CHUNKS[1]`` poses spread over the check's box of translations; random rotations unless the shape
  is a sphere), in point-SDF evaluations/s (counted as the check counts them) and GFLOP/s (flops counted
  from its jaxpr by ``check2d.jaxpr_flops``), and its ratio to the machine's fused float32 peak (the best
  compute-bound throughput of a jitted multiply-add loop seen in this run, ``check2d.fused_fma_throughput``,
  measured by the parent and again by each worker right before the kernel); ``threads ×``: the time of
  ``clearance3d.evaluate`` on 8 chunks' worth of poses with its calls on one thread over its time with
  them on the host's threads, as the check runs them;
- **peak memory**: ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` of the worker at its end.

A config whose shape the certified 3D check does not take yet is listed as *refused* with the loader's
message (nothing is timed for it). All throughputs are best-of-repeats; times are medians unless
called otherwise. Nothing here asserts on time: the targets are printed beside the numbers.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import resource
import subprocess
import sys
import time

BENCH = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(BENCH)
sys.path.insert(0, BENCH)
import check2d  # noqa: E402  (the machine limits, flop counting and table helpers of the 2D benchmark)

DEFAULT_GLOB = os.path.join(REPO, "configs", "fig[19]*.yaml")
MARK = "CHECK3D_RESULT "
TARGETS = {"warm_s": 60.0, "uniform_fraction": 0.10, "rss_mib": 2048.0}


def _is_3d(path: str) -> bool:
    import yaml
    from cagejax.shapes3d import SHAPES_3D
    with open(path, encoding="utf-8") as f:
        data = yaml.safe_load(f)
    return isinstance(data, dict) and (data.get("object") or {}).get("shape") in SHAPES_3D


def uniform_grid(scene, stats: dict) -> dict:
    """Cells of a uniform grid at the check's finest cell size over the check's box of translations
    (per axis ``ceil(box extent / finest cell)``), times the rotation cells of a uniform grid at the
    check's finest rotation level over the same root rotation cells (``rotation_roots · 2^(level·d)``,
    ``d`` = 2 for axis directions, 3 for rotations; 1 for a sphere, whose rotations do not matter), and
    the SDF evaluations those cells would cost at the check's SDF evaluations per cell."""
    import numpy as np
    from cagejax.caging3d import pose_space_kind, translation_box

    lower, width, root, _ = translation_box(scene.shape, scene.hand, scene.grid)
    extent = np.asarray(width) * np.asarray(root)
    finest = np.asarray(stats["finest_cell"][:3], np.float64)
    per_axis = [int(math.ceil(e / f - 1e-9)) for e, f in zip(extent, finest)]
    kind, _ = pose_space_kind(scene.shape)
    if kind == "translations":
        rotations = 1
    else:
        level = int(stats["max_level"][3])
        rotations = int(stats["rotation_roots"]) * 2 ** (level * (2 if kind == "directions" else 3))
    cells = math.prod(per_axis) * rotations
    per_cell = stats["sdf_evaluations"] / max(stats["cells_evaluated"], 1)
    return {"translation_cells_per_axis": per_axis, "rotation_cells": rotations, "cells": cells,
            "sdf_evaluations": cells * per_cell, "cells_fraction": stats["cells_evaluated"] / cells,
            "sdf_fraction": stats["sdf_evaluations"] / (cells * per_cell)}


EVALUATE_CHUNKS = 8     # full chunks of poses handed to clearance3d.evaluate at once (its threads)


def kernel_throughput(scene, reps: int = 10) -> dict:
    """``raw_clearance`` on one full chunk of poses of ``scene`` over the check's box of translations,
    and ``clearance3d.evaluate`` on :data:`EVALUATE_CHUNKS` of them, its calls on one thread and on the
    host's threads (``caging.workers``): ``evaluate_speedup`` = the first time over the second."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from cagejax.caging3d import translation_box
    from cagejax.cspace import clearance3d as cl

    shape, hand = scene.shape, scene.hand
    lower, width, root, _ = translation_box(shape, hand, scene.grid)
    upper = lower + np.asarray(width) * np.asarray(root)
    rho = float(shape.circumradius())
    skeleton = shape.skeleton() is not None
    # the check's own sampling where it is known (a sphere: its skeleton, spacing ρ); else ρ/16
    spacing = rho if shape.symmetry() == "all" else rho / 16
    geom = cl.geometry(shape, hand.rigid_parts(), hand.soft_parts(), spacing,
                       translation_box=np.stack([lower, upper]), use_skeleton=True if skeleton else None,
                       use_hand_skeleton=not skeleton)
    n = cl.CHUNKS[1]
    rng = np.random.default_rng(0)
    pos = jnp.asarray(lower + rng.random((n, 3)) * (upper - lower), jnp.float32)
    if shape.symmetry() == "all":
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    else:
        quat = rng.normal(size=(n, 4))
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    quat = jnp.asarray(quat, jnp.float32)
    args = cl.kernel_arrays(geom) + (cl.kernel_factor(geom), pos, quat)
    cl.raw_clearance(*args).block_until_ready()
    best, med = check2d._best_and_median(lambda: cl.raw_clearance(*args).block_until_ready(), reps)
    total, whiles = check2d.jaxpr_flops(jax.make_jaxpr(cl.raw_clearance)(*args).jaxpr)
    fl, ev = total / n, cl.sdf_evaluations_per_config(geom)
    # clearance3d.evaluate on EVALUATE_CHUNKS chunks: its calls on the host's threads, as the check runs
    m = EVALUATE_CHUNKS * n
    pos_m = lower + rng.random((m, 3)) * (upper - lower)
    quat_m = np.tile(np.asarray(quat[:1], np.float64), (m, 1)) if shape.symmetry() == "all" else rng.normal(size=(m, 4))
    from cagejax import caging
    timed = {}
    for threads in (1, caging.workers()):
        real, caging.workers = caging.workers, (lambda k=threads: k)
        try:
            cl.evaluate(geom, pos_m, quat_m)
            timed[threads], _ = check2d._best_and_median(lambda: cl.evaluate(geom, pos_m, quat_m), max(3, reps // 3))
        finally:
            caging.workers = real
    ev_best = timed[caging.workers()]
    return {"chunk": n, "samples": int(geom.samples.shape[0]), "skeleton": bool(geom.skeleton),
            "hand_skeleton_rows": [int(geom.hand_rigid.shape[0]), int(geom.hand_soft.shape[0])],
            "parts": [int(geom.sampled_rigid.count), int(geom.sampled_soft.count)], "flops_per_config": fl,
            "while_loops_in_kernel": whiles, "sdf_evals_per_config": ev, "time_s": best, "time_s_median": med,
            "gflops": n * fl / best / 1e9, "gflops_median": n * fl / med / 1e9, "sdf_evals_s": n * ev / best,
            "evaluate_poses": m, "evaluate_s": ev_best, "evaluate_sdf_evals_s": m * ev / ev_best,
            "evaluate_one_thread_s": timed[1], "evaluate_speedup": timed[1] / ev_best}


def worker(path: str, repeats: int, overrides: list[str]) -> dict:
    check2d._disable_persistent_cache()
    sys.path.insert(0, REPO)
    import cagejax
    from cagejax.cli import tune_host_memory
    from cagejax.config import ConfigError, load_scene

    tune_host_memory()                   # as `cagejax check` does (malloc keeps freed memory, no huge pages)
    name = os.path.splitext(os.path.basename(path))[0]
    try:
        scene = load_scene(path, overrides)
    except ConfigError as e:
        return {"config": name, "refused": str(e)}
    t0 = time.perf_counter()
    first = cagejax.check(scene)
    first_s = time.perf_counter() - t0
    warm, verdicts = [], {first.verdict}
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = cagejax.check(scene)
        warm.append(time.perf_counter() - t0)
        verdicts.add(r.verdict)
    stats = dict(r.stats)
    warm.sort()
    med = warm[len(warm) // 2] if len(warm) % 2 else 0.5 * (warm[len(warm) // 2 - 1] + warm[len(warm) // 2])
    peak = check2d.fused_fma_throughput(reps=10, which=("chain", "ilp8"))
    kern = kernel_throughput(scene)
    return {"config": name, "expect": scene.expect, "verdict": "/".join(sorted(verdicts)),
            "undecided": list(r.undecided or []), "first_s": first_s, "warm_median_s": med,
            "warm_min_s": warm[0], "warm_max_s": warm[-1], "compile_s": first_s - med,
            "clearance_s": r.timings.get("clearance_s"), "cells_evaluated": stats["cells_evaluated"],
            "sdf_evaluations": stats["sdf_evaluations"], "finest_cell": stats["finest_cell"],
            "pose_space": stats.get("pose_space"), "stopped": stats.get("stopped"),
            "uniform": uniform_grid(scene, stats), "kernel": kern, "worker_peak": peak,
            "rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _pct(v) -> str:
    return "—" if v is None else f"{100 * v:.2g}%"


def table(rows: list[dict]) -> str:
    si = check2d._si
    head = ["config", "verdict", "warm s med [min–max]", "compile s", "cells", "uniform cells", "cells %",
            "SDF ev", "SDF %", "kern SDF ev/s", "kern GFLOP/s", "% peak", "threads ×", "RSS MiB"]
    body = []
    for r in rows:
        if "refused" in r or "error" in r:
            body.append([r["config"], "refused" if "refused" in r else "error"] + [""] * (len(head) - 2))
            continue
        u, k = r["uniform"], r["kernel"]
        flag = "" if r["verdict"] == r["expect"] else f" (expect {r['expect']})"
        if r["undecided"]:
            flag += " open: " + ",".join(u.replace("soft_deformation", "soft") for u in r["undecided"])
        body.append([r["config"], r["verdict"] + flag,
                     f"{r['warm_median_s']:.3g} [{r['warm_min_s']:.3g}–{r['warm_max_s']:.3g}]",
                     f"{r['compile_s']:.1f}", si(r["cells_evaluated"]), si(u["cells"]), _pct(u["cells_fraction"]),
                     si(r["sdf_evaluations"]), _pct(u["sdf_fraction"]), si(k["sdf_evals_s"]), f"{k['gflops']:.3g}",
                     _pct(k.get("fraction_of_run_peak")), f"{k['evaluate_speedup']:.2f}", f"{r['rss_mib']:.0f}"])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(b) for b in body])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=5, help="warm checks per config (default 5; below 5 raised to 5)")
    p.add_argument("--configs", default=DEFAULT_GLOB, help=f"config glob (default {os.path.relpath(DEFAULT_GLOB)})")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key in every config (as cagejax check --set), e.g. grid.max_seconds=10")
    p.add_argument("--json", metavar="FILE", help="also write every measurement to FILE as JSON")
    p.add_argument("--timeout", type=float, default=600, help="seconds per config worker (default 600)")
    p.add_argument("--worker", metavar="CONFIG", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    repeats = max(5, args.repeats)
    if args.worker:
        print(MARK + json.dumps(worker(args.worker, repeats, args.overrides)), flush=True)
        return 0

    sys.path.insert(0, REPO)
    paths = sorted(p for p in glob.glob(args.configs) if _is_3d(p))
    if not paths:
        print(f"check3d: no 3D config matches {args.configs}", file=sys.stderr)
        return 2
    check2d._disable_persistent_cache()
    t_run = time.perf_counter()
    print("machine:", check2d.machine_info())
    peak = check2d.fused_fma_throughput(reps=20, which=("chain", "ilp8"))
    print(f"fused float32 x*a+b, compute-bound: chain of 64 {peak['chain_gflops']:.1f} GFLOP/s, 8 independent "
          f"chains {peak['ilp8_gflops']:.1f} GFLOP/s (best of 20; medians {peak['chain_gflops_median']:.1f} / "
          f"{peak['ilp8_gflops_median']:.1f})")
    sets = f" with {', '.join(args.overrides)}" if args.overrides else ""
    print(f"{repeats} warm repeats at each config's own grid{sets}, persistent compilation cache off, {len(paths)} configs, "
          f"one fresh worker process each\n", flush=True)
    env = dict(os.environ, CAGEJAX_CACHE_DIR="off")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    rows = []
    for path in paths:
        name = os.path.splitext(os.path.basename(path))[0]
        cmd = [sys.executable, os.path.abspath(__file__), "--worker", path, "--repeats", str(repeats)]
        cmd += [x for o in args.overrides for x in ("--set", o)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True, timeout=args.timeout)
            line = next((l for l in proc.stdout.splitlines() if l.startswith(MARK)), None)
            if line is None:
                tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
                row = {"config": name, "error": f"exit {proc.returncode}: {tail}"}
            else:
                row = json.loads(line[len(MARK):])
        except subprocess.TimeoutExpired:
            row = {"config": name, "error": f"timed out after {args.timeout:.0f} s"}
        rows.append(row)
        if "refused" in row:
            print(f"  {name}: refused: {row['refused']}", flush=True)
        elif "error" in row:
            print(f"  {name}: {row['error']}", flush=True)
        else:
            print(f"  {name}: {row['verdict']}, warm {row['warm_median_s']:.3f} s, first {row['first_s']:.1f} s "
                  f"({time.perf_counter() - t0:.0f} s in the worker)", flush=True)

    timed = [r for r in rows if "verdict" in r]
    run_peak = max([peak["peak_gflops"]] + [r["worker_peak"]["peak_gflops"] for r in timed])
    for r in timed:
        r["kernel"]["run_peak_gflops"] = run_peak
        r["kernel"]["fraction_of_run_peak"] = r["kernel"]["gflops"] / run_peak
    print()
    print(table(rows))
    print()
    print(f"targets (printed, never asserted): warm check <= {TARGETS['warm_s']:g} s, cells and SDF evaluations "
          f"<= {100 * TARGETS['uniform_fraction']:g} % of the uniform grid's, peak memory <= {TARGETS['rss_mib']:g} MiB; "
          f"% peak = kernel GFLOP/s / {run_peak:.1f} GFLOP/s (the best compute-bound multiply-add throughput of "
          f"this run)")
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak memory (ru_maxrss): largest worker {children:.0f} MiB; run took {time.perf_counter() - t_run:.0f} s; "
          f"machine now: {check2d.machine_info().rsplit(', ', 1)[-1]}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"machine": check2d.machine_info(), "peak": peak, "repeats": repeats, "overrides": args.overrides,
                       "targets": TARGETS,
                       "configs": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
