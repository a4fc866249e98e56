"""Command line: ``cagejax check CONFIG [--set KEY=VALUE ...] [--json]``,
``cagejax sweep CONFIG [--set ...] [--out DIR] [--overwrite] [--quiet]`` and ``cagejax run`` (the same
options: sweep, candidates, report.md).

Exit status: 0 whenever an answer was produced (any verdict), 2 for bad input (the message names the
file, the key, the value and what is allowed), 1 for an internal error.

JAX's persistent compilation cache is turned on, in the user's cache directory
(``$CAGEJAX_CACHE_DIR`` overrides it, ``CAGEJAX_CACHE_DIR=off`` disables it), so a second run does
not compile again.
"""

from __future__ import annotations

import argparse
import json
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


def _fmt_len(v):
    return "—" if v is None else f"{v * 1e3:+.2f} mm"


def _summary(scene, res) -> str:
    tri = {True: "yes", False: "no", None: "unknown"}
    lines = [
        f"{scene.name}: {res.verdict.upper()}",
        f"  caged by rigid parts : {tri[res.caged]}",
        f"  soft parts deform    : {tri[res.soft_deformation]}",
        f"  interference at q_obj: {tri[res.interference]}",
        f"  escape clearance     : {_fmt_len(res.escape_clearance)}  (negative: penetration needed to escape)",
        f"  deformation depth    : {_fmt_len(res.deformation_depth)}",
        "  capture measure      : " + ("—" if res.capture_measure is None else f"{res.capture_measure:.3e} m²·rad"),
        f"  grid                 : {' x '.join(map(str, res.resolution))} cells"
        f" ({res.stats['refinements']} extra refinements, {res.stats['cells_evaluated']} cells evaluated)",
        f"  time                 : {res.timings['total_s']:.3f} s",
    ]
    if scene.expect and scene.expect != res.verdict:
        lines.append(f"  note: the config documents the verdict '{scene.expect}'")
    return "\n".join(lines)


def _cmd_check(args) -> int:
    from .caging import check
    from .config import load_scene
    scene = load_scene(args.config, args.set)
    res = check(scene, keep_fields=False)
    if args.json:
        print(json.dumps(res.to_json()))
    else:
        print(_summary(scene, res))
    return 0


def _versions() -> dict:
    import jax
    import numpy
    from . import __version__
    return {"cagejax": __version__, "jax": jax.__version__, "numpy": numpy.__version__}


def _save(fig, path: str) -> None:
    """Save a figure without ever leaving a half-written file."""
    import matplotlib.pyplot as plt
    tmp = os.path.join(os.path.dirname(path), ".tmp-" + os.path.basename(path))
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, path)
    plt.close(fig)


def _do_sweep(args):
    """Sweep into the results store (resuming), then summary.json, candidates.csv and the plot."""
    import time

    import matplotlib
    matplotlib.use("Agg")

    from . import candidates
    from .caging import VERDICTS
    from .config import load_sweep
    from .plot import sweep_map
    from .store import SweepStore
    from .sweep import chunks, sweep
    scene, spec, data = load_sweep(args.config, args.set)
    out = args.out or os.path.join("runs", scene.name)
    store = SweepStore.open(out, data, spec, args.chunk, args.overwrite, _versions())
    done = store.finished()
    bar = None
    if not (args.quiet or not sys.stderr.isatty()):
        from tqdm import tqdm
        bar = tqdm(total=len(chunks(spec, args.chunk)) - len(done), unit="chunk", desc=scene.name, file=sys.stderr)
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
    elapsed = time.perf_counter() - t0
    ds = store.dataset()
    codes = ds["verdict"].values.astype(int).ravel()
    summary = {"config": scene.name, "axes": {n: list(v) for n, v in zip(spec.names, spec.values)},
               "points": spec.size, "chunks": len(chunks(spec, args.chunk)), "resumed_chunks": len(done),
               "verdict_counts": {k: int(np.sum(codes == i)) for i, k in enumerate(VERDICTS)},
               "seconds": elapsed, "versions": _versions()}
    if len(spec.names) == 1:
        x = np.asarray(spec.values[0])
        g = x[codes == VERDICTS.index("grasp")]
        summary["grasp_interval"] = [float(g.min()), float(g.max())] if len(g) else None
    rows = candidates.pick(ds)
    candidates.write(os.path.join(out, "candidates.csv"), rows)
    summary["candidates"] = [r for r in rows if r["role"] == "candidate"]
    store.write_summary(summary)
    ax = sweep_map(ds, title=f"{scene.name}: feasible region")
    ax.figure.tight_layout()
    _save(ax.figure, os.path.join(out, "feasible_region.png"))
    counts = ", ".join(f"{k} {n}" for k, n in summary["verdict_counts"].items() if n)
    print(f"{scene.name}: {spec.size} points ({counts}) in {elapsed:.1f} s -> {out}")
    if summary.get("grasp_interval"):
        lo, hi = summary["grasp_interval"]
        print(f"  grasp for {spec.names[0]} in [{lo:g}, {hi:g}]")
    if summary["candidates"]:
        best = summary["candidates"][0]
        where = ", ".join(f"{n}={best[n]:g}" for n in spec.names)
        print(f"  most robust grasp: {where} (escape clearance {best['escape_clearance'] * 1e3:+.2f} mm); "
              f"{len(rows)} rows in candidates.csv")
    return scene, spec, out, summary, rows


def _cmd_sweep(args) -> int:
    _do_sweep(args)
    return 0


def _cmd_run(args) -> int:
    """The main job: sweep -> candidates -> report.md (physics verification joins with issue 4)."""
    import matplotlib.pyplot as plt

    from .caging import check
    from .plot import cspace_slice, draw_scene
    from .sweep import point_scene
    scene, spec, out, summary, rows = _do_sweep(args)
    lines = [f"# {scene.name}", "", scene.config.get("description", "") if scene.config else "", "",
             f"Sweep of {', '.join(spec.names)}: {summary['points']} points, "
             + ", ".join(f"{k} {n}" for k, n in summary["verdict_counts"].items() if n) + ".", ""]
    if summary.get("grasp_interval"):
        lo, hi = summary["grasp_interval"]
        lines += [f"Certified grasps for {spec.names[0]} in [{lo:g}, {hi:g}].", ""]
    lines += ["![feasible region](feasible_region.png)", ""]
    if rows:
        keys = list(rows[0])
        units = {"escape_clearance": " (m)", "deformation_depth": " (m)", "region_distance": " (steps)"}
        lines += ["| " + " | ".join(k + units.get(k, "") for k in keys) + " |", "|" + "---|" * len(keys)]
        for r in rows:
            lines.append("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values()) + " |")
        lines.append("")
    best = summary["candidates"][0] if summary["candidates"] else None
    if best is not None:
        point = {n: best[n] for n in spec.names}
        res = check(point_scene(scene, point))
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
        draw_scene(point_scene(scene, point), ax=axes[0], title=f"most robust grasp: {res.verdict}")
        cspace_slice(res, ax=axes[1])
        fig.tight_layout()
        _save(fig, os.path.join(out, "best_candidate.png"))
        where = ", ".join(f"{n} = {v:g}" for n, v in point.items())
        lines += ["## Most robust grasp", "", f"{where}, re-checked on its own grid: verdict **{res.verdict}**, escape clearance "
                  f"{res.escape_clearance * 1e3:+.2f} mm, deformation depth "
                  f"{(res.deformation_depth or float('nan')) * 1e3:.2f} mm.", "",
                  "![most robust grasp](best_candidate.png)", ""]
    lines += ["Physics verification of the candidates is not part of this run yet.", ""]
    from .store import atomic_write
    atomic_write(os.path.join(out, "report.md"), "\n".join(lines))
    print(f"  report: {os.path.join(out, 'report.md')}")
    return 0


def main(argv: list[str] | None = None) -> int:
    from .sweep import DEFAULT_CHUNK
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
        p.add_argument("--chunk", type=int, default=DEFAULT_CHUNK, help=f"sweep points per batch (default {DEFAULT_CHUNK})")
        p.set_defaults(func=func)
    args = parser.parse_args(argv)

    from .config import ConfigError
    from .store import StoreError
    try:
        enable_compilation_cache()
        return args.func(args)
    except (ConfigError, StoreError) as e:
        print(f"cagejax: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cagejax: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
