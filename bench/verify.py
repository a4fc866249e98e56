"""Benchmark of the verification backends: env-steps/s of MJX at batch 256 against classic
MuJoCo (``mujoco.rollout``, 2 threads) on the same model and protocol, in one run, and MJX compile
time on a first run (empty persistent cache) against a second run (cache filled): the first
``verify()`` call of a fresh process minus a second, warm one.

    python bench/verify.py [--repeats 3] [--seconds 0.3] [--json out.json]
    python bench/verify.py --case 3d [--batch 64 128] [--repeats 3] [--seconds 0.3] [--json out.json]

2D workload: fig4 cross in the parallel gripper, 32 widths from 36 to 62 mm × drop in 8 directions =
256 environments (one MJX chunk), close 0.3 s + settle 0.1 s + ``--seconds`` of drop (no recovery
phase after it). Both backends are named explicitly (``verify.backend: auto`` would pick one). Every figure
is a median over ``--repeats`` warm runs. Never a timed assertion.

3D workload (``--case 3d``): a ring (torus, tube 18 mm on a 16 mm centre circle) lying flat in the
four-finger U gripper (the fig. 15 ring scene), 16 widths from 60 to 62 mm × the shake of the hand base
(a free body welded to a mocap target that the protocol moves: the 3D protocol's inputs, the target's
pose among them, all change every step) along ``batch / 16`` random directions = ``batch``
environments in one chunk of that size, close 0.3 s + settle 0.1 s + ``--seconds`` of shake, no
recovery. Env-steps/s of classic MuJoCo (2 threads) and MJX at each batch,
MJX's compile (its first call minus a warm one, in this process: the persistent cache may hold it)
and the pass/fail agreement. Batches up to 256 are allowed; on the 2-core development CPU MJX's batch
256 hung in jaxlib's batched Cholesky (bench/README.md), hence the default 64 and 128.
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


def workload_3d(batch: int, seconds: float):
    """The 3D workload (module docstring): ``(scenes, spec)`` of ``batch`` environments."""
    import numpy as np
    from cagejax.caging3d import Scene3D
    from cagejax.hands3d import HANDS_3D
    from cagejax.shapes3d import SHAPES_3D
    from cagejax.sim import VerifySpec
    ring = SHAPES_3D["torus"].from_params({"major_radius": 0.016, "minor_radius": 0.009})
    base = {"fingers": 4, "finger_length": 0.04, "u_span": 0.04, "prong_length": 0.025, "link_radius": 0.004,
            "soft_radius": 0.007, "side_offset": 0.0305}
    scenes = [Scene3D(shape=ring, pose=(0.0, 0.0, -0.0255, 1.0, 0.0, 0.0, 0.0),
                      hand=HANDS_3D["u_gripper"].from_params({**base, "width": float(w)}), name="ring_u_gripper")
              for w in np.linspace(0.060, 0.062, 16)]
    spec = VerifySpec(tests=("shake",), shake_directions=batch // 16, shake_time=seconds, recovery_time=0.0,
                      recovery_periods=0.0, chunk_size=batch)
    return scenes, spec


def _rate(scenes, spec, backend):
    from cagejax.sim import verify
    steps, secs = [0], [0.0]

    def on_chunk(done, total, env_steps, seconds):
        steps[0] += env_steps
        secs[0] += seconds
    t = time.perf_counter()
    rows = verify(scenes, spec.replace(backend=backend, threads=2), on_chunk)
    return steps[0], secs[0], time.perf_counter() - t, rows


def main_3d(args) -> None:
    from cagejax.cli import enable_compilation_cache
    enable_compilation_cache()
    from cagejax.sim import agreement
    result = {"case": "3d", "threads": 2, "batches": {}}
    for batch in args.batch:
        scenes, spec = workload_3d(batch, args.seconds)
        first = {}
        for backend in ("mujoco", "mjx"):
            t = time.perf_counter()
            _rate(scenes, spec, backend)
            first[backend] = time.perf_counter() - t
        rates, rows = {"mjx": [], "mujoco": []}, {}
        warm = {"mjx": [], "mujoco": []}
        for _ in range(args.repeats):
            for backend in ("mujoco", "mjx"):
                steps, secs, wall, rows[backend] = _rate(scenes, spec, backend)
                rates[backend].append(steps / secs)
                warm[backend].append(wall)
                print(f"batch {batch} {backend:6s} {steps} env-steps in {secs:.2f} s simulate ({wall:.2f} s wall): "
                      f"{steps / secs:,.0f} env-steps/s", flush=True)
        med = {k: statistics.median(v) for k, v in rates.items()}
        agree = agreement(rows["mujoco"], rows["mjx"])
        entry = {"envs": len(rows["mjx"]), "env_steps_per_s": med, "ratio_mjx_over_mujoco": med["mjx"] / med["mujoco"],
                 "mjx_first_call_minus_warm_s": first["mjx"] - statistics.median(warm["mjx"]),
                 "agreement": agree, "held": {k: sum(r["passed"] for r in v) for k, v in rows.items()}}
        result["batches"][batch] = entry
        print(f"batch {batch}: median env-steps/s MJX {med['mjx']:,.0f}, classic {med['mujoco']:,.0f}, ratio "
              f"{entry['ratio_mjx_over_mujoco']:.3f}; MJX first call minus warm {entry['mjx_first_call_minus_warm_s']:.1f} s; "
              f"pass/fail agreement {agree['environments']:.3f}; held {entry['held']}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", choices=("2d", "3d"), default="2d")
    ap.add_argument("--batch", type=int, nargs="+", default=[64, 128], help="3D: environments per run (multiples of 16, at most 256)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=0.3)
    ap.add_argument("--json")
    args = ap.parse_args()
    if args.case == "3d":
        if any(b % 16 or b < 16 or b > 256 for b in args.batch):
            ap.error("--batch: multiples of 16 from 16 to 256")
        return main_3d(args)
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
