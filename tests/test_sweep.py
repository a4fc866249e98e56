"""Sweeps: closed-form feasible intervals, the results store (as plain xarray opens it), resume after
kill -9 and after a chunk interrupted in the middle of its writes, bad input."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

import cagejax
import cagejax.candidates
from cagejax import cli
from cagejax.caging import VERDICTS
from cagejax.config import ConfigError, load_sweep
from cagejax.store import StoreError, SweepStore
from cagejax.sweeps import FIELDS, NOT_COMPUTED, SweepSpec, block_shape, chunk_points, chunks, sweep

R, T, P = 0.02, 0.008, 0.005        # docs/oracles.md B: disc radius, tip length, pad thickness


def config(tmp_path, sweep_spec, name="sw", grid=(64, 64, 32), **hand):
    data = {"object": {"shape": "disc", "params": {"radius": R}, "pose": [0.0, 0.027, 0.0]},
            "hand": {"type": "parallel_gripper", "params": {"width": 0.05, **hand}},
            "grid": {"resolution": list(grid)}, "sweep": sweep_spec}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def stored(out) -> dict:
    """``{field: array of the sweep's shape}`` of a results directory, via ``cagejax.load``."""
    ds = cagejax.load(str(out))
    return {f: ds[f].values for f in FIELDS}


def plain_xarray(out) -> dict:
    """What xarray alone (cagejax not importable) reads from ``out/results.zarr``: dims, coordinates,
    the verdict's dtype, flags and values, the dataset's attributes, and any warnings."""
    code = f"""
import json, sys, warnings
sys.modules["cagejax"] = None                      # any import of cagejax fails
warnings.simplefilter("error")
import xarray as xr
ds = xr.open_zarr({str(out / "results.zarr")!r})
v = ds["verdict"]
print(json.dumps({{"dims": list(v.dims), "sizes": dict(ds.sizes), "dtype": str(v.dtype),
                  "coords": {{n: ds[n].values.tolist() for n in v.dims}}, "verdict": v.values.tolist(),
                  "flag_meanings": v.attrs.get("flag_meanings"), "flag_values": v.attrs.get("flag_values"),
                  "verdicts": ds.attrs.get("verdicts"), "data_vars": sorted(ds.data_vars),
                  "escape_clearance": ds["escape_clearance"].values.tolist()}}))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.parametrize("shape, chunk", [((19,), 8), ((12,), 2), ((17, 9), 8), ((3, 2), 2), ((4, 3, 5), 6),
                                          ((1,), 8)])
def test_chunks_are_blocks_that_tile_the_sweep_once(shape, chunk):
    """Every sweep point lies in exactly one chunk; a chunk is a rectangular block of at most
    ``chunk`` points in C order; no tiling by blocks of at most ``chunk`` points has fewer blocks;
    one axis gives the flat ranges of ``chunk`` points."""
    import itertools
    spec = SweepSpec(tuple(f"a{i}" for i in range(len(shape))), tuple(tuple(range(n)) for n in shape))
    regions = chunks(spec, chunk)
    seen = np.zeros(spec.size, int)
    for region in regions:
        pts = chunk_points(spec, region)
        assert 1 <= len(pts) <= chunk
        block = np.stack(np.unravel_index(pts, shape), -1)
        lo, hi = block.min(0), block.max(0)
        assert len(pts) == np.prod(hi - lo + 1)                        # rectangular
        assert [r.start for r in region] == lo.tolist() and [r.stop for r in region] == (hi + 1).tolist()
        assert np.all(np.diff(pts) > 0)                                 # C order within the block
        seen[pts] += 1
    assert np.all(seen == 1)
    fewest = min(np.prod([-(-n // b) for n, b in zip(shape, bs)])
                 for bs in itertools.product(*[range(1, n + 1) for n in shape]) if np.prod(bs) <= chunk)
    assert len(regions) == fewest
    if len(shape) == 1:
        assert [(r[0].start, r[0].stop) for r in regions] == [(s, min(s + chunk, shape[0]))
                                                              for s in range(0, shape[0], chunk)]


def test_width_sweep_matches_the_closed_form_within_one_step(tmp_path):
    scene, spec, _ = load_sweep(config(tmp_path, {"width": {"start": 0.036, "stop": 0.062, "num": 27}}))
    out = sweep(scene, spec)
    w = np.asarray(spec.values[0])
    step = w[1] - w[0]
    grasp = w[out["verdict"] == VERDICTS.index("grasp")]
    lo, hi = 2 * R, 2 * R + 2 * min(T, P)              # grasp iff 2R < w < 2R + 2 min(t, p)
    assert abs(grasp.min() - lo) <= step + 1e-9 and abs(grasp.max() - hi) <= step + 1e-9
    # never a wrong certain verdict anywhere on the axis
    for wi, code in zip(w, out["verdict"].astype(int)):
        v = VERDICTS[code]
        truth = ("interference" if wi < 2 * R else "grasp" if wi < hi else
                 "cage_only" if wi < 2 * R + 2 * T else "not_caged")
        assert v in (truth, "unknown")


def test_two_parameter_sweep_store_and_dataset(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = config(tmp_path, {"width": [0.044, 0.047, 0.053], "pad_thickness": [0.002, 0.005]})
    out = tmp_path / "run"
    assert cli.main(["sweep", path, "--out", str(out), "--quiet"]) == 0
    assert "6 points" in capsys.readouterr().out
    for f in ("config.yaml", "store.json", "summary.json", "feasible_region.png", "softness.png"):
        assert (out / f).exists(), f                   # width x pad_thickness: the softness curve too
    ds = cagejax.load(str(out))
    assert ds["verdict"].dims == ("width", "pad_thickness") and ds["verdict"].shape == (3, 2)
    assert np.allclose(ds["width"].values, [0.044, 0.047, 0.053])
    assert np.allclose(ds["pad_thickness"].values, [0.002, 0.005])
    assert ds["width"].attrs["units"] == "m" and ds.attrs["verdicts"] == list(VERDICTS)
    v = np.vectorize(lambda c: VERDICTS[c])(ds["verdict"].values.astype(int))
    # p = 0.002: grasp iff w < 0.044 -> w = 0.044 sits on the threshold; p = 0.005: grasp iff w < 0.050
    assert v[1, 0] in ("cage_only", "unknown") and v[1, 1] in ("grasp", "unknown")
    assert v[2, 1] in ("cage_only", "unknown")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["points"] == 6 and sum(summary["verdict_counts"].values()) == 6
    # plain xarray, no cagejax: the same dims, coordinates, codes and their names, no warning
    plain = plain_xarray(out)
    assert plain["dims"] == ["width", "pad_thickness"] and plain["sizes"] == {"width": 3, "pad_thickness": 2}
    assert plain["coords"] == {"width": [0.044, 0.047, 0.053], "pad_thickness": [0.002, 0.005]}
    assert plain["verdict"] == ds["verdict"].values.tolist() and plain["dtype"] == "int8"
    assert plain["flag_meanings"].split() == list(VERDICTS) and plain["flag_values"] == list(range(len(VERDICTS)))
    assert plain["verdicts"] == list(VERDICTS) and plain["data_vars"] == sorted(FIELDS)


def test_interrupted_chunk_is_not_finished_and_resume_computes_only_the_rest(tmp_path, monkeypatch, capsys):
    """A sweep interrupted in the middle of a chunk's writes (some fields stored, then Ctrl-C) leaves
    that chunk unfinished: no marker, its verdicts still not computed when plain xarray reads the
    store. The same command then computes only the chunks without a marker and ends with the
    arrays of an uninterrupted sweep. Each chunk is one zarr chunk of every variable."""
    import zarr
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = config(tmp_path, {"width": [0.044, 0.047, 0.053], "pad_thickness": [0.002, 0.005]}, grid=(32, 32, 16))
    out = tmp_path / "run"
    cmd = ["sweep", path, "--out", str(out), "--quiet", "--chunk", "2"]    # blocks of 1 x 2: three chunks
    writes = []
    real_setitem = zarr.Array.__setitem__

    def interrupting(self, key, value):
        if self.basename in FIELDS:                 # not the coordinates written when the store is made
            writes.append(self.basename)
        if len(writes) == len(FIELDS) + 5:          # chunk 0 stored; chunk 1: four fields, Ctrl-C in the fifth
            raise KeyboardInterrupt
        real_setitem(self, key, value)

    monkeypatch.setattr(zarr.Array, "__setitem__", interrupting)
    assert cli.main(cmd) == 130
    monkeypatch.setattr(zarr.Array, "__setitem__", real_setitem)
    assert "verdict" in writes[:len(FIELDS)] and "verdict" not in writes[len(FIELDS):]
    _, spec, _ = load_sweep(path)
    assert SweepStore(str(out), spec, 2).finished() == {0} and not (out / "summary.json").exists()
    half = stored(out)
    assert np.all(half["verdict"][1:] == NOT_COMPUTED) and np.all(half["verdict"][0] >= 0)
    assert np.all(half["grasp"][1] != NOT_COMPUTED)               # chunk 1 was half written
    assert plain_xarray(out)["verdict"][1] == [NOT_COMPUTED] * 2

    written = []
    real_write = SweepStore.write_chunk
    monkeypatch.setattr(SweepStore, "write_chunk", lambda self, i, rows: (written.append(i), real_write(self, i, rows)))
    assert cli.main(cmd) == 0
    assert written == [1, 2] and json.loads((out / "summary.json").read_text())["resumed_chunks"] == 1
    scene, spec, _ = load_sweep(path)
    uninterrupted = sweep(scene, spec, chunk_size=2)
    resumed = stored(out)
    for f in FIELDS:
        assert np.array_equal(resumed[f], uninterrupted[f], equal_nan=True), f
    meta = json.loads((out / "results.zarr" / "verdict" / "zarr.json").read_text())
    assert meta["chunk_grid"]["configuration"]["chunk_shape"] == [1, 2] == list(block_shape(spec.shape, 2))
    assert meta["dimension_names"] == ["width", "pad_thickness"]
    assert sorted(os.listdir(out / "results.zarr" / "verdict" / "c")) == ["0", "1", "2"]


def test_a_store_of_the_old_flat_layout_is_refused(tmp_path, monkeypatch, capsys):
    """A results directory written before the store kept the sweep's shape (flat arrays, no
    dimension names): reading it or resuming into it is exit 2 with one line that says so."""
    import zarr
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = config(tmp_path, {"width": [0.044, 0.047]})
    out = tmp_path / "old"
    out.mkdir()
    (out / "done").mkdir()
    (out / "config.yaml").write_text(open(path).read())
    (out / "store.json").write_text(json.dumps({"fingerprint": "0123456789abcdef", "chunk_size": 8,
                                                "axes": ["width"], "shape": [2], "versions": {}}))
    g = zarr.open_group(str(out / "results.zarr"), mode="w")
    for f in FIELDS:
        g.create_array(f, shape=(2,), chunks=(8,), dtype="f8")
    g.create_array("axis_width", shape=(2,), chunks=(2,), dtype="f8")
    for argv in (["plot", str(out)], ["verify", str(out)], ["sweep", path, "--out", str(out), "--quiet"]):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert "older cagejax" in err and str(out) in err and "--overwrite" in err and "\n" not in err, argv
    with pytest.raises(StoreError, match="older cagejax"):
        cagejax.load(str(out))


def test_changed_config_is_refused_then_overwritten(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    out = str(tmp_path / "run")
    a = config(tmp_path, {"width": [0.045, 0.047]}, name="a")
    b = config(tmp_path, {"width": [0.045, 0.048]}, name="b")
    assert cli.main(["sweep", a, "--out", out, "--quiet"]) == 0
    assert cli.main(["sweep", b, "--out", out, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cagejax: error:") and out in err and "--overwrite" in err
    assert cli.main(["sweep", b, "--out", out, "--quiet", "--overwrite"]) == 0


@pytest.mark.parametrize("spec, key", [
    ({"widht": [0.04]}, "sweep.widht"),
    ({"width": {"start": 0.04, "stop": 0.05}}, "sweep.width"),
    ({"width": {"start": 0.04, "stop": 0.05, "num": 0}}, "sweep.width.num"),
    ({"width": []}, "sweep.width"),
    ({"width": ["wide"]}, "sweep.width"),
    ({"width": [0.01]}, "hand.params.tip_length"),      # tips would overlap at this width
])
def test_bad_sweep_specs_name_the_key(tmp_path, spec, key):
    with pytest.raises(ConfigError) as info:
        load_sweep(config(tmp_path, spec))
    assert key in str(info.value) and "sw.yaml" in str(info.value)


def test_killed_sweep_resumes_to_the_same_results(tmp_path, session_cache_dir):
    """A real `cagejax sweep` process is killed (SIGKILL) mid-run; the same command resumes it and
    ends with the arrays of an uninterrupted run."""
    path = config(tmp_path, {"width": {"start": 0.038, "stop": 0.06, "num": 12}})
    env = dict(os.environ, CAGEJAX_CACHE_DIR=session_cache_dir)
    cmd = [sys.executable, "-m", "cagejax.cli", "sweep", path, "--chunk", "2", "--quiet"]
    killed, full = tmp_path / "killed", tmp_path / "full"
    proc = subprocess.Popen(cmd + ["--out", str(killed)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    done = killed / "done"

    def markers():            # finished chunks (a marker is written to a temporary file, then renamed)
        return [n for n in os.listdir(done) if n.endswith(".done")] if done.exists() else []

    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if len(markers()) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_before = len(markers())
    assert 2 <= n_before < 6 and not (killed / "summary.json").exists()
    subprocess.run(cmd + ["--out", str(killed)], env=env, check=True, capture_output=True)
    subprocess.run(cmd + ["--out", str(full)], env=env, check=True, capture_output=True)
    resumed = json.loads((killed / "summary.json").read_text())
    assert resumed["resumed_chunks"] >= n_before
    a, b = stored(killed), stored(full)
    for f in FIELDS:
        assert np.array_equal(a[f], b[f], equal_nan=True), f


def test_sharded_sweep_gives_the_arrays_of_one_device(tmp_path, session_cache_dir):
    """The same `cagejax sweep` on one CPU device and on two (XLA host devices): the kernel's
    configuration axis is sharded over both, and every stored array is identical."""
    path = config(tmp_path, {"width": {"start": 0.038, "stop": 0.056, "num": 7}}, grid=(32, 32, 16))
    base = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    base["CAGEJAX_CACHE_DIR"] = session_cache_dir
    arrays = {}
    for n in (1, 2):
        env = dict(base, XLA_FLAGS=f"--xla_force_host_platform_device_count={n}")
        out = tmp_path / f"dev{n}"
        subprocess.run([sys.executable, "-m", "cagejax.cli", "sweep", path, "--quiet", "--out", str(out)],
                       env=env, check=True, capture_output=True)
        assert json.loads((out / "summary.json").read_text())["devices"] == n
        arrays[n] = stored(out)
    assert set(arrays[1]) == set(arrays[2])
    for f in arrays[1]:
        assert np.array_equal(arrays[1][f], arrays[2][f], equal_nan=True), f
    assert np.any(arrays[1]["verdict"] == VERDICTS.index("grasp"))


def test_concurrent_sweep_gives_the_arrays_of_a_serial_loop(tmp_path, monkeypatch):
    """Two chunks in flight and each chunk's scenes on threads give exactly what one chunk, one
    scene at a time gives."""
    import importlib
    caging, sweep_mod = importlib.import_module("cagejax.caging"), importlib.import_module("cagejax.sweeps")
    path = config(tmp_path, {"width": {"start": 0.038, "stop": 0.056, "num": 13}}, grid=(32, 32, 16))
    scene, spec, _ = load_sweep(path)
    concurrent = sweep(scene, spec, chunk_size=4)
    monkeypatch.setattr(sweep_mod, "IN_FLIGHT", 1)
    monkeypatch.setattr(caging, "_each", lambda fn, items: [fn(x) for x in items])
    serial = sweep(scene, spec, chunk_size=4)
    for f in serial:
        assert np.array_equal(concurrent[f], serial[f], equal_nan=True), f
    assert len(set(concurrent["verdict"].tolist())) >= 3


def test_two_processes_share_a_sweep(tmp_path, session_cache_dir):
    """`cagejax sweep --distributed` in two processes (jax.distributed on this machine) fills one
    results directory, each computing every other chunk; the arrays equal a one-process run."""
    import socket
    path = config(tmp_path, {"width": {"start": 0.038, "stop": 0.056, "num": 7}}, grid=(32, 32, 16))
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["CAGEJAX_CACHE_DIR"] = session_cache_dir
    cmd = [sys.executable, "-m", "cagejax.cli", "sweep", path, "--quiet", "--chunk", "2"]
    subprocess.run(cmd + ["--out", str(tmp_path / "one")], env=env, check=True, capture_output=True)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    procs = [subprocess.Popen(cmd + ["--out", str(tmp_path / "two"), "--distributed"], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT,
                              env=dict(env, JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{port}", CAGEJAX_NUM_PROCESSES="2",
                                       CAGEJAX_PROCESS_ID=str(i))) for i in (0, 1)]
    outputs = [p.communicate(timeout=300)[0].decode() for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outputs
    summary = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert summary["processes"] == 2 and "points" in outputs[0] and "points" not in outputs[1]
    a, b = stored(tmp_path / "one"), stored(tmp_path / "two")
    for f in FIELDS:
        assert np.array_equal(a[f], b[f], equal_nan=True), f


def test_candidates_are_deep_in_the_region_and_controls_just_outside(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = config(tmp_path, {"width": {"start": 0.036, "stop": 0.062, "num": 27}})
    out = tmp_path / "run"
    assert cli.main(["sweep", path, "--out", str(out), "--quiet"]) == 0
    assert "most robust grasp" in capsys.readouterr().out
    import csv
    rows = list(csv.DictReader(open(out / "candidates.csv")))
    cand = [r for r in rows if r["role"] == "candidate"]
    ctrl = [r for r in rows if r["role"] == "negative_control"]
    assert cand and ctrl
    # the grasp interval is (0.040, 0.050): the most robust width sits in its middle
    assert abs(float(cand[0]["width"]) - 0.045) <= 0.0015
    assert all(r["verdict"] == "grasp" for r in cand)
    assert float(cand[0]["region_distance"]) >= float(cand[-1]["region_distance"])
    for r in ctrl:
        assert r["verdict"] in ("cage_only", "not_caged") and 0.050 <= float(r["width"]) <= 0.060
    # the nearest certain escape (past 2R + 2t = 0.056) with the control margin (an escape clearance of at
    # least cagejax.candidates.DEFAULT_MARGIN, where the sweep has one) is always among the controls
    ds = cagejax.load(str(out))
    not_caged = ds["verdict"].values == cagejax.caging.VERDICTS.index("not_caged")
    wide = not_caged & (ds["escape_clearance"].values >= cagejax.candidates.DEFAULT_MARGIN)
    escapes = ds["width"].values[wide if wide.any() else not_caged]
    assert [float(r["width"]) for r in ctrl if r["verdict"] == "not_caged"] == [pytest.approx(escapes.min())]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["candidates"][0]["width"] == float(cand[0]["width"])
    plain = plain_xarray(out)                          # one swept parameter: one dim
    assert plain["dims"] == ["width"] and len(plain["coords"]["width"]) == 27
    assert plain["verdict"] == cagejax.load(str(out))["verdict"].values.tolist()


def test_check_also_refuses_a_bad_sweep_key(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = config(tmp_path, {"widht": [0.04]})
    assert cli.main(["check", path]) == 2
    err = capsys.readouterr().err
    assert "sweep.widht" in err and "allowed: width" in err


def test_run_writes_the_report(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = config(tmp_path, {"width": {"start": 0.04, "stop": 0.052, "num": 7}})
    out = tmp_path / "run"
    assert cli.main(["run", path, "--out", str(out), "--quiet", "--no-verify"]) == 0
    report = (out / "report.md").read_text()
    for f in ("feasible_region.png", "best_candidate.png", "candidates.csv", "summary.json", "results.zarr"):
        assert (out / f).exists(), f
        if f.endswith(".png"):
            assert f"({f})" in report
    assert "| candidate | 1 |" in report and "verdict **grasp**" in report
    # the robustness of the chosen grasp: optax refinement, pose tolerance, the thinnest pads
    assert "## Refinement (optax)" in report and (out / "refine.png").exists()
    assert "translation:" in report and "Thinnest `pad_thickness`" in report
    refine = json.loads((out / "summary.json").read_text())["refine"]
    assert refine["verdict"] == "grasp" or not refine["accepted"]
    # the pictures again from the directory, and one chosen point's C-space picture
    capsys.readouterr()
    assert cli.main(["plot", str(out), "--point", "width=0.05"]) == 0
    assert (out / "point_width0.05.png").exists() and "width=0.05: " in capsys.readouterr().out
    assert cli.main(["plot", str(out), "--point", "widht=0.05"]) == 2
    assert "--point" in capsys.readouterr().err
    assert cli.main(["plot", str(tmp_path)]) == 2
    assert "not a cagejax results directory" in capsys.readouterr().err


def test_verify_a_sweep_directory_and_run_with_verification(tmp_path, monkeypatch, capsys):
    """`cagejax verify DIR` simulates the candidates and negative controls of a finished sweep with
    classic MuJoCo: one CSV row per configuration × test × direction, the confusion table in
    summary.json, the figure; `cagejax run` puts it in the report. Bad verify keys are exit 2."""
    import csv
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = config(tmp_path, {"width": {"start": 0.038, "stop": 0.062, "num": 13}})
    out = tmp_path / "run"
    assert cli.main(["sweep", path, "--out", str(out), "--quiet"]) == 0
    assert cli.main(["verify", str(out), "--backend", "mujoco", "--quiet"]) == 0
    with open(out / "verification.csv") as f:
        rows = list(csv.DictReader(f))
    roles = {r["role"] for r in rows}
    assert roles == {"candidate", "negative_control"}
    assert {r["test"] for r in rows} == {"drop", "push", "shake"}
    n_configs = len({(r["role"], r["rank"]) for r in rows})
    assert len(rows) == n_configs * (8 + 8 + 3)
    summary = json.loads((out / "summary.json").read_text())
    conf = summary["verification"]["confusion"]
    assert conf["candidates"] == n_configs and 0.0 <= conf["agreement"] <= 1.0
    assert "grasp" in conf["table"] and (out / "verification.png").exists()
    assert "points" in summary                       # the sweep's summary is kept

    bad = tmp_path / "bad.yaml"
    data = yaml.safe_load(open(path))
    data["verify"] = {"backend": "mujoco", "pushh_factor": 3}
    bad.write_text(yaml.safe_dump(data))
    capsys.readouterr()
    assert cli.main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "verify.pushh_factor" in err and "\n" not in err.strip()

    data["verify"] = {"backend": "mujoco"}
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(data))
    assert cli.main(["run", str(good), "--out", str(tmp_path / "run2"), "--quiet"]) == 0
    report = (tmp_path / "run2" / "report.md").read_text()
    assert "## Physics verification" in report and "(verification.png)" in report


def test_parse_sweep_takes_the_hands_sweepable_paths_and_units():
    """The names a sweep may take are the hand's sweepable paths (every scalar parameter of a named
    family, every number of a primitives hand's lists by its dotted path) and the pose offsets; each
    axis carries its unit."""
    from cagejax.hands import HANDS
    from cagejax.spec import ParamError
    from cagejax.sweeps import parse_sweep
    gripper = HANDS["parallel_gripper"].from_params({"width": 0.05})
    robots = HANDS["disc_robots"].from_params({"spread": 0.3})
    assert gripper.sweepable_paths() == list(HANDS["parallel_gripper"].PARAMS)
    assert "count" not in robots.sweepable_paths() and "phase" in robots.sweepable_paths()
    spec = parse_sweep({"phase": [0.0, 0.1], "spread": [0.3], "pose_theta": [0.2]}, robots)
    assert spec.units == ("rad", "m", "rad")
    # a family (class) allows what every hand of it has: the same as an instance of a named family
    assert parse_sweep({"width": [0.05]}, type(gripper)) == parse_sweep({"width": [0.05]}, gripper)
    hand = HANDS["primitives"].from_params({
        "rigid": [{"box": {"center": [0.0, 0.0], "half_size": [0.01, 0.02], "angle": 0.0}}],
        "soft": [{"capsule": {"from": [0.0, 0.0], "to": [0.0, 0.01], "radius": 0.002}}]})
    spec = parse_sweep({"rigid.0.box.center.1": [0.0, 0.001], "rigid.0.box.angle": [0.0],
                        "soft.0.capsule.radius": {"start": 0.001, "stop": 0.003, "num": 3}}, hand)
    assert spec.names == ("rigid.0.box.center.1", "rigid.0.box.angle", "soft.0.capsule.radius")
    assert spec.units == ("m", "rad", "m") and spec.values[2] == (0.001, 0.002, 0.003)
    with pytest.raises(ParamError) as e:
        parse_sweep({"rigid": [0.0]}, hand)                    # a list, not a number
    assert e.value.key == "sweep.rigid" and "rigid.0.box.half_size.1" in e.value.allowed
    with pytest.raises(ParamError) as e:                       # the class knows no lists: pose offsets only
        parse_sweep({"rigid.0.box.center.1": [0.0]}, type(hand))
    assert e.value.allowed.endswith("allowed: pose_x, pose_y, pose_theta")


def test_controls_include_the_nearest_escape_when_the_sweep_has_one():
    """Next to the grasp band come cage_only points; the controls still hold the nearest not_caged."""
    import xarray as xr
    from cagejax.caging import VERDICTS
    from cagejax.candidates import pick
    names = ["interference", "grasp", "grasp", "grasp", "cage_only", "cage_only", "cage_only", "cage_only",
             "not_caged", "not_caged"]
    n = len(names)
    nan = np.full(n, np.nan)
    ds = xr.Dataset({"verdict": ("width", [VERDICTS.index(v) for v in names]), "escape_clearance": ("width", nan),
                     "deformation_depth": ("width", nan), "pose_tolerance_translation": ("width", nan),
                     "pose_tolerance_rotation": ("width", nan)}, coords={"width": np.arange(n) * 1.0})
    ctrl = [r for r in pick(ds, k=2, controls=3) if r["role"] == "negative_control"]
    assert [(r["width"], r["verdict"]) for r in ctrl] == [(4.0, "cage_only"), (5.0, "cage_only"), (8.0, "not_caged")]
    ds["verdict"][8:] = VERDICTS.index("cage_only")        # no escape in the sweep: the three nearest
    ctrl = [r for r in pick(ds, k=2, controls=3) if r["role"] == "negative_control"]
    assert [r["width"] for r in ctrl] == [4.0, 5.0, 6.0]


def test_a_store_whose_creation_was_interrupted_is_created_afresh(tmp_path):
    """Killed after the empty arrays but before store.json: the directory holds nothing computed, so
    the same sweep starts afresh there; anything else in a directory without store.json is refused."""
    from cagejax.config import load_scene
    from cagejax.sweeps import parse_sweep
    path = config(tmp_path, {"width": [0.044, 0.047]})
    scene = load_scene(path)
    spec = parse_sweep({"width": [0.044, 0.047]}, scene.hand)
    data = yaml.safe_load(open(path))
    out = tmp_path / "run"
    SweepStore.open(str(out), data, spec, 8)
    os.remove(out / "store.json")                          # as if killed right before it was written
    store = SweepStore.open(str(out), data, spec, 8)
    assert (out / "store.json").exists() and store.finished() == set()
    os.remove(out / "store.json")
    (out / "notes.txt").write_text("mine")                 # not ours: never removed
    with pytest.raises(StoreError, match="not a cagejax results directory"):
        SweepStore.open(str(out), data, spec, 8)
    assert (out / "notes.txt").exists()
