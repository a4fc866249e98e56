"""Certified 3D checks of a sphere (C-space = translations) through the user path (the other shapes,
with rotation cells: tests/test_caging3d_rotations.py): closed forms of
docs/oracles.md (the sphere in a shell with a hole; the birdcage, whose answer is the disc-robot closed
form), invariances, the CLI's JSON and the one-line errors of bad 3D input."""

from __future__ import annotations

import json
import math
import numpy as np
import pytest
import yaml

import cagejax
from cagejax.cli import main
from cagejax.config import ConfigError, scene_from_dict


def _box(center, half):
    return {"box": {"center": [float(v) for v in center], "half_size": [float(v) for v in half]}}


def shell_config(a, s=0.0, A=0.03, w=0.004, R=0.012, shift=(0.0, 0.0, 0.0), swap_xy=False, quat=None):
    """A closed cubic shell of rigid plates (inner half-size A, wall w) with a square hole of side a in
    the wall x = +A..A+w, optionally lined inside with soft plates s thick, and a sphere of radius R at
    its centre; everything translated by ``shift`` (and with x and y exchanged, a rotation of hand and
    object together up to a reflection, with ``swap_xy``)."""
    c, o, h = A + w / 2, A + w, a / 2
    rigid = [_box((-c, 0, 0), (w / 2, o, o)), _box((0, c, 0), (A, w / 2, o)), _box((0, -c, 0), (A, w / 2, o)),
             _box((0, 0, c), (A, A, w / 2)), _box((0, 0, -c), (A, A, w / 2)),
             _box((c, (h + A) / 2, 0), (w / 2, (A - h) / 2, A)), _box((c, -(h + A) / 2, 0), (w / 2, (A - h) / 2, A)),
             _box((c, 0, (h + A) / 2), (w / 2, h, (A - h) / 2)), _box((c, 0, -(h + A) / 2), (w / 2, h, (A - h) / 2))]
    soft = []
    if s:
        m = A - s / 2
        soft = [_box((-m, 0, 0), (s / 2, A, A)), _box((m, 0, 0), (s / 2, A, A)), _box((0, m, 0), (A, s / 2, A)),
                _box((0, -m, 0), (A, s / 2, A)), _box((0, 0, m), (A, A, s / 2)), _box((0, 0, -m), (A, A, s / 2))]

    def place(entry):
        b = entry["box"]
        ctr, half = list(b["center"]), list(b["half_size"])
        if swap_xy:
            ctr[0], ctr[1], half[0], half[1] = ctr[1], ctr[0], half[1], half[0]
        return _box(np.add(ctr, shift), half)

    pose = {"pos": [float(v) for v in shift]}
    if quat is not None:
        pose["quat"] = quat
    return {"object": {"shape": "sphere", "params": {"radius": R}, "pose": pose},
            "hand": {"type": "primitives", "params": {"rigid": [place(e) for e in rigid],
                                                      "soft": [place(e) for e in soft]}},
            "grid": {"resolution": [64, 64, 64]}}


def birdcage_config(rho, n=3, r=0.10, s=0.02, R=0.05, gap=0.01):
    """n vertical rigid capsules (radius r, soft sleeves s) on a circle of radius rho, between two rigid
    plates 2(R + gap) apart covering the circle; a sphere of radius R on the axis."""
    z = R + gap
    cover = rho + r + s + 0.02
    rigid = [_box((0, 0, z + 0.005), (cover, cover, 0.005)), _box((0, 0, -z - 0.005), (cover, cover, 0.005))]
    soft = []
    for i in range(n):
        phi = math.pi / 2 + 2 * math.pi * i / n
        x, y = rho * math.cos(phi), rho * math.sin(phi)
        rigid.append({"capsule": {"from": [x, y, -z], "to": [x, y, z], "radius": r}})
        soft.append({"capsule": {"from": [x, y, -z], "to": [x, y, z], "radius": r + s}})
    return {"object": {"shape": "sphere", "params": {"radius": R}, "pose": {"pos": [0.0, 0.0, 0.0]}},
            "hand": {"type": "primitives", "params": {"rigid": rigid, "soft": soft}},
            "grid": {"resolution": [64, 64, 32]}}


def run(cfg):
    return cagejax.check(scene_from_dict(cfg))


@pytest.mark.parametrize("a, s, verdict", [(0.022, 0.0, "cage_only"), (0.026, 0.0, "not_caged"),
                                           (0.022, 0.02, "grasp"), (0.026, 0.02, "not_caged")])
def test_sphere_in_shell_with_hole(a, s, verdict):
    res = run(shell_config(a, s))
    assert res.verdict == verdict
    assert res.interference is False
    lo, hi = res.escape_clearance_bounds
    # closed form: the escape clearance is a/2 − R (the sphere's centre through the hole's centre)
    assert lo <= a / 2 - 0.012 + 1e-6 and a / 2 - 0.012 - 1e-6 <= hi
    if verdict == "not_caged":
        w = res.witness
        assert w is not None and np.allclose(w[0], 0.0, atol=0.01) and w[-1][0] > 0.03 + 0.004 + 0.012
        assert res.capture_measure is None
    else:
        # the centre's free region: the cube |x|, |y|, |z| < A − R, plus a little room in the hole
        assert 0.036 ** 3 < res.capture_measure < 1.25 * 0.036 ** 3
    if s:
        d_lo, d_hi = res.deformation_depth_bounds
        if verdict == "grasp":
            t = 0.012 - (0.03 - 0.02)
            assert 0 < d_lo <= t + 1e-6 and t - 1e-6 <= d_hi
            assert res.grasp is True


@pytest.mark.parametrize("rho, verdict", [(0.14, "interference"), (0.16, "grasp"), (0.1716, "cage_only"),
                                          (0.18, "not_caged")])
def test_birdcage_matches_disc_robot_closed_form(rho, verdict):
    # the disc-robot closed form, n = 3: interference iff rho − r < R (rho < 0.15); soft iff rho − (r + s) < R
    # (rho < 0.17); caged iff the gap 2 rho sin(pi/3) − 2r < 2R (rho < 0.1732)
    res = run(birdcage_config(rho))
    assert res.verdict == verdict, res.to_json()


@pytest.mark.parametrize("make, truth", [(lambda: shell_config(0.0238), "cage_only"),
                                         (lambda: shell_config(0.0242), "not_caged"),
                                         (lambda: birdcage_config(0.1698), "grasp"),
                                         (lambda: birdcage_config(0.1702), "cage_only"),
                                         (lambda: birdcage_config(0.1728), "cage_only"),
                                         (lambda: birdcage_config(0.1736), "not_caged")])
def test_near_thresholds_never_wrong(make, truth):
    # 0.2 mm (shell) / 0.2-0.4 mm (birdcage) from a threshold, with a small cell cap: the answer is the
    # truth or unknown (naming the open condition), never another certain verdict
    cfg = make()
    cfg["grid"]["max_cells"] = 40000
    res = run(cfg)
    assert res.verdict in (truth, "unknown"), res.to_json()
    if res.verdict == "unknown":
        assert res.undecided and res.stats.get("stopped")


def test_moving_hand_and_object_together_changes_no_verdict():
    base = run(shell_config(0.022, 0.02))
    for kw in ({"shift": (0.013, -0.021, 0.007)}, {"swap_xy": True}):
        moved = run(shell_config(0.022, 0.02, **kw))
        assert moved.verdict == base.verdict == "grasp"
        assert moved.capture_measure == pytest.approx(base.capture_measure, rel=0.1)
    out = run(shell_config(0.026, swap_xy=True, shift=(0.0, 0.01, 0.0)))
    assert out.verdict == "not_caged"
    assert out.witness[-1][1] > 0.01 + 0.03          # it leaves through the hole, now in the wall y = +A..A+w
    cfg = shell_config(0.022, 0.02)
    cfg["hand"]["pose"] = {"pos": [1.0, -2.0, 0.5], "quat": [0.5, 0.5, 0.5, 0.5]}
    placed = run(cfg)
    assert placed.verdict == "grasp" and placed.escape_clearance == base.escape_clearance


def test_orientation_and_q_vs_minus_q():
    q = [0.8, 0.0, 0.6, 0.0]
    a = run(shell_config(0.022, 0.02, quat=q))
    b = run(shell_config(0.022, 0.02, quat=[-v for v in q]))
    c = run(shell_config(0.022, 0.02))
    assert a.verdict == b.verdict == c.verdict == "grasp"
    assert a.escape_clearance == b.escape_clearance == c.escape_clearance
    assert a.deformation_depth_bounds == b.deformation_depth_bounds == c.deformation_depth_bounds


def test_cli_check_json(tmp_path, capsys):
    path = tmp_path / "sphere_in_shell.yaml"
    cfg = shell_config(0.022, 0.02)
    cfg["expect"] = "grasp"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["check", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["verdict"] == "grasp" and d["grasp"] is True and d["caged"] is True
    assert d["soft_deformation"] is True and d["interference"] is False
    assert d["escape_clearance_bounds"][1] < 0 and d["deformation_depth_bounds"][0] > 0
    assert d["capture_measure_unit"] == "m^3" and d["capture_measure"] > 0
    assert d["cells_evaluated"] > 0 and d["sdf_evaluations"] > 0 and d["resolution"] == [64, 64, 64]
    assert "total_s" in d["timings"]


def _error(cfg):
    with pytest.raises(ConfigError) as e:
        scene_from_dict(cfg, source="c.yaml")
    return e.value


@pytest.mark.parametrize("quat", [[0, 0, 0, 0], [1, 0, 0, float("nan")], [2, 0, 0, 0], [1, 0, 0]])
def test_bad_quaternion(quat):
    err = _error(shell_config(0.022, quat=quat))
    assert err.key == "object.pose.quat" and "\n" not in str(err)


def test_bad_hand_pose_quaternion():
    cfg = shell_config(0.022)
    cfg["hand"]["pose"] = {"pos": [0, 0, 0], "quat": [0, 0, 0, 0]}
    assert _error(cfg).key == "hand.pose.quat"
    cfg["hand"]["pose"] = [0, 0, 0]
    assert _error(cfg).key == "hand.pose"


def test_pose_outside_the_box_and_bad_grid():
    cfg = shell_config(0.022)
    cfg["object"]["pose"]["pos"] = [1.0, 0.0, 0.0]
    assert _error(cfg).key == "object.pose.pos"
    cfg = shell_config(0.022)
    cfg["grid"] = {"resolution": [64, 64, 30]}
    assert _error(cfg).key == "grid.resolution"
    cfg["grid"] = {"tolerance": 0}
    assert _error(cfg).key == "grid.tolerance"
    cfg["grid"] = {"sample_spacing": -0.001}
    assert _error(cfg).key == "grid.sample_spacing"
    cfg["grid"] = {"wall_zone": 0}
    assert _error(cfg).key == "grid.wall_zone"
    cfg["grid"] = {"extra_levels": 2}        # not a config key
    assert _error(cfg).key == "grid.extra_levels"


def test_api_refuses_a_shape_of_unknown_symmetry():
    from cagejax.caging3d import Scene3D, UnsupportedShape
    from cagejax.shapes3d import SHAPES_3D
    scene = scene_from_dict(shell_config(0.022))
    cube = scene.replace(shape=SHAPES_3D["cuboid"].from_params({"size": [0.02, 0.02, 0.02]}))
    assert isinstance(cube, Scene3D)

    class Odd(type(cube.shape)):
        def symmetry(self):
            return "some"
    odd = cube.replace(shape=Odd(cube.shape.half_size))
    with pytest.raises(UnsupportedShape, match="symmetry"):
        cagejax.check(odd)


def test_unit_within_tolerance_is_normalised():
    scene = scene_from_dict(shell_config(0.022, quat=[1.0005, 0, 0, 0]))
    assert scene.pose[3:] == (1.0, 0.0, 0.0, 0.0)


def test_hand_and_object_dimensions_must_agree():
    cfg = shell_config(0.022)
    cfg["hand"] = {"type": "parallel_gripper", "params": {}}
    err = _error(cfg)
    assert err.key == "hand.type" and "2D hand" in str(err)
    cfg = {"object": {"shape": "disc", "params": {"radius": 0.01}, "pose": [0, 0, 0]},
           "hand": {"type": "u_gripper", "params": {}}}
    err = _error(cfg)
    assert err.key == "hand.type" and "3D hand" in str(err)


@pytest.mark.parametrize("shape, params", [("cuboid", {"size": [0.02, 0.02, 0.02]}),
                                           ("torus", {"major_radius": 0.012, "minor_radius": 0.004})])
def test_every_3d_shape_is_accepted(shape, params):
    cfg = shell_config(0.022)
    cfg["object"].update(shape=shape, params=params)
    assert scene_from_dict(cfg).shape.name == shape
    cfg["object"].update(shape="pyramid")
    assert _error(cfg).key == "object.shape"


def test_cli_errors_exit_2(tmp_path, capsys):
    for name, mutate in (("zero_quat", lambda c: c["object"]["pose"].update(quat=[0, 0, 0, 0])),
                         ("pyramid", lambda c: c["object"].update(shape="pyramid", params={}))):
        cfg = shell_config(0.022)
        mutate(cfg)
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(cfg))
        assert main(["check", str(path), "--json"]) == 2
        out = capsys.readouterr()
        lines = out.err.strip().splitlines()
        assert out.out == "" and len(lines) == 1, out
        assert ("object.pose.quat" if name == "zero_quat" else "object.shape") in lines[0]


def test_sweep_key_validated_and_the_check_certified(tmp_path, capsys):
    path = tmp_path / "sphere_u.yaml"
    data = {"object": {"shape": "sphere", "params": {"radius": 0.025}, "pose": {"pos": [0, 0, -0.032]}},
            "hand": {"type": "u_gripper", "params": {"fingers": 4, "width": 0.061, "finger_length": 0.06,
                                                     "prong_length": 0.025, "side_offset": 0.0305}},
            "sweep": {"widht": [0.06, 0.07]}}
    err = _error(data)
    assert err.key == "sweep.widht"
    data["sweep"] = {"width": [0.06, 0.07]}
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert main(["check", str(path), "--json", "--set", "hand.params.width=0.1"]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"] == "not_caged"
    assert d["verdict"] == "grasp"
    # the depth interval is certified on both sides: q_obj bounds max c' from below
    lo, hi = d["deformation_depth_bounds"]
    t = 0.032 - 0.0305
    assert 0 < lo <= t + 1e-6 and t - 1e-6 <= hi


def test_wall_zone_holds_the_nominal_cage_and_stays_near_it():
    """``_wall_zone`` on the caged shell's root cells: every cell of the nominal cage (and of ``q_obj``)
    is in the zone, every zone cell's translation box comes within the margin of the cage's bounding
    box, the cells farther out are left out; a nominal field that reaches the distant set gives none."""
    from cagejax import caging3d as c3
    from cagejax.cspace.sparse import NOMINAL_R, _Graph
    scene = scene_from_dict(shell_config(0.022))
    eng = c3._Engine(scene)
    t, sp = eng.tree, eng.space
    seeds = sp.containing(t, np.asarray(scene.pose[:3], np.float64), np.array(c3.IDENTITY))
    kov, reached, complete = eng.flood(seeds, math.inf)
    assert complete
    g = _Graph(t.n, eng.src, eng.dst, reached)
    b = t.bounds[g.ids].astype(np.float64)
    far, kv, sd = t.distant[g.ids], kov[g.ids], g.local[seeds]
    zone = c3._wall_zone(g, kv, b, sd, far, t, sp, 0.25)
    cage = g.reached(kv & (b[:, NOMINAL_R] >= 0), sd)
    cage[sd] = True
    assert zone is not None and zone[cage].all()
    lo, hi = sp.translation_box(t.level[g.ids], t.index[g.ids])
    margin = 0.25 * float(np.max(sp.root_width))
    top, bottom = hi[cage].max(0) + margin, lo[cage].min(0) - margin
    assert np.all(lo[zone] <= top) and np.all(hi[zone] >= bottom)
    outside = (lo > top).any(1) | (hi < bottom).any(1)
    assert outside.sum() > g.m // 2 and not zone[outside].any()
    b_open = b.copy()
    b_open[:, NOMINAL_R] = 1.0                       # every cell nominally free: the cage reaches the distant set
    assert c3._wall_zone(g, kv | far, b_open, sd, far, t, sp, 0.25) is None
