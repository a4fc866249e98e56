"""Benchmark of the certified 2D check on the paper scenarios (docs/pipeline.md).

    python bench/check2d.py [--repeats N] [--configs GLOB] [--resolution 128 128 64] [--json FILE]

For every config matching ``--configs`` (default: ``configs/fig{2,3,4,5}*.yaml`` of this repository),
with the grid overridden to ``--resolution``, one *fresh worker process* (JAX's persistent compilation
cache disabled, nothing jitted yet) measures:

- **first call**: one :func:`cagejax.check`; ``compile s`` = first call − warm median (XLA compilation
  and the other one-time costs of a cold process);
- **warm**: ``--repeats`` (>= 5) further checks: median, min, max, and the median split into the
  clearance and topology (fills) phases of ``CageResult.timings``; the verdict of every call;
- **end-to-end throughput**: ``stats['cells_evaluated'] / timings['clearance_s']`` (cells/s) and
  ``stats['sdf_evaluations'] / timings['clearance_s']`` (point-SDF evaluations/s), warm medians;
- **kernel throughput**: :func:`cagejax.cspace.clearance.raw_clearance` alone on one full chunk
  (``CHUNKS[1]`` configurations spread over the scene's C-space box), in point-SDF evaluations/s and
  in GFLOP/s (flops counted from its jaxpr, checked against a hand count: see ``FLOPS_PER_BOX``), and
  its ratio to the fused float32 peak: the best compute-bound throughput seen in the run (by the parent
  or by any worker, each of which measures it again right before the kernel, under the same load);
- **peak memory**: ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` of the worker at its end;
- **the sparse engine** (:func:`cagejax.check`) on the same scene (:func:`sparse_measurements`): warm
  median and its ratio to the dense check's, verdict, cells and SDF evaluations against a dense grid of
  the same finest cells.

The columns above the sparse ones are those of the **dense engine** that :func:`cagejax.check` used
before (kept as the slow reference ``tests/dense_reference.py``), with its former default of
``DENSE_REFINEMENTS`` extra halvings while unknown: the baseline measured in the same run.

The parent process measures the machine's fused float32 throughput (a jitted ``x * a + b``):
*memory-bound* — one multiply-add per element over 64 MB, in place (a donated buffer: without it the
time goes to faulting in a fresh 64 MB output; note a large L3 may hold 64 MB); *compute-bound* — 64 dependent multiply-adds
per element over 4 MB (the chain), and 8 independent such chains per element (instruction-level
parallelism, closer to the arithmetic peak). "Peak" below is the best of the two compute-bound
variants. All throughputs are best-of-repeats (the least disturbed run on a shared machine) unless
called a median. Nothing here asserts on time: targets are printed beside the numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

DENSE_REFINEMENTS = 2   # the dense engine's former default grid.max_refinements
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_GLOB = os.path.join(REPO, "configs", "fig[2345]*.yaml")
MARK = "CHECK2D_RESULT "

# Targets of the performance issue, printed beside the measurements (never asserted).
TARGETS = {
    "warm_s": 0.5,            # warm check (stretch: 0.2 s)
    "warm_stretch_s": 0.2,
    "peak_fraction": 0.30,    # clearance kernel >= 30 % of fused float32 throughput
    "compile_s": 20.0,
    "rss_mib": 2048.0,        # peak memory <= 2 GB
}

# Flop counting. Convention: every elementwise float operation (add, sub, mul, abs, max, min, square,
# sqrt, compare, select, ...) is one flop per element, so the multiply-add of the peak measurement
# counts two. The kernel's count is taken from its jaxpr (:func:`jaxpr_flops`: every such operation
# times its output size, a ``scan`` body times its length), so it follows the code as it changes.
# The hand count of ``_hand_min_over_samples`` it is checked against, per configuration:
#   per sample, shared by all parts: wx = c·px − s·py + tx, wy = s·px + c·py + ty          -> 8
#                   (+ 1 for |wx| where mirror pairs are evaluated once: clearance.mirror_pairs)
#   per box and sample: qx = |wx − cx| − hx, qy likewise (6); ox, oy = max(q, 0) (2);
#                       ox² + oy² (3); max(qx, qy) (1); inside ? max(qx, qy) : ox² + oy², a compare and
#                       a select (2); v = min(v, ·) (1)                                               -> 15
#   per disc and sample: (wx − cx)² + (wy − cy)² (5); min (1)                                -> 6
# plus the object-SDF terms (``_object_terms``: the object's SDF at a few reference points per part),
# which the jaxpr count includes and the hand count leaves out.
FLOPS_PER_SAMPLE = 8
FLOPS_PER_BOX = 15
FLOPS_PER_DISC = 6
_ELEMENTWISE = {
    "add", "sub", "mul", "div", "neg", "abs", "max", "min", "integer_pow", "square", "sqrt", "rsqrt", "pow",
    "exp", "exp2", "log", "log1p", "expm1", "sin", "cos", "tan", "atan2", "asin", "acos", "atan", "tanh",
    "logistic", "erf", "sign", "floor", "ceil", "round", "rem", "clamp", "copysign", "nextafter",
    "lt", "gt", "le", "ge", "eq", "ne", "select_n",
}


def _disable_persistent_cache() -> None:
    """Compile from scratch: no persistent compilation cache, whatever the environment says."""
    os.environ["CAGEJAX_CACHE_DIR"] = "off"
    os.environ.pop("JAX_COMPILATION_CACHE_DIR", None)
    import jax
    jax.config.update("jax_enable_compilation_cache", False)


def _best_and_median(fn, reps: int) -> tuple[float, float]:
    """(min, median) wall time of ``fn()`` over ``reps`` calls (``fn`` blocks until done)."""
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), statistics.median(ts)


# ----------------------------------------------------------------------------------------------------
# machine limits


def fused_fma_throughput(reps: int = 20, which=("memory", "chain", "ilp8")) -> dict:
    """Fused float32 multiply-add throughput of this machine (GFLOP/s, best and median of ``reps``)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    out = {}
    a, b = jnp.float32(0.999), jnp.float32(1e-3)
    chain = 64

    if "memory" in which:
        n = 16 * 2 ** 20                                # 64 MB of float32, updated in place
        buf = [jnp.ones(n, jnp.float32)]
        f = jax.jit(lambda x, a, b: x * a + b, donate_argnums=0)   # donated: no fresh 64 MB per call

        def step():
            buf[0] = f(buf[0], a, b)
            buf[0].block_until_ready()

        step()
        best, med = _best_and_median(step, reps)
        out["memory_gflops"] = 2 * n / best / 1e9
        out["memory_gflops_median"] = 2 * n / med / 1e9
        out["memory_gbytes_s"] = 8 * n / best / 1e9     # bytes read + written
        del buf

    n = 2 ** 20                                         # 4 MB of float32, updated in place
    for name, lanes in (("chain", 1), ("ilp8", 8)):
        if name not in which:
            continue
        ab = jnp.asarray(np.stack([0.999 - 1e-4 * np.arange(lanes), np.full(lanes, 1e-3)]), jnp.float32)

        def g(x, ab, lanes=lanes):
            xs = [x] * lanes
            for _ in range(chain):                      # `chain` dependent multiply-adds per lane
                xs = [v * ab[0, i] + ab[1, i] for i, v in enumerate(xs)]
            acc = xs[0]
            for v in xs[1:]:
                acc = acc + v
            return acc * (1.0 / lanes) if lanes > 1 else acc   # stays near 1: no overflow over calls

        g = jax.jit(g, donate_argnums=0)
        buf = [jnp.ones(n, jnp.float32)]

        def step():
            buf[0] = g(buf[0], ab)
            buf[0].block_until_ready()

        step()
        best, med = _best_and_median(step, reps)
        flops = (2 * chain * lanes + (lanes if lanes > 1 else 0)) * n
        out[f"{name}_gflops"] = flops / best / 1e9
        out[f"{name}_gflops_median"] = flops / med / 1e9
    if "chain_gflops" in out or "ilp8_gflops" in out:
        out["peak_gflops"] = max(out.get("chain_gflops", 0.0), out.get("ilp8_gflops", 0.0))
    return out


# ----------------------------------------------------------------------------------------------------
# the clearance kernel


def jaxpr_flops(jaxpr, mult: int = 1) -> tuple[int, int]:
    """(flops, while loops seen) of a jaxpr: elementwise operations times output size, recursing into
    sub-jaxprs (a ``scan`` body counted ``length`` times, a ``cond`` by its costliest branch, a
    ``while`` body once — reported, as its trip count is unknown)."""
    import math

    flops, whiles = 0, 0
    for e in jaxpr.eqns:
        name = e.primitive.name
        if name == "scan":
            f, w = jaxpr_flops(e.params["jaxpr"].jaxpr, mult * int(e.params["length"]))
            flops, whiles = flops + f, whiles + w
            continue
        if name == "cond":
            best = max((jaxpr_flops(br.jaxpr, mult) for br in e.params["branches"]), default=(0, 0))
            flops, whiles = flops + best[0], whiles + best[1]
            continue
        whiles += name == "while"
        for v in e.params.values():
            sub = v.jaxpr if hasattr(v, "jaxpr") and hasattr(v, "consts") else v if hasattr(v, "eqns") else None
            if sub is not None:
                f, w = jaxpr_flops(sub, mult)
                flops, whiles = flops + f, whiles + w
        if name in _ELEMENTWISE:
            flops += mult * max(math.prod(o.aval.shape) for o in e.outvars)
    return flops, whiles


def hand_count_per_config(geom) -> int:
    """The documented hand count of ``_hand_min_over_samples`` per configuration (see the constants)."""
    m = int(geom.samples.shape[0])
    parts = [p for pair in geom.sampled[0] for p in pair]     # plain and mirrored, rigid and soft
    nb, nd = sum(int(p.boxes.shape[-2]) for p in parts), sum(int(p.discs.shape[-2]) for p in parts)
    mirrored = any(p.count for p in (geom.sampled[0][0][1], geom.sampled[0][1][1]))
    return m * (FLOPS_PER_SAMPLE + mirrored + FLOPS_PER_BOX * nb + FLOPS_PER_DISC * nd)


def sdf_evals_per_config(geom) -> int:
    """Point-SDF evaluations per configuration, counted as the check counts them."""
    from cagejax.cspace.clearance import sdf_evaluations_per_config
    return sdf_evaluations_per_config(geom)


def kernel_throughput(scene, reps: int = 10) -> dict:
    """``raw_clearance`` on one full chunk of configurations of ``scene`` (uniform over its C-space box)."""
    import jax.numpy as jnp
    import numpy as np

    from cagejax.caging import prepare
    from cagejax.cspace import clearance as cl

    prep = prepare(scene)
    geom, grid = prep.geom, prep.target
    n = cl.CHUNKS[1]
    rng = np.random.default_rng(0)
    lo, hi = np.asarray(grid.lower), np.asarray(grid.upper)
    configs = jnp.asarray(lo + rng.random((n, grid.ndim)) * (hi - lo), jnp.float32)
    args = (geom.shape, geom.rigid[0], geom.soft[0], geom.sampled[0], geom.samples, configs)
    cl.raw_clearance(*args).block_until_ready()        # compiled already by the check, unless h differs
    best, med = _best_and_median(lambda: cl.raw_clearance(*args).block_until_ready(), reps)
    import jax

    total, whiles = jaxpr_flops(jax.make_jaxpr(cl.raw_clearance)(*args).jaxpr)
    fl, ev, hand = total / n, sdf_evals_per_config(geom), hand_count_per_config(geom)
    return {
        "chunk": n, "samples": int(geom.samples.shape[0]),
        "rigid_parts": [int(geom.rigid[0].boxes.shape[-2]), int(geom.rigid[0].discs.shape[-2])],
        "soft_parts": [int(geom.soft[0].boxes.shape[-2]), int(geom.soft[0].discs.shape[-2])],
        "flops_per_config": fl, "flops_per_config_hand_count": hand, "while_loops_in_kernel": whiles,
        "sdf_evals_per_config": ev,
        "time_s": best, "time_s_median": med,
        "gflops": n * fl / best / 1e9, "gflops_median": n * fl / med / 1e9,
        "sdf_evals_s": n * ev / best, "cells_s": n / best,
    }


# ----------------------------------------------------------------------------------------------------
# one config, in a fresh process


def worker(path: str, resolution: list[int], repeats: int) -> dict:
    _disable_persistent_cache()
    sys.path.insert(0, REPO)
    import jax
    import jax.numpy as jnp

    jax.devices()
    jnp.zeros(1).block_until_ready()                   # backend start-up, not the check's compilation

    sys.path.insert(0, os.path.join(REPO, "tests"))
    from dense_reference import check_dense as check      # the baseline: the dense engine cagejax replaced
    from cagejax.config import load_scene

    t0 = time.perf_counter()
    scene = load_scene(path, [f"grid.resolution=[{','.join(map(str, resolution))}]"])
    load_s = time.perf_counter() - t0
    sparse_scene = scene
    scene = scene.replace(grid=dataclasses.replace(scene.grid, max_refinements=DENSE_REFINEMENTS))

    t0 = time.perf_counter()
    first = check(scene, keep_fields=False)
    first_s = time.perf_counter() - t0

    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = check(scene, keep_fields=False)
        runs.append((time.perf_counter() - t0, r))
    warm = [t for t, _ in runs]
    clear = [r.timings["clearance_s"] for _, r in runs]
    topo = [r.timings["topology_s"] for _, r in runs]
    last = runs[-1][1]
    q = statistics.quantiles(warm, n=4) if len(warm) >= 2 else [warm[0]] * 3
    warm_med, clear_med = statistics.median(warm), statistics.median(clear)
    rss_checks = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    peak = fused_fma_throughput(reps=10, which=("chain", "ilp8"))   # next to the kernel, same load
    kern = kernel_throughput(scene)
    kern["adjacent_peak_gflops"] = peak["peak_gflops"]
    kern["fraction_of_adjacent_peak"] = kern["gflops"] / peak["peak_gflops"]

    cells, evals = last.stats["cells_evaluated"], last.stats["sdf_evaluations"]
    sparse = sparse_measurements(sparse_scene, repeats)
    return {
        "config": os.path.splitext(os.path.basename(path))[0], "path": path,
        "verdict": first.verdict, "verdicts": sorted({first.verdict, *(r.verdict for _, r in runs)}),
        "expect": scene.expect,
        "resolution_requested": list(resolution), "dense_grid": last.resolution,
        "theta_period": last.stats.get("theta_period"),
        "load_s": load_s, "first_s": first_s, "compile_s": first_s - warm_med,
        "first_timings": first.timings,
        "warm_s": warm, "warm_median_s": warm_med, "warm_min_s": min(warm), "warm_max_s": max(warm),
        "warm_iqr_s": [q[0], q[2]],
        "clearance_median_s": clear_med, "topology_median_s": statistics.median(topo),
        "cells_evaluated": cells, "sdf_evaluations": evals,
        "dense_cells": last.stats["dense_cells"], "refinements": last.stats["refinements"],
        "fill_passes": last.stats.get("fill_passes"),
        "cells_s": cells / clear_med if clear_med > 0 else None,
        "sdf_evals_s": evals / clear_med if clear_med > 0 else None,
        "kernel": kern, "worker_peak": peak, "sparse": sparse,
        "rss_after_checks_mib": rss_checks,
        "rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def sparse_measurements(scene, repeats: int) -> dict:
    """The sparse engine (:func:`cagejax.check`, the config's own grid settings) on the same scene: its first call,
    warm median of ``repeats`` calls, verdict, cells and SDF evaluations, and the same counts for a
    dense grid of the sparse run's finest cells over the whole box (``root_shape · 2^max_level`` cells
    per axis, each evaluated once at the coarsest sample spacing: a lower bound on the dense work)."""
    from cagejax.cspace import clearance as cl
    from cagejax.caging import check, prepare

    t0 = time.perf_counter()
    first = check(scene, keep_fields=False)
    first_s = time.perf_counter() - t0
    warm, last = [], first
    for _ in range(repeats):
        t0 = time.perf_counter()
        last = check(scene, keep_fields=False)
        warm.append(time.perf_counter() - t0)
    st = last.stats
    finest = [r * 2 ** l for r, l in zip(st["root_shape"], st["max_level"])]
    dense_cells = st["dense_cells"]                # the uniform grid of those finest cells
    per_config = cl.sdf_evaluations_per_config(prepare(scene).geom)
    return {"verdict": last.verdict, "first_s": first_s, "warm_s": warm, "warm_median_s": statistics.median(warm),
            "cells_evaluated": st["cells_evaluated"], "sdf_evaluations": st["sdf_evaluations"],
            "finest_grid": finest, "dense_cells_same_finest": dense_cells,
            "dense_sdf_evaluations_same_finest": dense_cells * per_config,
            "cell_fraction": st["cells_evaluated"] / dense_cells,
            "sdf_fraction": st["sdf_evaluations"] / (dense_cells * per_config), "stopped": st.get("stopped")}


# ----------------------------------------------------------------------------------------------------
# report


def _si(v) -> str:
    if v is None:
        return "—"
    for unit, f in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(v) >= 0.9995 * f:                        # 999.97e6 prints as 1G, not 1e+03M
            return f"{v / f:.3g}{unit}"
    return f"{v:.3g}"


def machine_info() -> str:
    import jax
    devs = ", ".join(f"{d.platform}:{d.id}" for d in jax.devices())
    try:
        load = "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        load = "load average ?"
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    caches = []
    for level in ("2", "3"):
        for idx in range(6):
            base = f"/sys/devices/system/cpu/cpu0/cache/index{idx}"
            try:
                with open(f"{base}/level", encoding="utf-8") as f:
                    if f.read().strip() != level:
                        continue
                with open(f"{base}/size", encoding="utf-8") as f:
                    caches.append(f"L{level} {f.read().strip()}")
                break
            except OSError:
                continue
    cache = f" ({', '.join(caches)})" if caches else ""
    return (f"jax {jax.__version__} ({jax.default_backend()}), devices [{devs}], {os.cpu_count()} CPUs "
            f"({len(os.sched_getaffinity(0))} usable), {cpu}{cache}, python {platform.python_version()}, {load}")


def table(rows: list[dict]) -> str:
    head = ["config", "verdict", "grid (+refinements)", "warm s med [min–max]", "clear/topo s", "compile s", "cells/s",
            "SDF ev/s", "kern SDF ev/s", "kern GFLOP/s", "% peak", "RSS MiB"]
    body = []
    for r in rows:
        if "error" in r:
            body.append([r["config"], "ERROR (below)"] + [""] * (len(head) - 2))
            continue
        k = r["kernel"]
        v = r["verdict"] if len(r["verdicts"]) == 1 else "/".join(r["verdicts"])
        if r.get("expect") and r["expect"] != r["verdict"]:
            v += f" (doc: {r['expect']})"
        body.append([
            r["config"], v, "x".join(map(str, r["dense_grid"])) + (f" +{r['refinements']}" if r["refinements"] else ""),
            f"{r['warm_median_s']:.3f} [{r['warm_min_s']:.3f}–{r['warm_max_s']:.3f}]",
            f"{r['clearance_median_s']:.2f}/{r['topology_median_s']:.2f}",
            f"{r['compile_s']:.1f}", _si(r["cells_s"]), _si(r["sdf_evals_s"]), _si(k["sdf_evals_s"]),
            f"{k['gflops']:.1f}", f"{100 * k['fraction_of_run_peak']:.0f}%", f"{r['rss_mib']:.0f}",
        ])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()
    errors = [f"  {r['config']}: {r['error']}" for r in rows if "error" in r]
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(b) for b in body]
                     + (["errors:"] + errors if errors else []))


def sparse_table(rows: list[dict]) -> str:
    """The sparse engine beside the dense one, per config (same scene, same process, same load)."""
    head = ["config", "dense verdict", "sparse verdict", "dense warm s", "sparse warm s", "sparse/dense",
            "sparse cells", "dense cells (same finest)", "cells %", "sparse SDF ev", "dense SDF ev (same finest)",
            "SDF ev %"]
    body = []
    for r in rows:
        if "error" in r:
            continue
        sp = r["sparse"]
        body.append([r["config"], r["verdict"], sp["verdict"], f"{r['warm_median_s']:.3f}",
                     f"{sp['warm_median_s']:.3f}", f"{sp['warm_median_s'] / r['warm_median_s']:.2f}",
                     _si(sp["cells_evaluated"]), f"{_si(sp['dense_cells_same_finest'])} "
                     f"({'x'.join(map(str, sp['finest_grid']))})", f"{100 * sp['cell_fraction']:.2f}%",
                     _si(sp["sdf_evaluations"]), _si(sp["dense_sdf_evaluations_same_finest"]),
                     f"{100 * sp['sdf_fraction']:.2f}%"])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    ratios = [float(b[5]) for b in body]
    tail = (f"sparse/dense warm time: median {statistics.median(ratios):.2f}, max {max(ratios):.2f} "
            f"(target <= 1.25; printed, never asserted)") if ratios else "no successful config"
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(b) for b in body] + [tail])


def summary(rows: list[dict]) -> str:
    ok = [r for r in rows if "error" not in r]
    if not ok:
        return "no successful config"
    n = len(ok)
    count = lambda pred: sum(1 for r in ok if pred(r))
    med = lambda key: statistics.median(r[key] for r in ok)
    frac = statistics.median(r["kernel"]["fraction_of_run_peak"] for r in ok)
    run_peak = ok[0]["kernel"]["run_peak_gflops"]
    clear = sum(r["clearance_median_s"] for r in ok)
    topo = sum(r["topology_median_s"] for r in ok)
    warm = sum(r["warm_median_s"] for r in ok)
    t = TARGETS
    return "\n".join([
        "targets (issue; printed, never asserted):",
        f"  warm check <= {t['warm_s']} s (stretch {t['warm_stretch_s']} s): {count(lambda r: r['warm_median_s'] <= t['warm_s'])}/{n} "
        f"configs ({count(lambda r: r['warm_median_s'] <= t['warm_stretch_s'])}/{n} stretch); median {med('warm_median_s'):.3f} s",
        f"  clearance kernel >= {100 * t['peak_fraction']:.0f}% of fused float32 peak ({run_peak:.0f} GFLOP/s, best "
        f"compute-bound run seen): {count(lambda r: r['kernel']['fraction_of_run_peak'] >= t['peak_fraction'])}/{n} "
        f"configs; median {100 * frac:.0f}%",
        f"  compile <= {t['compile_s']:.0f} s: {count(lambda r: r['compile_s'] <= t['compile_s'])}/{n} configs; "
        f"median {med('compile_s'):.1f} s, max {max(r['compile_s'] for r in ok):.1f} s",
        f"  peak memory <= {t['rss_mib'] / 1024:.0f} GB: {count(lambda r: r['rss_mib'] <= t['rss_mib'])}/{n} configs; "
        f"max {max(r['rss_mib'] for r in ok):.0f} MiB",
        f"phases (sum of warm medians): clearance {clear:.2f} s, topology {topo:.2f} s, "
        f"other {warm - clear - topo:.2f} s of {warm:.2f} s",
    ])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=5, help="warm checks per config (default 5; values below 5 are raised to 5)")
    p.add_argument("--configs", default=DEFAULT_GLOB, help=f"config glob (default {os.path.relpath(DEFAULT_GLOB)})")
    p.add_argument("--resolution", type=int, nargs=3, default=[128, 128, 64], metavar=("NX", "NY", "NTHETA"))
    p.add_argument("--json", metavar="FILE", help="also write every measurement to FILE as JSON")
    p.add_argument("--timeout", type=float, default=300, help="seconds per config worker (default 300)")
    p.add_argument("--worker", metavar="CONFIG", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    repeats = max(5, args.repeats)

    if args.worker:
        res = worker(args.worker, args.resolution, repeats)
        print(MARK + json.dumps(res), flush=True)
        return 0

    paths = sorted(glob.glob(args.configs))
    if not paths:
        print(f"check2d: no config matches {args.configs}", file=sys.stderr)
        return 2
    _disable_persistent_cache()
    t_run = time.perf_counter()
    print("machine:", machine_info())
    peak = fused_fma_throughput()
    print(f"fused float32 x*a+b: memory-bound {peak['memory_gflops']:.2f} GFLOP/s "
          f"({peak['memory_gbytes_s']:.1f} GB/s, 64 MB in place), compute-bound chain of 64 {peak['chain_gflops']:.1f} "
          f"GFLOP/s, 8 independent chains {peak['ilp8_gflops']:.1f} GFLOP/s (best of 20; medians "
          f"{peak['memory_gflops_median']:.2f} / {peak['chain_gflops_median']:.1f} / {peak['ilp8_gflops_median']:.1f})")
    print(f"resolution {args.resolution}, {repeats} warm repeats, persistent compilation cache off, "
          f"{len(paths)} configs, one fresh worker process each\n", flush=True)

    env = dict(os.environ, CAGEJAX_CACHE_DIR="off")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    rows = []
    for path in paths:
        name = os.path.splitext(os.path.basename(path))[0]
        cmd = [sys.executable, os.path.abspath(__file__), "--worker", path, "--repeats", str(repeats),
               "--resolution", *map(str, args.resolution)]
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
        if "error" in row:
            print(f"  {name}: {row['error']}", flush=True)
        else:
            print(f"  {name}: {row['verdict']}, warm {row['warm_median_s']:.3f} s, first {row['first_s']:.1f} s "
                  f"({time.perf_counter() - t0:.0f} s in the worker)", flush=True)

    # The ratio's denominator: the best compute-bound throughput seen anywhere in this run (parent and
    # workers), so every config is compared with the same, least-disturbed machine limit.
    run_peak = max([peak["peak_gflops"]] + [r["worker_peak"]["peak_gflops"] for r in rows if "error" not in r])
    for r in rows:
        if "error" not in r:
            r["kernel"]["run_peak_gflops"] = run_peak
            r["kernel"]["fraction_of_run_peak"] = r["kernel"]["gflops"] / run_peak
    print()
    print(table(rows))
    print()
    print(summary(rows))
    print()
    print("the sparse engine (cagejax.check) against the dense reference (tests/dense_reference.py):")
    print(sparse_table(rows))
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    self_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (ru_maxrss): largest worker {children:.0f} MiB, this process {self_rss:.0f} MiB "
          f"(its 64 MB throughput arrays); run took {time.perf_counter() - t_run:.0f} s; "
          f"machine now: {machine_info().rsplit(', ', 1)[-1]}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"machine": machine_info(), "peak": peak, "resolution": args.resolution,
                       "repeats": repeats, "targets": TARGETS, "configs": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
