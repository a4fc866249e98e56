"""The spatial paper scenarios (configs/fig9_* … configs/fig15_*): every one loads and validates, its
object pose is certainly free of the rigid parts with the soft parts certainly squeezed there (a
certified point check), and where the certified 3D check is certain within a few seconds, it gives the
config's documented verdict.

The point check is the certified bound of :mod:`cagejax.cspace.clearance3d` at a single pose (a cell of
zero size): ``lower > 0`` for the rigid parts proves the object clear of them, ``upper < 0`` for rigid ∪
soft proves it inside some part, and with the rigid parts clear that part is soft.
"""

from __future__ import annotations

import dataclasses
import glob
import os

import numpy as np
import pytest
import yaml

import cagejax
from cagejax.config import load_scene
from cagejax.cspace import clearance3d
from cagejax.cspace.sparse import LOWER_R, UPPER_S
from cagejax.shapes3d import SHAPES_3D
from cagejax.sweeps import parse_sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _raw(path):
    with open(path) as f:
        return yaml.safe_load(f)


CONFIGS_3D = sorted(p for p in glob.glob(os.path.join(ROOT, "configs", "fig*.yaml"))
                    if _raw(p)["object"]["shape"] in SHAPES_3D)

# The paper's spatial scenarios (Figs. 9-11 finger hands, 13-15 U grippers), one config each.
PAPER_3D = ["fig9_torus_finger_hand", "fig10_cuboid_finger_hand", "fig11_hollow_cylinder_finger_hand",
            "fig11_dumbbell_finger_hand", "fig11_solid_cylinder_finger_hand", "fig11_ellipsoid_finger_hand",
            "fig13_dumbbell_u_gripper", "fig14_solid_cylinder_u_gripper", "fig15_torus_u_gripper",
            "fig15_hollow_cylinder_u_gripper", "fig15_cup_u_gripper", "fig15_sphere_u_gripper",
            "fig15_cuboid_u_gripper", "fig15_bulb_u_gripper"]

# Configs whose full certified check is run here: the sphere (a fraction of a second), the dumbbell in
# the U gripper (7 s warm, 11-16 s in a fresh process) and the solid cylinder in the finger hand (9 s fresh;
# its palm is seen through points of its surface, a thin part). The others are measured (bench/check3d.py,
# bench/README.md) to give a certain verdict at the config's own cap and resolution (4-60 s each in a fresh
# process within the 60 s cap; the finger hand's cuboid 49-56 s, its config's cap 120 s) and are left to
# the benchmark to keep the suite's time (BENCH_DECIDED). The cap is raised here so that a slow or cold
# machine (compilation counts against it) still reaches the verdict.
FAST_CHECK = {"fig15_sphere_u_gripper", "fig13_dumbbell_u_gripper", "fig11_solid_cylinder_finger_hand"}
BENCH_DECIDED = set(PAPER_3D) - FAST_CHECK
TEST_CAP_S = 300.0

POINT_SPACING = 0.0015       # boundary-sample spacing of the point check (m): covering error 0.75 mm


def _name(path):
    return os.path.splitext(os.path.basename(path))[0]


def test_every_spatial_paper_scenario_has_a_config():
    assert sorted(PAPER_3D) == sorted(_name(p) for p in CONFIGS_3D if not _name(p).endswith("_map"))


SWEPT = {"finger_hand": ("theta1", "theta2"), "u_gripper": ("width",)}


@pytest.mark.parametrize("path", CONFIGS_3D, ids=_name)
def test_config_loads_and_validates(path):
    data = _raw(path)
    assert data.get("expect") == "grasp", "every spatial paper scenario shows a caging-based grasp"
    assert isinstance(data.get("description"), str) and len(data["description"]) > 80
    assert data.get("name") == _name(path)
    scene = load_scene(path)
    assert scene.expect == "grasp"
    hand = scene.hand
    spec = parse_sweep(data["sweep"], hand)
    assert spec.names == SWEPT[data["hand"]["type"]]
    for name, values in zip(spec.names, spec.values):
        nominal = data["hand"]["params"][name]
        assert min(values) < nominal < max(values), f"the sweep of {name} runs through the config's own value"


@pytest.mark.parametrize("path", CONFIGS_3D, ids=_name)
def test_object_pose_is_free_and_squeezed(path):
    """Certified at the pose itself: clear of every rigid part, inside the soft parts."""
    scene = load_scene(path)
    shape, hand, pose = scene.shape, scene.hand, scene.pose
    geom = clearance3d.geometry(shape, hand.rigid_parts(), hand.soft_parts(), POINT_SPACING)
    b = clearance3d.evaluate(geom, np.asarray(pose[:3])[None], np.asarray(pose[3:])[None],
                             cells=(np.zeros(3), 0.0))[:, 0]
    assert b[LOWER_R] > 0, f"object pose not certainly clear of the rigid parts: lower bound {b[LOWER_R]:.3g} m"
    assert b[UPPER_S] < 0, f"soft parts not certainly squeezed at the object pose: upper bound {b[UPPER_S]:.3g} m"


@pytest.mark.parametrize("path", CONFIGS_3D, ids=_name)
def test_certified_check_gives_the_documented_verdict(path):
    if _name(path) in BENCH_DECIDED:
        pytest.skip("decided at its config's cap in 4-60 s in a fresh process (bench/README.md): bench/check3d.py runs it")
    if _name(path) not in FAST_CHECK:
        pytest.skip("a map's config: its points are checked by its sweep (notebook 02, executed by tests/test_notebooks.py)")
    scene = load_scene(path)
    scene = scene.replace(grid=dataclasses.replace(scene.grid, max_seconds=TEST_CAP_S))
    res = cagejax.check(scene)
    assert res.verdict == scene.expect, (res.verdict, res.undecided, res.stats.get("stopped"))
    assert res.grasp is True and res.caged is True and res.soft_deformation is True
    assert res.interference is False
    assert res.escape_clearance < 0 and res.deformation_depth > 0


def test_3d_grid_keys_reach_the_engine_and_bad_values_are_refused():
    from cagejax.config import ConfigError, apply_overrides, scene_from_dict
    path = os.path.join(ROOT, "configs", "fig13_dumbbell_u_gripper.yaml")
    data = apply_overrides(_raw(path), ["grid.rotation_base=3", "grid.rotation_levels=2", "grid.sample_spacing=4e-3",
                                        "grid.hand_spacing=0.5"], path)
    grid = scene_from_dict(data, path).grid
    assert (grid.rotation_base, grid.rotation_levels, grid.sample_spacing, grid.hand_spacing) == (3, 2, 0.004, 0.5)
    for key, bad in (("rotation_base", 0), ("rotation_levels", -1), ("rotation_levels", 1.5),
                     ("sample_spacing", 0), ("sample_spacing", "wide"), ("hand_spacing", 0), ("hand_spacing", 1.5)):
        with pytest.raises(ConfigError, match=f"grid.{key}"):
            scene_from_dict(apply_overrides(_raw(path), [f"grid.{key}={bad}"], path), path)


def test_yaml_exponent_strings_are_numbers():
    """YAML 1.1 reads ``1e-4`` (no dot) as a string: grid lengths and times accept it, in 2D and 3D."""
    from cagejax.config import apply_overrides, scene_from_dict
    for name, extra in (("fig4_cross_parallel_gripper", []), ("fig13_dumbbell_u_gripper", ["grid.sample_spacing=4e-3"])):
        path = os.path.join(ROOT, "configs", name + ".yaml")
        data = apply_overrides(_raw(path), ["grid.tolerance=2e-4", "grid.max_seconds=3e1"] + extra, path)
        assert isinstance(data["grid"]["tolerance"], str)
        grid = scene_from_dict(data, path).grid
        assert (grid.tolerance, grid.max_seconds) == (2e-4, 30.0)
        if extra:
            assert grid.sample_spacing == 4e-3


def test_dumbbell_map_with_straight_fingers_escapes_through_free_poses():
    """The dumbbell map's row theta1 = 0 (fingers straight up) is a certain ``not_caged``, the map's
    negative control for physics. Its witness is a chain of poses from ``q_obj`` up out of the hand, each
    free of the rigid parts, seen without the engine: the dumbbell's boundary samples 0.5 mm apart lie
    outside every rigid part by the parts' exact SDFs."""
    from cagejax.poses.se3 import quat_to_matrix
    path = os.path.join(ROOT, "configs", "fig11_dumbbell_finger_hand_map.yaml")
    scene = load_scene(path, ["hand.params.theta1=0.0", f"grid.max_seconds={TEST_CAP_S}"])
    res = cagejax.check(scene)
    assert res.verdict == "not_caged" and res.caged is False and res.interference is False, res.to_json()
    assert res.escape_clearance_bounds[0] > 0
    w = np.asarray(res.witness)
    pose = np.asarray(scene.pose)
    assert w.shape[1] == 7 and np.linalg.norm(w[0, :3] - pose[:3]) < 0.01
    assert w[-1, 2] - pose[2] > 0.05                          # out upwards, past the 70 mm fingers' reach
    pts = np.asarray(scene.shape.boundary_samples(0.0005))
    rigid = scene.hand.rigid_parts()
    for p in w:
        placed = pts @ np.asarray(quat_to_matrix(p[3:])).T + p[:3]
        assert float(np.min(np.asarray(rigid.sdf(placed)))) > 0, p
