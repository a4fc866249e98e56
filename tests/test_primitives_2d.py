"""The 2D ``primitives`` hand end to end, as a user drives it from a config: ``cagejax check``,
``cagejax sweep`` over a dotted path (the results store and ``cagejax.load``), bad dotted paths, and
the MuJoCo model ``cagejax verify`` builds. (Geometry, validation and a gripper copy checking alike:
tests/test_hands3d.py.)

The fixture is a pocket of boxes around a disc of radius ``R`` (docs/oracles.md, section B, with
lips in place of the gripper's tips): walls with inner faces at ``x = ±W/2``, a floor, a lip centred
on each wall's inner face (so its half width is its reach into the pocket), soft pads ``P`` thick
on the walls. The disc passes between the lips iff their gap ``W − reach_left − reach_right`` is at
least ``2R``; it cannot fit between the pads (``W − 2P < 2R``), so a caged point is a grasp."""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml

import cagejax
from cagejax import cli
from cagejax.caging import VERDICTS
from cagejax.config import load_scene

R, W, P = 0.02, 0.05, 0.007           # disc radius, pocket width, pad thickness (m)
H, LIP = 0.046, 0.003                 # pocket height up to the lips, lip half height (m)
RIGHT_REACH = 0.001
THRESHOLD = W - RIGHT_REACH - 2 * R   # left lip reach at which the gap equals the disc's diameter: 9 mm
SWEPT = "rigid.3.box.half_size.0"     # the left lip's half width = its reach
GRID = {"resolution": [48, 48, 8], "max_refinements": 1}


def fixture(left_reach: float = 0.014) -> dict:
    wall = 0.005
    return {
        "rigid": [
            {"box": {"center": [0.0, -0.005], "half_size": [W / 2 + 2 * wall, 0.005]}},
            {"box": {"center": [-W / 2 - wall, (H + 2 * LIP) / 2], "half_size": [wall, (H + 2 * LIP) / 2]}},
            {"box": {"center": [W / 2 + wall, (H + 2 * LIP) / 2], "half_size": [wall, (H + 2 * LIP) / 2]}},
            {"box": {"center": [-W / 2, H + LIP], "half_size": [left_reach, LIP]}},
            {"box": {"center": [W / 2, H + LIP], "half_size": [RIGHT_REACH, LIP]}},
        ],
        "soft": [   # pads running back into the walls, free faces at x = ±(W/2 − P)
            {"box": {"center": [-W / 2 - wall / 2 + P / 2, H / 2], "half_size": [(wall + P) / 2, H / 2]}},
            {"box": {"center": [W / 2 + wall / 2 - P / 2, H / 2], "half_size": [(wall + P) / 2, H / 2]}},
        ],
    }


def write_config(tmp_path, sweep=None, **hand) -> str:
    data = {"name": "pocket", "expect": "grasp",
            "object": {"shape": "disc", "params": {"radius": R}, "pose": [0.0, H / 2, 0.0]},
            "hand": {"type": "primitives", "params": fixture(**hand)}, "grid": GRID}
    if sweep is not None:
        data["sweep"] = sweep
    path = tmp_path / "pocket.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def test_check_from_a_config(tmp_path, capsys):
    path = write_config(tmp_path)
    assert cli.main(["check", path, "--json"]) == 0
    import json
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "grasp"
    assert load_scene(path).hand.name == "primitives"


def test_sweep_over_a_dotted_path_crosses_the_closed_form_threshold(tmp_path, monkeypatch, capsys):
    """The left lip's reach swept 5 mm either side of the threshold: the store has one dim named by
    the dotted path, in metres; the verdict is not_caged below the threshold and grasp above, and the
    escape clearance changes sign with it."""
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    reaches = [round(THRESHOLD - 0.005, 6), round(THRESHOLD + 0.005, 6)]
    path = write_config(tmp_path, sweep={SWEPT: reaches})
    out = tmp_path / "run"
    assert cli.main(["sweep", path, "--out", str(out), "--quiet"]) == 0
    assert "2 points" in capsys.readouterr().out
    ds = cagejax.load(str(out))
    assert ds["verdict"].dims == (SWEPT,)
    assert np.allclose(ds[SWEPT].values, reaches) and ds[SWEPT].attrs["units"] == "m"
    verdicts = [VERDICTS[int(c)] for c in ds["verdict"].values]
    assert verdicts == ["not_caged", "grasp"]
    clearance = ds["escape_clearance"].values
    assert clearance[0] > 0 > clearance[1]
    import xarray as xr                 # plain xarray reads the same dim and coordinate
    plain = xr.open_zarr(os.path.join(out, "results.zarr"), consolidated=True, chunks=None)
    assert list(plain["verdict"].dims) == [SWEPT] and plain[SWEPT].values.tolist() == reaches


def test_dotted_overrides_and_sweep_keys_from_the_command_line(tmp_path, monkeypatch, capsys):
    """``--set`` reaches into the lists (``hand.params.rigid.3.box.half_size.0``) and sets a dotted
    sweep name (``sweep.rigid.3.box.half_size.0``)."""
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = write_config(tmp_path)
    scene = load_scene(path, [f"hand.params.{SWEPT}=0.0005"])
    assert scene.hand.value(SWEPT) == 0.0005
    assert cagejax.check(scene).verdict == "not_caged"
    out = tmp_path / "run"
    assert cli.main(["sweep", path, "--set", f"sweep.{SWEPT}=[0.014]", "--out", str(out), "--quiet"]) == 0
    assert cagejax.load(str(out))["verdict"].dims == (SWEPT,)


@pytest.mark.parametrize("key, says", [
    ("rigid.9.box.center.0", "a dotted path names one number"),          # no such entry
    ("rigid.3.disc.radius", "a dotted path names one number"),           # entry 3 is a box
    ("rigid.3.box", "a dotted path names one number"),                   # a mapping, not a number
    ("rigid.3.box.center.2", "a dotted path names one number"),          # a 2D centre has 2 components
    (f"hand.params.{SWEPT}", f"without the hand.params. prefix ({SWEPT})"),
    ("width", "cannot be swept"),                                        # another family's parameter
])
def test_a_bad_dotted_sweep_path_is_one_line_naming_the_key_and_the_allowed_paths(tmp_path, capsys, key, says):
    path = write_config(tmp_path, sweep={key: [0.001]})
    assert cli.main(["sweep", path, "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("cagejax: error:")
    assert f"sweep.{key}" in err and says in err
    allowed = err.split("allowed: ", 1)[1].split(", ")
    assert SWEPT in allowed and "soft.1.box.half_size.1" in allowed and "pose_x" in allowed
    assert len(allowed) == 7 * 4 + 3                     # 7 boxes of 4 numbers, 3 pose offsets
    assert not (tmp_path / "run").exists()


def test_a_swept_value_the_hand_refuses_names_the_point(tmp_path, capsys):
    path = write_config(tmp_path, sweep={SWEPT: [0.002, -0.001]})
    assert cli.main(["sweep", path, "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{SWEPT}=-0.001" in err and "hand.params.rigid.3.box.half_size" in err


def test_mujoco_model_of_a_fixed_primitives_hand():
    """The MJCF places every part of the SDF hand (rigid and soft, capsules as a box and two discs)
    on one anchor that does not open; the soft thickness is measured on the geometry (the pads'
    free faces lie P from the walls)."""
    pytest.importorskip("mujoco")
    import mujoco
    from cagejax.hands.primitives import Primitives
    from cagejax.sim.model import build_model
    params = fixture()
    params["soft"].append({"capsule": {"from": [0.0, 0.1], "to": [0.01, 0.1], "radius": 0.002}})  # free, 4 mm
    params["soft"].append({"disc": {"center": [-W / 2 - 0.0025, H / 2], "radius": 0.001}})        # inside a wall
    hand = Primitives.from_params(params)
    np.testing.assert_allclose(hand.soft_part_thicknesses(), [P, P, 0.004, 0.004, 0.004, 0.0], atol=2e-6)
    layout = hand.mujoco_layout(1.5)
    assert layout["fingers"] == [] and layout["soft_thickness"] == pytest.approx(P, abs=2e-6)
    (anchor,) = layout["anchors"]
    assert anchor["open"] == (0.0, 0.0) and anchor["pos"] == (0.0, 0.0)
    rigid = [p[:-1] for p in anchor["parts"] if not p[-1]]
    soft = [p[:-1] for p in anchor["parts"] if p[-1]]
    np.testing.assert_allclose(rigid, np.asarray(hand.rigid_parts().boxes), atol=1e-8)
    parts = hand.soft_parts()
    expected = [tuple(b) for b in np.asarray(parts.boxes)] + [tuple(d) for d in np.asarray(parts.discs)[:2]]
    assert len(soft) == len(expected)                    # the buried disc is left out
    for got, want in zip(soft, expected):
        np.testing.assert_allclose(got, want, atol=1e-8)
    scene = load_scene_from(params)
    xml, info = build_model(scene)
    model = mujoco.MjModel.from_xml_string(xml)
    assert info["anchor_bodies"] == ["base"] and len(info["soft_geoms"]) == len(soft)
    assert len(info["hand_geoms"]) == len(rigid) + len(soft)
    assert info["soft_thickness"] == pytest.approx(P, abs=2e-6)
    box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, info["hand_geoms"][3])      # the left lip
    np.testing.assert_allclose(model.geom_size[box][:2], [0.014, LIP], rtol=1e-6)
    np.testing.assert_allclose(model.geom_pos[box][:2], [-W / 2, H + LIP], rtol=1e-6)


def load_scene_from(params):
    from cagejax.config import scene_from_dict
    return scene_from_dict({"object": {"shape": "disc", "params": {"radius": R}, "pose": [0.0, H / 2, 0.0]},
                            "hand": {"type": "primitives", "params": params}, "grid": GRID})


def test_verify_runs_on_a_primitives_sweep(tmp_path, monkeypatch, capsys):
    """``cagejax verify`` builds and simulates the fixed hand: the grasp (pressed sideways into a pad)
    is held, and every environment has an outcome."""
    pytest.importorskip("mujoco")
    import csv
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "cache"))
    path = write_config(tmp_path, sweep={SWEPT: [round(THRESHOLD - 0.005, 6), 0.014]})
    data = yaml.safe_load(open(path))
    data["verify"] = {"tests": ["drop"], "directions": 2}       # gravity along +x and -x: into the pads
    open(path, "w").write(yaml.safe_dump(data, sort_keys=False))
    out = str(tmp_path / "run")
    assert cli.main(["sweep", path, "--out", out, "--quiet"]) == 0
    assert cli.main(["verify", out, "--backend", "mujoco", "--quiet"]) == 0
    rows = list(csv.DictReader(open(os.path.join(out, "verification.csv"))))
    grasp = [r for r in rows if r["verdict"] == "grasp"]
    assert len(grasp) == 2 and all(r[SWEPT] == "0.014" and r["status"] == "held" for r in grasp)
    assert {r["status"] for r in rows} <= {"held", "squeezed", "displaced", "escaped", "unstable"}
