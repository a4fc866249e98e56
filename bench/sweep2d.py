"""Benchmark of a width sweep: batched ``cagejax.sweep`` against sequential ``cagejax.check`` calls.

    python bench/sweep2d.py [--config configs/fig4_cross_parallel_gripper.yaml] [--points 64]
                            [--resolution 128 128 64] [--max-refinements N] [--repeats 3] [--devices N]

Sweeps the config's first swept parameter over ``--points`` values spanning its range, at the given
resolution, after one warm-up sweep (compilation). Prints the warm median, configurations/s, the
verdict counts, and the same configurations checked one by one with ``cagejax.check`` in the same
run (the baseline), with the ratio. ``--devices N`` runs on N XLA CPU host devices (the kernel's
configurations sharded over them, as on several GPUs). Never asserts a time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=os.path.join(ROOT, "configs", "fig4_cross_parallel_gripper.yaml"))
    ap.add_argument("--points", type=int, default=64)
    ap.add_argument("--resolution", type=int, nargs=3, default=[128, 128, 64])
    ap.add_argument("--max-refinements", type=int, default=None,
                    help="override grid.max_refinements (default: the config's)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunk", type=int, default=8)
    ap.add_argument("--devices", type=int, default=None, help="XLA CPU host devices (default: as configured)")
    args = ap.parse_args()
    if args.devices:
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                                   + f" --xla_force_host_platform_device_count={args.devices}").strip()

    import jax
    import numpy as np

    import cagejax
    from cagejax.caging import VERDICTS
    from cagejax.config import load_sweep
    from cagejax.sweeps import SweepSpec, point_scene, sweep

    overrides = [f"grid.resolution=[{','.join(map(str, args.resolution))}]"]
    if args.max_refinements is not None:
        overrides.append(f"grid.max_refinements={args.max_refinements}")
    scene, spec, _ = load_sweep(args.config, overrides)
    name, vals = spec.names[0], spec.values[0]
    spec = SweepSpec((name,), (tuple(float(v) for v in np.linspace(min(vals), max(vals), args.points)),))
    print(f"jax {jax.__version__} {jax.devices()}, {os.cpu_count()} CPUs; {scene.name}: {args.points} values of "
          f"{name} in [{min(vals):g}, {max(vals):g}], grid {args.resolution}, "
          f"max_refinements {scene.grid.max_refinements}, chunk {args.chunk}")

    t0 = time.perf_counter()
    out = sweep(scene, spec, args.chunk)
    first = time.perf_counter() - t0
    warm, warm_cpu = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        sweep(scene, spec, args.chunk)
        warm.append(time.perf_counter() - t0)
        warm_cpu.append(time.process_time() - c0)
    scenes = [point_scene(scene, p) for p in spec.points()]
    cagejax.check(scenes[0], keep_fields=False)
    seq, seq_cpu = [], []
    for _ in range(max(1, args.repeats // 2)):
        t0, c0 = time.perf_counter(), time.process_time()
        for s in scenes:
            cagejax.check(s, keep_fields=False)
        seq.append(time.perf_counter() - t0)
        seq_cpu.append(time.process_time() - c0)
    codes = out["verdict"].astype(int).ravel()
    counts = ", ".join(f"{v} {int((codes == i).sum())}" for i, v in enumerate(VERDICTS) if (codes == i).any())
    ws, ss = statistics.median(warm), statistics.median(seq)
    wc, sc = statistics.median(warm_cpu), statistics.median(seq_cpu)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cells = int(out["cells_evaluated"].sum())
    print(f"verdicts: {counts}")
    print(f"sweep (batched): first {first:.2f} s (incl. compile), warm median {ws:.2f} s "
          f"[{min(warm):.2f}-{max(warm):.2f}], {args.points / ws:.1f} configurations/s, {cells / ws:.3g} cells/s")
    print(f"sequential check x {args.points}: median {ss:.2f} s, {args.points / ss:.1f} configurations/s")
    print(f"ratio sequential / batched: {ss / ws:.2f}x   (issue targets: warm <= 10 s, stretch 4 s; ratio >= 3x)")
    # ratio = (CPU work ratio) x (core use ratio): what the batch saves in work, and how much better it
    # keeps the cores busy; the second factor is at most cores / (sequential cores busy)
    print(f"CPU time (all threads): batched {wc:.2f} s = {wc / ws:.2f} of {cores} cores busy; sequential {sc:.2f} s = "
          f"{sc / ss:.2f} cores busy")
    print(f"ratio = work ratio {sc / wc:.2f} (sequential CPU s / batched CPU s) x core use ratio {(wc / ws) / (sc / ss):.2f} "
          f"(at most {cores / (sc / ss):.2f} here: 3x needs a work ratio of {3 * (sc / ss) / cores:.2f} or more)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
