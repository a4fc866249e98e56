"""Cost of certifying an escape next to its threshold: sparse cells vs the dense grids.

    python bench/escape2d.py [--widths 0.051 0.050] [--repeats 3] [--dense-refinements 2] [--json FILE]

The case: the paper's Fig. 4 cross in the parallel gripper opened to ``--widths`` (m); at 51 and 50 mm
the cross leaves through a free passage well under a millimetre wide (about 0.47 mm at 50 mm), so a
certain ``not_caged`` needs cells and boundary samples far finer than the shipped 128×128×64 grid.

For each width, in this one process and after one warm-up call of each engine (compilation excluded):

- **dense**: the dense engine cagejax used before (kept as the reference ``tests/dense_reference.py``)
  with ``grid.max_refinements`` = ``--dense-refinements`` (2 reaches the 512×512×64 grid that decides
  51 mm; at 50 mm it gives up there, ``unknown``: the next level would exceed 2^24 cells, so its time
  is the time to give up);
- **sparse**: :func:`cagejax.check` with the config's grid and default settings.

Printed per engine: the verdict, cells evaluated, point-SDF evaluations, the median wall time of
``--repeats`` warm runs (and min/max), and the dense/sparse ratios of each, all measured in the same
run on the same machine. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(REPO, "configs", "fig4_cross_parallel_gripper.yaml")


def _run(fn, repeats):
    fn()                                        # warm-up: compilation and caches
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = fn()
        times.append(time.perf_counter() - t0)
    return res, times


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--widths", type=float, nargs="+", default=[0.051, 0.050])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dense-refinements", type=int, default=2)
    ap.add_argument("--json", default=None, help="write the figures to this file")
    args = ap.parse_args(argv)

    import sys
    sys.path.insert(0, os.path.join(REPO, "tests"))
    from dense_reference import check_dense

    from cagejax import check
    from cagejax.config import load_scene

    out = {}
    for w in args.widths:
        scene = load_scene(CONFIG, [f"hand.params.width={w}"])
        dense_scene = scene.replace(grid=scene.grid.__class__(**{**scene.grid.__dict__,
                                                                 "max_refinements": args.dense_refinements}))
        rows = {}
        for name, fn in (("dense", lambda: check_dense(dense_scene, keep_fields=False)),
                         ("sparse", lambda: check(scene, keep_fields=False))):
            res, times = _run(fn, args.repeats)
            rows[name] = {"verdict": res.verdict, "cells": int(res.stats["cells_evaluated"]),
                          "sdf_evaluations": int(res.stats["sdf_evaluations"]),
                          "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times)}
            if name == "sparse":
                rows[name]["escape_clearance_bounds"] = res.to_json()["escape_clearance_bounds"]
                rows[name]["max_level"] = res.stats["max_level"]
                rows[name]["rounds"] = res.stats["rounds"]
            else:
                rows[name]["finest_shape"] = res.resolution
        d, s = rows["dense"], rows["sparse"]
        ratio = {k: d[k] / s[k] for k in ("cells", "sdf_evaluations", "median_s")}
        out[str(w)] = {"dense": rows["dense"], "sparse": rows["sparse"], "dense_over_sparse": ratio}
        print(f"width {w * 1000:.1f} mm")
        for name in ("dense", "sparse"):
            r = rows[name]
            print(f"  {name:6s} {r['verdict']:10s} cells {r['cells']:>11,d}  SDF evals {r['sdf_evaluations']:>15,d}  "
                  f"wall {r['median_s']:7.2f} s (min {r['min_s']:.2f}, max {r['max_s']:.2f}, {args.repeats} runs)")
        print(f"  dense/sparse: cells {ratio['cells']:.1f}x, SDF evaluations {ratio['sdf_evaluations']:.1f}x, "
              f"wall {ratio['median_s']:.1f}x;  sparse escape clearance in {s['escape_clearance_bounds']} m, "
              f"finest level {s['max_level']}, dense finest grid {d['finest_shape']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
