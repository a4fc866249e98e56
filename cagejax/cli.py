"""Command line (docs/contracts.md):

- ``cagejax check CONFIG [--set KEY=VALUE ...] [--json]`` — one configuration;
- ``cagejax sweep CONFIG [--set ...] [--out DIR] [--overwrite] [--quiet] [--chunk N] [--distributed]`` — the
  results store, ``summary.json``, ``candidates.csv``, ``feasible_region.png`` (and ``softness.png`` for a
  sweep over the soft thickness and one other axis);
- ``cagejax plot DIR [--point NAME=VALUE ...]`` — the pictures of a finished sweep directory again, and
  one configuration's C-space picture (default: the most robust candidate);
- ``cagejax verify DIR|CONFIG [--backend auto|mjx|mujoco]`` — physics verification of a finished sweep's
  candidates and negative controls (or of a config, swept first): verification.csv, verification.png,
  the ``verification`` entry (confusion table, agreement) of summary.json;
- ``cagejax run CONFIG`` (the sweep's options, ``--no-refine``, ``--no-verify``, ``--backend``) — the main
  job: sweep, candidates, optax refinement of the best one, verification, report.md.

``--distributed`` calls ``jax.distributed.initialize()`` (coordinator from ``JAX_COORDINATOR_ADDRESS`` or
the cluster environment; ``CAGEJAX_NUM_PROCESSES`` / ``CAGEJAX_PROCESS_ID`` where it cannot tell): the
processes share the chunks of one results directory (on a shared file system), each shards its chunks
over its own devices, and process 0 writes the summary once all are done.

Exit status: 0 whenever an answer was produced (any verdict), 2 for bad input (the message names the
file, the key, the value and what is allowed), 1 for an internal error.

JAX's persistent compilation cache is turned on, in the user's cache directory
(``$CAGEJAX_CACHE_DIR`` overrides it, ``CAGEJAX_CACHE_DIR=off`` disables it), so a second run does
not compile again.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np


def enable_compilation_cache() -> str | None:
    """Turn on JAX's persistent compilation cache; returns its directory (None if disabled)."""
    path = os.environ.get("CAGEJAX_CACHE_DIR")
    if path is None:
        import platformdirs
        path = os.path.join(platformdirs.user_cache_dir("cagejax"), "jax")
    if path.lower() in ("off", "none", ""):
        return None
    import jax
    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    return path


KEEP_FREED = 1 << 30     # bytes: glibc's mmap and trim thresholds while a command runs (tune_host_memory)


def tune_host_memory() -> bool:
    """Settings for the host side's large NumPy arrays, made by every command before it runs: glibc's
    malloc keeps the memory a command frees for reuse (arrays below 1 GiB come from the heap rather than
    from fresh mappings, ``M_MMAP_THRESHOLD``, and free memory at the top of the heap is not handed back
    to the system until it exceeds 1 GiB, ``M_TRIM_THRESHOLD``), and NumPy no longer asks for its large
    arrays to be backed by transparent huge pages. The sparse engines make and drop arrays of tens to
    hundreds of MB every round (edge lists, masks, graphs, probe boxes); with the defaults each new one
    faults its pages in again, and NumPy's huge pages make the kernel clear 2 MB at every such fault
    (measured on a 3D check: about 40 % of its CPU time spent in the system clearing pages,
    bench/README.md). The peak memory is what it was; the process just keeps its peak until it ends.
    Process-wide, so only the CLI and the benchmarks call it; a no-op with ``CAGEJAX_TUNE_MEMORY=0``.
    Returns whether every setting took effect (the malloc ones need glibc)."""
    if os.environ.get("CAGEJAX_TUNE_MEMORY", "1") == "0":
        return False
    import numpy as np
    try:                                     # numpy 2: np._core; numpy 1.x: np.core
        multiarray = np._core.multiarray
    except AttributeError:
        multiarray = np.core.multiarray
    multiarray._set_madvise_hugepage(False)
    if not sys.platform.startswith("linux"):
        return False
    import ctypes
    import ctypes.util
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):         # not glibc (musl has no mallopt)
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3   # glibc's <malloc.h>
    return bool(mallopt(m_mmap_threshold, KEEP_FREED)) & bool(mallopt(m_trim_threshold, KEEP_FREED))


def _fmt_len(v):
    return "—" if v is None else f"{v * 1e3:+.2f} mm"


def _fmt_tolerance(res) -> str:
    from .report import rotation_text
    if res.pose_tolerance_translation is None:
        return "—"
    return (f"{res.pose_tolerance_translation * 1e3:.2f} mm, {rotation_text(res.pose_tolerance_rotation)}, ball "
            f"{res.pose_tolerance_ball * 1e3:.2f} mm in (x, y, ρθ)  (certified lower bounds)")


def _fmt_interval(bounds) -> str:
    """``  certified [lo, hi] mm`` of a ``[lo, hi]`` interval (m; ±inf open), or nothing."""
    if bounds is None:
        return ""
    f = lambda v: ("-∞" if v < 0 else "+∞") if not math.isfinite(v) else f"{v * 1e3:+.2f}"  # noqa: E731
    return f"  certified [{f(bounds[0])}, {f(bounds[1])}] mm"


def _summary(scene, res) -> str:
    tri = {True: "yes", False: "no", None: "unknown"}
    lines = [
        f"{scene.name}: {res.verdict.upper()}",
        f"  caged by rigid parts : {tri[res.caged]}",
        f"  soft parts deform    : {tri[res.soft_deformation]}",
        f"  interference at q_obj: {tri[res.interference]}",
        f"  escape clearance     : {_fmt_len(res.escape_clearance)}  (negative: penetration needed to escape)"
        f"{_fmt_interval(res.escape_clearance_bounds)}",
        f"  deformation depth    : {_fmt_len(res.deformation_depth)}{_fmt_interval(res.deformation_depth_bounds)}",
        "  capture measure      : " + ("—" if res.capture_measure is None else f"{res.capture_measure:.3e} m²·rad"),
        "  pose tolerance       : " + _fmt_tolerance(res),
        f"  grid                 : {' x '.join(map(str, res.resolution))} cells"
        f" ({res.stats['refinements']} extra refinements, {res.stats['cells_evaluated']} cells evaluated)",
        f"  time                 : {res.timings['total_s']:.3f} s",
    ]
    if res.undecided:
        lines.append(f"  undecided            : {', '.join(res.undecided)}"
                     + (f" ({res.stats['stopped']})" if res.stats.get("stopped") else
                        f" (within grid.tolerance = {res.stats['tolerance']:g} m of its threshold)"))
    if scene.expect and scene.expect != res.verdict:
        lines.append(f"  note: the config documents the verdict '{scene.expect}'")
    return "\n".join(lines)


def _writable_dir(path: str, source: str, key: str = "--out", must_exist: bool = False) -> None:
    """ConfigError (exit 2, one line) unless ``path`` is a directory this process can write into, or
    (``must_exist=False``) a path where one can be created: its nearest existing ancestor is a writable
    directory."""
    from .config import ConfigError
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise ConfigError(source, key, path, "is a file, not a directory: give a directory for the results")
        if not os.access(path, os.W_OK | os.X_OK):
            raise ConfigError(source, key, path, "is a directory this user cannot write into")
        return
    if must_exist:
        raise ConfigError(source, key, path, "no such directory")
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ConfigError(source, key, path, f"cannot be created: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(source, key, path, f"cannot be created: {parent} is not writable by this user")


def _cmd_check(args) -> int:
    from .caging import check
    from .config import load_scene
    scene = load_scene(args.config, args.set)
    res = check(scene, keep_fields=False)
    if args.json:
        print(json.dumps(res.to_json()))
    else:
        print(_summary_3d(scene, res) if getattr(scene, "dimension", 2) == 3 else _summary(scene, res))
    return 0


def _summary_3d(scene, res) -> str:
    tri = {True: "yes", False: "no", None: "unknown"}
    lines = [
        f"{scene.name}: {res.verdict.upper()}" + (f" (undecided: {', '.join(res.undecided)})" if res.undecided else ""),
        f"  caged by rigid parts : {tri[res.caged]}",
        f"  soft parts deform    : {tri[res.soft_deformation]}",
        f"  interference at q_obj: {tri[res.interference]}",
        f"  escape clearance     : {_fmt_len(res.escape_clearance)}  (negative: penetration needed to escape)"
        f"{_fmt_interval(res.escape_clearance_bounds)}",
        f"  deformation depth    : {_fmt_len(res.deformation_depth)}{_fmt_interval(res.deformation_depth_bounds)}",
        "  capture measure      : " + ("—" if res.capture_measure is None else f"{res.capture_measure:.3e} m³"),
        f"  cells                : {res.stats['cells_evaluated']} evaluated"
        f" (root {' x '.join(map(str, res.stats['root_shape']))})",
        f"  time                 : {res.timings['total_s']:.3f} s",
    ]
    if scene.expect and scene.expect != res.verdict:
        lines.append(f"  note: the config documents the verdict '{scene.expect}'")
    return "\n".join(lines)


def _versions() -> dict:
    import jax
    import numpy
    from . import __version__
    return {"cagejax": __version__, "jax": jax.__version__, "numpy": numpy.__version__}


def _init_distributed() -> None:
    import jax
    n, i = os.environ.get("CAGEJAX_NUM_PROCESSES"), os.environ.get("CAGEJAX_PROCESS_ID")
    jax.distributed.initialize(num_processes=int(n) if n else None, process_id=int(i) if i else None)


def _do_sweep(args):
    """Sweep into the results store (resuming), then summary.json, candidates.csv and the plot.
    Returns None on the non-zero processes of a distributed run (process 0 reports)."""
    import time

    import jax
    import matplotlib
    matplotlib.use("Agg")

    from . import candidates, report
    from .caging import VERDICTS
    from .config import candidates_spec, check_sweep_memory, fitting_chunk, load_sweep
    from .store import SweepStore, stored_chunk_size
    from .sweeps import DEFAULT_CHUNK, chunks, my_chunks, sweep
    if args.distributed:
        _init_distributed()
    scene, spec, data = load_sweep(args.config, args.set)
    data = dict(data, name=scene.name)
    out = args.out or os.path.join("runs", scene.name)
    if args.chunk is None:                    # the chunk of the store being resumed, or what fits
        args.chunk = None if args.overwrite else stored_chunk_size(out)
        if args.chunk is None:
            args.chunk = fitting_chunk(scene, spec, DEFAULT_CHUNK)
            if args.chunk < min(DEFAULT_CHUNK, spec.size):
                print(f"cagejax: sweeping {args.chunk} points per batch (not {DEFAULT_CHUNK}): the finest grids "
                      "of more would not fit in the memory available", file=sys.stderr)
    check_sweep_memory(args.config, scene, spec, args.chunk)
    _writable_dir(out, args.config)
    first = jax.process_index() == 0
    store = SweepStore.open(out, data, spec, args.chunk, args.overwrite, _versions()) if first else None
    if jax.process_count() > 1:               # process 0 creates (or checks) the directory first
        from jax.experimental import multihost_utils
        multihost_utils.sync_global_devices("cagejax store open")
        store = store or SweepStore.open(out, data, spec, args.chunk, False, _versions())
    done = store.finished()
    n_chunks = len(chunks(spec, args.chunk))
    todo = [i for i in my_chunks(n_chunks) if i not in done]
    bar = None
    if not (args.quiet or not sys.stderr.isatty()):
        from tqdm import tqdm
        bar = tqdm(total=len(todo), unit="chunk", desc=scene.name, file=sys.stderr)
    t0 = time.perf_counter()
    cells = [0]

    def on_chunk(i, rows):
        store.write_chunk(i, rows)
        cells[0] += sum(r["cells_evaluated"] for r in rows)
        if bar is not None:
            bar.set_postfix(cells_per_s=f"{cells[0] / max(time.perf_counter() - t0, 1e-9):.3g}")
            bar.update(1)

    sweep(scene, spec, args.chunk, on_chunk=on_chunk, skip=done)
    if bar is not None:
        bar.close()
    if jax.process_count() > 1:
        multihost_utils.sync_global_devices("cagejax sweep done")
        if not first:
            return None
    elapsed = time.perf_counter() - t0
    ds = store.dataset()
    codes = ds["verdict"].values.astype(int).ravel()
    summary = {"config": scene.name, "axes": {n: list(v) for n, v in zip(spec.names, spec.values)},
               "points": spec.size, "chunks": n_chunks, "resumed_chunks": len(done),
               "verdict_counts": {k: int(np.sum(codes == i)) for i, k in enumerate(VERDICTS)},
               "seconds": elapsed, "processes": jax.process_count(), "devices": len(jax.local_devices()),
               "versions": _versions()}
    if len(spec.names) == 1:
        x = np.asarray(spec.values[0])
        g = x[codes == VERDICTS.index("grasp")]
        summary["grasp_interval"] = [float(g.min()), float(g.max())] if len(g) else None
        summary["verdicts"] = [VERDICTS[c] for c in codes]      # per sweep point, for the report's bands
    if _dimension(scene) == 3:
        summary["dimension"] = 3
        summary["units"] = {n: u for n, u in zip(spec.names, spec.units)}
    rows = candidates.pick(ds, **candidates_spec(scene.config, args.config))
    candidates.write(os.path.join(out, "candidates.csv"), rows)
    summary["candidates"] = [r for r in rows if r["role"] == "candidate"]
    store.write_summary(summary)
    report.feasible_region(out, ds, scene.name, rows)
    report.softness_curve(out, ds, scene)
    counts = ", ".join(f"{k} {n}" for k, n in summary["verdict_counts"].items() if n)
    print(f"{scene.name}: {spec.size} points ({counts}) in {elapsed:.1f} s -> {out}")
    if summary.get("grasp_interval"):
        lo, hi = summary["grasp_interval"]
        print(f"  grasp for {spec.names[0]} in [{lo:g}, {hi:g}]")
    if summary["candidates"]:
        best = summary["candidates"][0]
        where = report.point_text({n: best[n] for n in spec.names}, spec)
        print(f"  most robust grasp: {where} (escape clearance {best['escape_clearance'] * 1e3:+.2f} mm); "
              f"{len(rows)} rows in candidates.csv")
    return scene, spec, out, summary, rows


def _dimension(scene) -> int:
    return getattr(scene, "dimension", 2)


def _cmd_sweep(args) -> int:
    _do_sweep(args)
    return 0


def _best(scene, spec, summary):
    """The most robust candidate re-checked on its own grid: ``(point, result)`` or None."""
    from .caging import check
    from .sweeps import point_scene
    if not summary.get("candidates"):
        return None
    point = {n: summary["candidates"][0][n] for n in spec.names}
    return point, check(point_scene(scene, point))


def _do_refine(args, scene, spec, out, points):
    """Optax refinement from the ``refine.candidates`` most robust sweep points (``points``, most
    robust first), the most robust certified end point kept: refine.png and the ``refine`` entry of
    summary.json; returns the :class:`cagejax.refinement.RefineResult` (``candidate`` indexes ``points``)."""
    from . import report
    from .config import refine_spec
    from .plot import refine_trace
    from .refinement import refine_candidates
    from .store import update_summary
    rspec = refine_spec(scene.config, getattr(args, "config", out), type(scene.hand))
    starts = [{n: v for n, v in p.items() if n in scene.hand.PARAMS} for p in points]
    res = refine_candidates(scene, starts, rspec)
    report.save_figure(refine_trace(res), os.path.join(out, "refine.png"))
    update_summary(out, "refine", res.to_json())
    moved = ", ".join(f"{k} {res.start[k]:.5g} -> {res.point[k]:.5g}" for k in res.point)
    print(f"  refine: {'accepted' if res.accepted else 'kept the start'} ({moved}; objective "
          f"{(res.start_objective or 0) * 1e3:.3f} -> {(res.objective or 0) * 1e3:.3f} mm, {res.checks} checks, "
          f"{res.seconds:.1f} s)" + (f"; best of {len(res.tried)} candidates: #{res.candidate + 1}"
                                     if len(res.tried) > 1 else ""))
    return res


def _cmd_run(args) -> int:
    """The main job: sweep -> candidates -> refinement -> physics verification -> report.md."""
    from . import report
    from .caging import check
    from .sweeps import point_scene
    swept = _do_sweep(args)
    if swept is None:
        return 0
    scene, spec, out, summary, rows = swept
    best = _best(scene, spec, summary)
    softness = refined = None
    notes = []
    three = _dimension(scene) == 3
    if three and best is not None and not args.no_refine:
        notes.append("Refinement: not run. The optax refinement (cagejax/refinement.py) works on 2D scenes only; "
                     "the most robust 3D sweep point is the chosen grasp, re-checked on its own.")
        print("  refine: skipped (the optax refinement works on 2D scenes only)")
    elif best is not None and not args.no_refine and any(n in scene.hand.PARAMS for n in spec.names):
        points = [{n: c[n] for n in spec.names} for c in summary["candidates"]]
        refined = _do_refine(args, scene, spec, out, points)
        if refined.accepted:
            point = {n: refined.point.get(n, points[refined.candidate][n]) for n in spec.names}
            best = (point, check(point_scene(scene, point)))
            res = best[1]
            row = {"role": "refined", "rank": 1, **point, "verdict": res.verdict, "region_distance": float("nan")}
            row.update({k: getattr(res, k) for k in rows[0] if k not in row and hasattr(res, k)})
            rows = rows + [{k: row.get(k, float("nan")) for k in rows[0]}]
            from .store import open_dataset
            report.feasible_region(out, open_dataset(out), scene.name, rows)   # the refined point marked too
    if best is not None:
        from .robustness import minimum_soft_thickness
        where = report.point_text(best[0], spec)
        report.configuration(out, point_scene(scene, best[0]), best[1],
                             title=f"{'refined' if refined is not None and refined.accepted else 'most robust'} "
                                   f"grasp ({where}): {best[1].verdict}")
        if type(scene.hand).SOFT_THICKNESS is not None and not three:
            softness = minimum_soft_thickness(point_scene(scene, best[0]), tol=2.5e-4, max_checks=12,
                                              max_refinements=2)
            if softness.bracket:
                print(f"  thinnest {softness.parameter} that grasps: {softness.bracket[0] * 1e3:.2f}"
                      f"-{softness.bracket[1] * 1e3:.2f} mm")
    verification = None if args.no_verify else _do_verify(args, scene, spec, out, rows)
    if notes:
        from .store import update_summary
        update_summary(out, "notes", notes)
    path = report.write(out, scene, spec, summary, rows, best, verification, softness, refined, notes)
    print(f"  report: {path}")
    return 0


def _do_verify(args, scene, spec, out, rows) -> dict | None:
    """Physics verification of a sweep's candidates and negative controls (``rows`` of
    candidates.csv): verification.csv, verification.png and the ``verification`` entry of
    summary.json. Returns that entry (None when there is nothing to verify)."""
    import csv
    import io
    import time

    from . import report, sim
    from .config import verify_spec
    from .sim.plots import outcomes
    from .store import atomic_write, update_summary
    from .sweeps import point_scene
    from .sim.spec import resolve_backend
    vspec = verify_spec(scene.config, args.config if hasattr(args, "config") else out)
    if getattr(args, "backend", None):
        vspec = vspec.replace(backend=args.backend)
    asked = vspec.backend
    vspec = vspec.replace(backend=resolve_backend(vspec.backend))
    if vspec.backend == "mjx":
        from .config import ConfigError
        from .sim.backends import mjx_import_error
        missing = mjx_import_error()
        if missing:
            raise ConfigError(getattr(args, "config", out), "verify.backend", "mjx",
                              f"MJX cannot be imported ({missing}): install mujoco-mjx, or use mujoco")
    if not rows:
        print("  verify: no candidates or controls to verify")
        return None
    scenes = [point_scene(scene, {n: r[n] for n in spec.names}) for r in rows]
    verdicts = [r["verdict"] for r in rows]
    bar = None
    if not (args.quiet or not sys.stderr.isatty()):
        from tqdm import tqdm
        bar = tqdm(total=1, unit="chunk", desc="verify", file=sys.stderr)

    def on_chunk(done, total, env_steps, seconds):
        if bar is not None:
            bar.total = total
            bar.n = done
            bar.set_postfix(env_steps_per_s=f"{env_steps / max(seconds, 1e-9):.3g}")
            bar.refresh()

    why = " (auto: JAX has a GPU/TPU)" if asked == "auto" and vspec.backend == "mjx" else \
        " (auto: no GPU/TPU for JAX)" if asked == "auto" else ""
    print(f"  verify: backend {vspec.backend}{why}")
    t0 = time.perf_counter()
    outcome_rows = sim.verify(scenes, vspec, on_chunk=on_chunk)
    seconds = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    table = []
    for r in outcome_rows:
        cand = rows[r["candidate"]]
        table.append({"role": cand["role"], "rank": cand["rank"], **{n: cand[n] for n in spec.names},
                      "verdict": cand["verdict"], **r})
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(table[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(table)
    atomic_write(os.path.join(out, "verification.csv"), buf.getvalue())
    labels = [f"{r['role'][:4]} {r['rank']}: " + ", ".join(f"{n}={r[n]:g}" for n in spec.names) + f" ({r['verdict']})"
              for r in rows]
    report.save_figure(outcomes(outcome_rows, labels, title=f"{scene.name}: physical outcomes ({vspec.backend})"),
                       os.path.join(out, "verification.png"))
    conf = sim.confusion(verdicts, outcome_rows, labels)
    env_steps = sum(r.get("env_steps", 0) for r in outcome_rows)
    entry = {"backend": vspec.backend, "backend_requested": asked, "seconds": seconds, "confusion": conf, "plot": "verification.png",
             "csv": "verification.csv", "environments": len(outcome_rows)}
    if env_steps:
        entry["env_steps"] = env_steps
    update_summary(out, "verification", entry)
    grasps = conf["grasp_total"]
    print(f"  verify ({vspec.backend}): {len(outcome_rows)} environments in {seconds:.1f} s; "
          f"{conf['grasp_held']} held + {conf['grasp_squeezed']} squeezed of {grasps} geometric grasps; agreement "
          f"caged/not escaped {conf['cage_agreement']:.0%}, grasp/held or squeezed {conf['grasp_agreement']:.0%} "
          f"-> verification.csv")
    return entry


def _cmd_verify(args) -> int:
    """``cagejax verify DIR|CONFIG``: a finished sweep directory's candidates, or a config swept first."""
    from . import candidates
    from .store import load, read_summary
    if os.path.isdir(args.target):
        _writable_dir(args.target, args.target, "DIR")
        scene, spec, store = load(args.target)
        out = args.target
        read_summary(out)                        # the sweep must be finished
        from .config import candidates_spec
        rows = candidates.pick(store.dataset(), **candidates_spec(scene.config, args.target))
    else:
        args.config = args.target
        swept = _do_sweep(args)
        if swept is None:
            return 0
        scene, spec, out, _, rows = swept
    _do_verify(args, scene, spec, out, rows)
    return 0


def _parse_point(items, spec, source):
    from .config import ConfigError
    point = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in spec.names:
            raise ConfigError(source, "--point", item, f"must be NAME=VALUE with NAME one of {', '.join(spec.names)}")
        try:
            point[name] = float(value)
        except ValueError:
            raise ConfigError(source, f"--point {name}", value, "must be a number (m or rad)") from None
    return point


def _cmd_plot(args) -> int:
    """Pictures of a finished sweep directory: the feasible region and one configuration."""
    import matplotlib
    matplotlib.use("Agg")

    from . import candidates, report
    from .caging import check
    from .store import load, read_summary
    from .sweeps import point_scene
    _writable_dir(args.dir, args.dir, "DIR", must_exist=True)
    scene, spec, store = load(args.dir)
    ds = store.dataset()
    rows = None
    if os.path.exists(os.path.join(args.dir, "candidates.csv")):
        rows = candidates.read(os.path.join(args.dir, "candidates.csv"))
    files = [report.feasible_region(args.dir, ds, scene.name, rows)]
    files += [f for f in [report.softness_curve(args.dir, ds, scene)] if f]
    if args.point:
        point = _parse_point(args.point, spec, args.dir)
        point = {n: point.get(n, float(ds[n].values[len(ds[n]) // 2])) for n in spec.names}
        name = "point_" + "_".join(f"{n}{v:g}" for n, v in point.items()) + ".png"
    else:
        cands = read_summary(args.dir).get("candidates") or []
        point = {n: cands[0][n] for n in spec.names} if cands else None
        name = "best_candidate.png"
    if point is not None:
        res = check(point_scene(scene, point))
        where = report.point_text(point, spec)
        files.append(report.configuration(args.dir, point_scene(scene, point), res, name,
                                          title=f"{scene.name} at {where}: {res.verdict}"))
        print(f"{where}: {res.verdict} (escape clearance {_fmt_len(res.escape_clearance)})")
    for f in files:
        print(f"  wrote {f}")
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return value


def main(argv: list[str] | None = None) -> int:
    from .sweeps import DEFAULT_CHUNK
    parser = argparse.ArgumentParser(prog="cagejax", description="Certified caging-based grasping.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("check", help="check one hand configuration and object pose")
    p.add_argument("config", help="YAML config file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key (dotted path, YAML value), e.g. hand.params.width=0.05")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_check)
    for name, func, text in (("sweep", _cmd_sweep, "sweep hand parameters (the config's sweep: key) into a results store"),
                             ("run", _cmd_run, "the main job: sweep, candidates and report.md")):
        p = sub.add_parser(name, help=text)
        p.add_argument("config", help="YAML config file with a sweep: key")
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
        p.add_argument("--out", help="results directory (default: runs/<config name>)")
        p.add_argument("--overwrite", action="store_true", help="start afresh, replacing results in --out")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.add_argument("--chunk", type=_positive_int, help=f"sweep points per batch (default: {DEFAULT_CHUNK}, fewer "
                       "where their finest grids would not fit in memory; a resumed sweep keeps its own)")
        p.add_argument("--distributed", action="store_true",
                       help="several processes share the sweep (jax.distributed; see cagejax.cli)")
        if name == "run":
            p.add_argument("--no-refine", action="store_true", help="skip the optax refinement")
            p.add_argument("--no-verify", action="store_true", help="skip the physics verification")
            p.add_argument("--backend", choices=("auto", "mjx", "mujoco"),
                           help="override verify.backend (auto: mjx with a GPU/TPU, else classic mujoco)")
        p.set_defaults(func=func)
    p = sub.add_parser("verify", help="physics verification (MuJoCo) of a sweep's candidates and negative controls")
    p.add_argument("target", metavar="DIR|CONFIG", help="a finished sweep directory, or a config to sweep first")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key (CONFIG)")
    p.add_argument("--out", help="results directory for a CONFIG (default: runs/<config name>)")
    p.add_argument("--overwrite", action="store_true", help="start the sweep afresh (CONFIG)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--chunk", type=_positive_int, help="sweep points per batch (CONFIG; see sweep)")
    p.add_argument("--distributed", action="store_true", help="see sweep")
    p.add_argument("--backend", choices=("auto", "mjx", "mujoco"),
                   help="override verify.backend (auto: mjx with a GPU/TPU, else classic mujoco)")
    p.set_defaults(func=_cmd_verify)
    p = sub.add_parser("plot", help="pictures of a finished sweep directory")
    p.add_argument("dir", help="results directory of cagejax sweep / run")
    p.add_argument("--point", action="append", default=[], metavar="NAME=VALUE",
                   help="draw this sweep point's C-space (default: the most robust candidate)")
    p.set_defaults(func=_cmd_plot)
    args = parser.parse_args(argv)

    from .config import ConfigError
    from .store import StoreError
    try:
        enable_compilation_cache()
        tune_host_memory()
        return args.func(args)
    except (ConfigError, StoreError) as e:
        print(f"cagejax: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        if e.filename is None:                 # not a file the user named or the results directory
            raise
        print(f"cagejax: error: {e.filename}: {e.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cagejax: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
