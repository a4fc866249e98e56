"""Benchmark of the verification backends: env-steps/s of MJX at batch 256 against classic
MuJoCo (``mujoco.rollout``, 2 threads) on the same model and protocol, in one run, and MJX compile
time on a first run (empty persistent cache) against a second run (cache filled): the first
``verify()`` call of a fresh process minus a second, warm one.

    python bench/verify.py [--repeats 3] [--seconds 0.3] [--json out.json]

Workload: fig4 cross in the parallel gripper, 32 widths from 36 to 62 mm × drop in 8 directions =
256 environments (one MJX chunk), close 0.3 s + settle 0.1 s + ``--seconds`` of drop (no recovery
phase after it). Both backends are named explicitly (``verify.backend: auto`` would pick one). Every figure
is a median over ``--repeats`` warm runs. Never a timed assertion.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, os, sys, time
t0 = time.perf_counter()
from cagejax.cli import enable_compilation_cache
enable_compilation_cache()
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[1])))
from verify import workload
from cagejax.sim import verify
scenes, spec = workload(float(sys.argv[2]))
t1 = time.perf_counter()
verify(scenes, spec.replace(backend="mjx"))
t2 = time.perf_counter()
verify(scenes, spec.replace(backend="mjx"))                 # warm: the simulation alone
t3 = time.perf_counter()
print(json.dumps({"first_call_s": t2 - t1, "warm_call_s": t3 - t2, "compile_s": (t2 - t1) - (t3 - t2),
                  "process_s": t3 - t0}))
"""


def workload(seconds: float):
    import numpy as np
    from cagejax.config import load_scene
    from cagejax.sim import VerifySpec
    widths = np.linspace(0.036, 0.062, 32)
    scenes = [load_scene("configs/fig4_cross_parallel_gripper.yaml", [f"hand.params.width={w:.5f}"]) for w in widths]
    # no load-free recovery after the drop (0 s): the workload of the figures in bench/README.md
    return scenes, VerifySpec(tests=("drop",), drop_time=seconds, recovery_time=0.0, recovery_periods=0.0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=0.3)
    ap.add_argument("--json")
    args = ap.parse_args()
    here = os.path.abspath(__file__)

    # compile: first run (empty cache dir) vs second run (same dir), each a fresh process
    compile_runs = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, CAGEJAX_CACHE_DIR=cache)
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", CHILD, here, str(args.seconds)], env=env,
                                 capture_output=True, text=True, check=True)
            compile_runs.append(json.loads(out.stdout.strip().splitlines()[-1]))

    from cagejax.cli import enable_compilation_cache
    enable_compilation_cache()
    from cagejax.sim import agreement, verify
    scenes, spec = workload(args.seconds)
    verify(scenes, spec.replace(backend="mjx"))            # warm up (compile / cache load)
    rates = {"mjx": [], "mujoco": []}
    rows = {}
    for _ in range(args.repeats):
        for backend in ("mjx", "mujoco"):
            steps, secs = [0], [0.0]

            def on_chunk(done, total, env_steps, seconds):
                steps[0] += env_steps
                secs[0] += seconds
            t = time.perf_counter()
            rows[backend] = verify(scenes, spec.replace(backend=backend, threads=2), on_chunk)
            wall = time.perf_counter() - t
            rates[backend].append(steps[0] / secs[0])
            print(f"{backend:6s} {steps[0]} env-steps in {secs[0]:.2f} s simulate ({wall:.2f} s wall): "
                  f"{steps[0] / secs[0]:,.0f} env-steps/s", flush=True)
    med = {k: statistics.median(v) for k, v in rates.items()}
    agree = agreement(rows["mujoco"], rows["mjx"])
    result = {"envs": len(rows["mjx"]), "batch": 256, "threads": 2, "env_steps_per_s": med,
              "ratio_mjx_over_mujoco": med["mjx"] / med["mujoco"],
              "compile_first_s": compile_runs[0]["compile_s"], "compile_cached_s": compile_runs[1]["compile_s"],
              "first_call_s": [r["first_call_s"] for r in compile_runs],
              "agreement": agree}
    print(f"\nmedian env-steps/s: MJX (batch 256) {med['mjx']:,.0f}   classic (2 threads) {med['mujoco']:,.0f}"
          f"   ratio MJX/classic = {result['ratio_mjx_over_mujoco']:.3f}  (target >= 0.1, stretch 0.25)")
    print(f"MJX compile (first call minus a warm call, fresh process): {compile_runs[0]['compile_s']:.1f} s with "
          f"an empty cache, {compile_runs[1]['compile_s']:.1f} s with the cache filled (targets <= 60 s / <= 10 s); "
          f"first calls {compile_runs[0]['first_call_s']:.1f} s / {compile_runs[1]['first_call_s']:.1f} s "
          f"(include one run of the workload)")
    print(f"pass/fail agreement MJX vs classic: {agree['environments']:.3f} of environments")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
