"""Command line: ``cagejax check CONFIG [--set KEY=VALUE ...] [--json]`` and
``cagejax sweep CONFIG [--set ...] [--out DIR] [--overwrite] [--quiet]``.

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


def _cmd_sweep(args) -> int:
    import time

    from .config import load_sweep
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
    from .caging import VERDICTS
    codes = ds["verdict"].values.astype(int).ravel()
    summary = {"config": scene.name, "axes": {n: list(v) for n, v in zip(spec.names, spec.values)},
               "points": spec.size, "chunks": len(chunks(spec, args.chunk)), "resumed_chunks": len(done),
               "verdict_counts": {k: int(np.sum(codes == i)) for i, k in enumerate(VERDICTS)},
               "seconds": elapsed, "versions": _versions()}
    if len(spec.names) == 1:
        x = np.asarray(spec.values[0])
        g = x[codes == VERDICTS.index("grasp")]
        summary["grasp_interval"] = [float(g.min()), float(g.max())] if len(g) else None
    from . import candidates
    rows = candidates.pick(ds)
    candidates.write(os.path.join(out, "candidates.csv"), rows)
    summary["candidates"] = [r for r in rows if r["role"] == "candidate"]
    store.write_summary(summary)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .plot import sweep_map
    ax = sweep_map(ds, title=f"{scene.name}: feasible region")
    ax.figure.tight_layout()
    tmp = os.path.join(out, ".feasible_region.tmp.png")
    ax.figure.savefig(tmp, dpi=100)
    os.replace(tmp, os.path.join(out, "feasible_region.png"))     # never a half-written picture
    plt.close(ax.figure)
    counts = ", ".join(f"{k} {n}" for k, n in summary["verdict_counts"].items() if n)
    print(f"{scene.name}: {spec.size} points ({counts}) in {elapsed:.1f} s -> {out}")
    if "grasp_interval" in summary and summary["grasp_interval"]:
        lo, hi = summary["grasp_interval"]
        print(f"  grasp for {spec.names[0]} in [{lo:g}, {hi:g}]")
    if summary["candidates"]:
        best = summary["candidates"][0]
        where = ", ".join(f"{n}={best[n]:g}" for n in spec.names)
        print(f"  most robust grasp: {where} (escape clearance {best['escape_clearance'] * 1e3:+.2f} mm); "
              f"{len(rows)} rows in candidates.csv")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cagejax", description="Certified caging-based grasping.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("check", help="check one hand configuration and object pose")
    p.add_argument("config", help="YAML config file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key (dotted path, YAML value), e.g. hand.params.width=0.05")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_check)
    p = sub.add_parser("sweep", help="sweep hand parameters (the config's sweep: key) into a results store")
    p.add_argument("config", help="YAML config file with a sweep: key")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    p.add_argument("--out", help="results directory (default: runs/<config name>)")
    p.add_argument("--overwrite", action="store_true", help="replace results of a different config in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--chunk", type=int, default=8, help="sweep points per batch (default 8)")
    p.set_defaults(func=_cmd_sweep)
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
