"""The verification backend chosen for the machine (``verify.backend: auto``), and quiet imports."""

import json
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest

from cagejax.sim import parse_verify, resolve_backend
from cagejax.sim import spec as sim_spec

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _devices(*platforms):
    return [SimpleNamespace(platform=p, id=i) for i, p in enumerate(platforms)]


@pytest.mark.parametrize("platforms,chosen", [
    (("cpu",), "mujoco"), (("cpu", "cpu"), "mujoco"), (("gpu",), "mjx"), (("gpu", "gpu"), "mjx"),
    (("tpu",), "mjx"), (("cpu", "gpu"), "mjx")])
def test_auto_picks_mjx_only_with_an_accelerator(platforms, chosen):
    assert resolve_backend("auto", _devices(*platforms)) == chosen
    assert resolve_backend("mjx", _devices(*platforms)) == "mjx"          # explicit values are kept
    assert resolve_backend("mujoco", _devices(*platforms)) == "mujoco"


def test_auto_reads_jax_devices(monkeypatch):
    """Without an explicit list the choice follows ``jax.devices()`` (mocked: with and without a GPU)."""
    import jax
    monkeypatch.setattr(jax, "devices", lambda *a, **k: _devices("gpu"))
    assert resolve_backend("auto") == "mjx"
    monkeypatch.setattr(jax, "devices", lambda *a, **k: _devices("cpu"))
    assert resolve_backend("auto") == "mujoco"
    assert sim_spec.accelerator_platforms() == []


def test_default_and_shipped_configs_do_not_hard_code_the_backend():
    import glob

    import yaml
    assert parse_verify(None).backend == "auto" and parse_verify({}).backend == "auto"
    for path in glob.glob(os.path.join(ROOT, "configs", "*.yaml")):
        with open(path) as f:
            data = yaml.safe_load(f)
        assert "backend" not in (data.get("verify") or {}), path


def test_cli_prints_and_records_the_chosen_backend(tmp_path, monkeypatch, capsys):
    """``cagejax verify`` on a finished one-point sweep on this CPU machine: auto -> classic MuJoCo,
    said on stdout and in summary.json; an explicit --backend is kept as asked."""
    import jax

    from cagejax import cli
    monkeypatch.setattr(jax, "devices", lambda *a, **k: _devices("cpu"))
    out = str(tmp_path / "run")
    cfg = os.path.join(ROOT, "configs", "fig4_cross_parallel_gripper.yaml")
    sets = ["--set", "sweep.width=[0.044]", "--set", "grid.resolution=[64, 64, 32]",
            "--set", "verify.tests=[drop]", "--set", "verify.directions=1", "--set", "verify.drop_time=0.05"]
    assert cli.main(["verify", cfg, "--out", out, "--quiet", *sets]) == 0
    text = capsys.readouterr().out
    assert "backend mujoco (auto: no GPU/TPU for JAX)" in text
    with open(os.path.join(out, "summary.json")) as f:
        entry = json.load(f)["verification"]
    assert entry["backend"] == "mujoco" and entry["backend_requested"] == "auto"
    assert cli.main(["verify", out, "--quiet", "--backend", "mujoco"]) == 0
    assert "backend mujoco\n" in capsys.readouterr().out

    # MJX asked for but not importable: one line naming the key and the reason, exit 2; auto falls
    # back to classic MuJoCo even with a GPU
    from cagejax.sim import backends

    def missing():
        raise ImportError("No module named 'mujoco.mjx'")
    monkeypatch.setattr(backends, "import_mjx", missing)
    assert cli.main(["verify", out, "--quiet", "--backend", "mjx"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "verify.backend" in err and "No module named 'mujoco.mjx'" in err, err
    assert resolve_backend("auto", _devices("gpu")) == "mujoco"


def test_mjx_import_prints_nothing():
    """MJX probes its optional Warp backend on import and prints "Failed to import warp" when it is
    absent; cagejax's import of MJX must print nothing (it never uses Warp)."""
    code = "from cagejax.sim.backends import import_mjx; import_mjx(); import jax; jax.devices()"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT,
                         env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout == "" and "warp" not in res.stderr.lower(), (res.stdout, res.stderr)


def test_mjx_block_cache_is_keyed_on_the_fields_the_step_reads():
    """The compiled MJX block reads only ``STEP_FIELDS`` of the spec (through ``protocol.inputs`` and
    ``protocol.update``, run here with numpy on 2D and 3D environments through a ``StepSpec``, which
    refuses any other field), so specs that differ elsewhere (loads, durations, tolerances) share
    one in-process compiled function; specs that differ in a step field do not."""
    import numpy as np

    from cagejax.config import load_scene
    from cagejax.sim import VerifySpec, backends, protocol
    from cagejax.sim.verify import build
    spec = VerifySpec()
    step = backends.StepSpec(spec)
    assert step == backends.StepSpec(spec.replace(push_factor=1e12, push_time=0.1, recovery_time=0.05,
                                                  squeeze_fraction=0.2, hold_distance=0.01, directions=2))
    assert hash(step) == hash(backends.StepSpec(spec.replace(drop_time=2.0)))
    assert step != backends.StepSpec(spec.replace(dt=0.001))
    assert step.dt == spec.dt
    with pytest.raises(AttributeError, match="STEP_FIELDS"):
        step.push_factor
    for config, tests in (("configs/fig4_cross_parallel_gripper.yaml", ("drop", "shake")),
                          ("configs/fig15_sphere_u_gripper.yaml", ("drop", "shake", "move"))):
        _, info = build(load_scene(os.path.join(ROOT, config)), spec)
        env, _ = protocol.environments([info], tests, spec)
        n, dim = len(env["model"]), protocol.dimension_of(env)
        layout = backends._layout(info)
        stats = protocol.initial_stats(n, np, None, dim, nq=len(info["qpos0"]))
        q = np.tile(np.asarray(info["qpos0"], float), (n, 1))
        for t in (0.0, env["t0"][0] + 0.3, env["t_end"][0]):
            tt = np.full(n, t)
            protocol.inputs(tt, env, step, np)
            stats = protocol.update(stats, tt, q, np.zeros((n, len(q[0]) - (1 if dim == 3 else 0))), env, layout,
                                    step, np)
