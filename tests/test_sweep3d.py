"""Sweeps of 3D scenes through the same store and commands as 2D: a sphere in the four-finger U gripper
over ``width`` and in the three-finger hand over ``theta1`` x ``theta2``. Every stored point is the
certified ``check3d`` of that point; the store has the swept dims in config order with their units
(joint angles in rad, as the hand takes them), resumes after an interruption, and ``cagejax run``
writes the store, the map, the 3D picture and the report, saying what it did not do. Bad 3D sweep
input is one line and exit 2. Coarse grids (32³ targets) keep it to a few seconds a point."""

import json
import math

import numpy as np
import pytest
import yaml

import cagejax
from cagejax import candidates, cli
from cagejax.caging import VERDICTS
from cagejax.caging3d import check3d
from cagejax.config import load_sweep
from cagejax.sweeps import BOUND_FIELDS, FIELDS, NOT_COMPUTED, encode, point_scene

# a generous time cap: the stored points are compared with checks of the same points run apart, and a
# loaded machine (the 60 s default hit in a sweep's concurrent points) would make one of them `unknown`
GRID = {"resolution": [32, 32, 32], "max_seconds": 600}
U_HAND = {"type": "u_gripper", "params": {"fingers": 4, "width": 0.061, "finger_length": 0.06, "u_span": 0.04,
                                          "prong_length": 0.025, "link_radius": 0.004, "soft_radius": 0.007,
                                          "side_offset": 0.0305}}
# the ball of configs/fig15 (25 mm radius, 32 mm below the palm): interference, grasp, slips out
U_WIDTHS = [0.056, 0.066, 0.1]


def u_config(tmp_path, sweep=None, name="u3d"):
    data = {"name": name, "object": {"shape": "sphere", "params": {"radius": 0.025},
                                     "pose": {"pos": [0.0, 0.0, -0.032], "quat": [1.0, 0.0, 0.0, 0.0]}},
            "hand": U_HAND, "grid": GRID, "sweep": sweep or {"width": U_WIDTHS}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def finger_config(tmp_path, sweep=None, name="f3d"):
    """A 54 mm ball resting 3 mm above the palm of the three-finger hand, 3 mm from the rigid first
    links and inside their foam: straight fingers let it out upwards, curled tips close over it."""
    data = {"name": name, "object": {"shape": "sphere", "params": {"radius": 0.027}, "pose": {"pos": [0.0, 0.0, 0.03]}},
            "hand": {"type": "finger_hand", "params": {"fingers": 3, "theta1": 0.0, "theta2": 0.0}},
            "grid": GRID, "sweep": sweep or {"theta1": [0.0, 0.5], "theta2": [0.0, 0.8]}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def _same(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def test_width_sweep_stores_check3d_of_every_point_and_resumes(tmp_path, monkeypatch, capsys):
    """The store's dims, coordinates and units; every field equals ``encode(check3d(point))``; a sweep
    interrupted after its first chunk resumes computing only the rest, to the same arrays."""
    import importlib
    from cagejax import store
    sweep_mod = importlib.import_module("cagejax.sweeps")
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = u_config(tmp_path)
    out = tmp_path / "run"
    writes = []
    real_write = store.SweepStore.write_chunk

    def interrupted(self, index, rows):
        if writes:
            raise KeyboardInterrupt              # Ctrl-C before the second chunk is stored
        writes.append(index)
        real_write(self, index, rows)

    monkeypatch.setattr(store.SweepStore, "write_chunk", interrupted)
    assert cli.main(["sweep", path, "--out", str(out), "--quiet", "--chunk", "2"]) == 130
    monkeypatch.setattr(store.SweepStore, "write_chunk", real_write)
    ds = cagejax.load(str(out))
    assert (ds["verdict"].values == NOT_COMPUTED).sum() == 1           # the second chunk: one point
    computed = []
    real_run = sweep_mod.run_chunk
    monkeypatch.setattr(sweep_mod, "run_chunk", lambda s, c, e: computed.append(len(s)) or real_run(s, c, e))
    capsys.readouterr()
    assert cli.main(["sweep", path, "--out", str(out), "--quiet"]) == 0   # the stored chunk size is kept
    assert computed == [1]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed_chunks"] == 1 and summary["points"] == 3 and summary["dimension"] == 3
    assert (out / "feasible_region.png").exists() and (out / "candidates.csv").exists()

    ds = cagejax.load(str(out))
    assert ds["verdict"].dims == ("width",) and ds.attrs["dimension"] == 3
    assert np.allclose(ds["width"].values, U_WIDTHS) and ds["width"].attrs["units"] == "m"
    assert ds["capture_measure"].attrs["units"] == "m3" and ds["escape_clearance_lo"].attrs["units"] == "m"
    scene, spec, _ = load_sweep(path)
    for i, w in enumerate(U_WIDTHS):
        want = encode(check3d(point_scene(scene, {"width": w})))
        for f in FIELDS:
            assert _same(ds[f].values[i], want[f]), (w, f, ds[f].values[i], want[f])
    verdicts = [VERDICTS[c] for c in ds["verdict"].values]
    assert verdicts == ["interference", "grasp", "not_caged"]
    # the certified intervals are stored and contain the measures where both exist
    lo, hi, esc = (ds[f].values for f in ("escape_clearance_lo", "escape_clearance_hi", "escape_clearance"))
    ok = np.isfinite(esc)
    assert ok.sum() == 2 and np.all(lo[ok] <= esc[ok]) and np.all(esc[ok] <= hi[ok])
    assert hi[1] < 0 < lo[2]                      # caged at 66 mm, certainly escapes at 100 mm


def test_run_on_a_finger_hand_theta_sweep_writes_store_map_report(tmp_path, monkeypatch, capsys):
    """`cagejax run` on a 3D theta1 x theta2 config: the store (dims in config order, rad), the verdict
    map in degrees with the candidates marked, the 3D picture of the best candidate, summary.json, the
    physics verification of the candidates (classic MuJoCo) and a report that says refinement (2D
    only) was not run."""
    import matplotlib
    matplotlib.use("Agg")
    from cagejax.plot import sweep_map
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = finger_config(tmp_path)
    data = yaml.safe_load(open(path))      # short simulations: this checks the files and tables, not outcomes
    data["verify"] = {"drop_time": 0.2, "push_time": 0.2, "shake_time": 0.4, "recovery_time": 0.1}
    with open(path, "w") as f:
        yaml.safe_dump(data, f, sort_keys=False)
    out = tmp_path / "run"
    assert cli.main(["run", path, "--out", str(out), "--quiet", "--backend", "mujoco"]) == 0
    printed = capsys.readouterr().out
    for f in ("results.zarr", "summary.json", "candidates.csv", "feasible_region.png", "best_candidate.png",
              "report.md", "verification.csv", "verification.png"):
        assert (out / f).exists(), f
    ds = cagejax.load(str(out))
    assert ds["verdict"].dims == ("theta1", "theta2")
    assert ds["theta1"].attrs["units"] == "rad" and np.allclose(ds["theta2"].values, [0.0, 0.8])
    scene, spec, _ = load_sweep(path)
    for i, t1 in enumerate([0.0, 0.5]):
        for j, t2 in enumerate([0.0, 0.8]):
            want = check3d(point_scene(scene, {"theta1": t1, "theta2": t2})).verdict
            assert VERDICTS[int(ds["verdict"].values[i, j])] == want
    assert VERDICTS[int(ds["verdict"].values[0, 0])] == "not_caged"      # straight fingers: out upwards
    summary = json.loads((out / "summary.json").read_text())
    assert summary["units"] == {"theta1": "rad", "theta2": "rad"} and summary["candidates"]
    assert any("Refinement: not run" in n for n in summary["notes"])
    report = (out / "report.md").read_text()
    assert "(feasible_region.png)" in report and "(best_candidate.png)" in report
    assert "## Not done in this run" in report and "theta1 (rad; drawn in degrees)" in report
    assert "°" in printed                                                  # the best point in degrees
    assert "## Physics verification" in report and "(verification.png)" in report
    conf = summary["verification"]["confusion"]
    assert conf["candidates"] == len(candidates.read(str(out / "candidates.csv")))
    rows = candidates.read(str(out / "candidates.csv"))
    ax = sweep_map(ds, rows=rows)
    assert ax.get_xlabel() == "theta1 (°)" and ax.get_ylabel() == "theta2 (°)"
    stars = [ln for ln in ax.get_lines() if ln.get_marker() == "*"]
    assert stars and np.allclose(sorted(stars[0].get_xdata()),
                                 sorted(math.degrees(r["theta1"]) for r in rows if r["role"] == "candidate"))
    assert ax.get_xlim()[1] > 25                                           # 0.5 rad drawn as 28.6°


@pytest.mark.parametrize("case", ["unknown_name", "out_of_range", "pose_outside", "refine_key", "theta_on_u"])
def test_bad_3d_sweep_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    if case == "unknown_name":
        path, key, allowed = finger_config(tmp_path, {"theta3": [0.1]}), "sweep.theta3", "allowed: theta1, theta2"
    elif case == "out_of_range":
        path, key, allowed = finger_config(tmp_path, {"theta1": [0.0, 4.0]}), "hand.params.theta1", "[-pi/2, pi]"
    elif case == "pose_outside":
        path, key, allowed = u_config(tmp_path, {"pose_z": [0.0, 1.0]}), "object.pose.pos", "box of translations"
    elif case == "theta_on_u":
        path, key, allowed = u_config(tmp_path, {"theta1": [0.1]}), "sweep.theta1", "allowed: width"
    else:
        data = yaml.safe_load(open(u_config(tmp_path)))
        data["refine"] = {"steps": 3}
        (tmp_path / "r.yaml").write_text(yaml.safe_dump(data))
        path, key, allowed = str(tmp_path / "r.yaml"), "refine", "2D scenes only"
    for command in ("sweep", "run"):
        assert cli.main([command, path, "--out", str(tmp_path / "out"), "--quiet"]) == 2
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert captured.out == "" and len(lines) == 1, captured
        assert path in lines[0] and key in lines[0] and allowed in lines[0], lines[0]
    if case == "out_of_range":
        assert "4.0" in lines[0]
    assert not (tmp_path / "out").exists()


def test_encode_stores_certified_bounds_open_ends_and_absent_fields():
    """``[lo, hi]`` intervals become NAME_lo / NAME_hi (an open end None -> ±inf); a result without
    intervals or pose tolerances (a 2D dense check, a 3D check) stores NaN there."""
    from types import SimpleNamespace
    base = dict(verdict="grasp", grasp=True, caged=True, soft_deformation=True, interference=False,
                escape_clearance=-0.002, capture_measure=1e-7, deformation_depth=0.001, stats={"cells_evaluated": 7})
    row = encode(SimpleNamespace(**base, escape_clearance_bounds=[None, -0.001],
                                 deformation_depth_bounds=[0.0005, 0.002], interference_clearance_bounds=[0.001, 0.0012]))
    assert row["escape_clearance_lo"] == -math.inf and row["escape_clearance_hi"] == -0.001
    assert row["deformation_depth_lo"] == 0.0005 and row["interference_clearance_hi"] == 0.0012
    assert math.isnan(row["pose_tolerance_translation"]) and row["verdict"] == VERDICTS.index("grasp")
    plain = encode(SimpleNamespace(**base, pose_tolerance_translation=0.001, pose_tolerance_rotation=0.1,
                                   pose_tolerance_ball=0.001))
    assert all(math.isnan(plain[f]) for f in BOUND_FIELDS) and plain["pose_tolerance_rotation"] == 0.1
    assert set(row) == set(plain) == set(FIELDS)
