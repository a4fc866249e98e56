"""Command line: ``cagejax check CONFIG [--set KEY=VALUE ...] [--json]``.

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cagejax", description="Certified caging-based grasping.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("check", help="check one hand configuration and object pose")
    p.add_argument("config", help="YAML config file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key (dotted path, YAML value), e.g. hand.params.width=0.05")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_check)
    args = parser.parse_args(argv)

    from .config import ConfigError
    try:
        enable_compilation_cache()
        return args.func(args)
    except ConfigError as e:
        print(f"cagejax: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cagejax: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
