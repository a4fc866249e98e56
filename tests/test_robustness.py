"""Robustness measures: certified pose-error tolerances (lower bounds that approach the closed form)
and the minimum soft thickness."""

import math
import os

import numpy as np
import pytest

import cagejax
from cagejax.config import load_scene, scene_from_dict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
R = 0.02                                 # disc radius (m)
L, TT, TL = 0.06, 0.006, 0.008           # gripper defaults: finger length, tip thickness, tip length


def gripper_disc(width, pose=(0.0, 0.027), res=(128, 128, 64), pad=0.005, **hand):
    return scene_from_dict({
        "object": {"shape": "disc", "params": {"radius": R}, "pose": [pose[0], pose[1], 0.0]},
        "hand": {"type": "parallel_gripper", "params": {"width": width, "pad_thickness": pad, **hand}},
        "grid": {"resolution": list(res)}})


def box_distance(p, lo, hi):
    return float(np.linalg.norm(np.maximum(np.maximum(np.subtract(lo, p), np.subtract(p, hi)), 0.0)))


def gripper_translation_tolerance(width, x, y):
    """Closed form: the disc (centre (x, y)) may move in any direction until it touches a rigid part:
    its rigid clearance = min over fingers, palm and tips of the distance to the part minus R."""
    w2 = width / 2
    fingers = w2 - abs(x) - R
    palm = y - R
    tips = min(box_distance((x, y), (s * w2 - TL if s > 0 else -w2, L - TT), (w2 if s > 0 else -w2 + TL, L)) - R
               for s in (1, -1))
    return min(fingers, palm, tips)


@pytest.mark.parametrize("width, pose", [(0.0405, (0.0, 0.027)), (0.044, (0.0, 0.027)), (0.046, (0.0, 0.027)),
                                         (0.046, (0.001, 0.024)), (0.0459, (-0.0012, 0.031))])
def test_translation_tolerance_of_a_disc_in_the_gripper(width, pose):
    """A lower bound at every point, within about two cells + δ of the closed form at 128², and it
    tightens with the resolution. A disc needs no rotation axis: any rotation is tolerated."""
    true = gripper_translation_tolerance(width, *pose)
    prev = -1.0
    for res in ((64, 64, 32), (128, 128, 64)):
        r = cagejax.check(gripper_disc(width, pose, res), keep_fields=False)
        assert r.verdict == "grasp"
        t = r.pose_tolerance_translation
        assert 0.0 <= t <= true + 1e-7, (res, t, true)
        assert r.pose_tolerance_rotation == math.pi and r.pose_tolerance_ball == t
        assert t >= prev - 1e-7
        prev = t
    cell = np.linalg.norm(r.stats["cell_size"][:2])
    assert true - t <= 2 * cell + r.stats["sample_spacing"], (t, true, cell)


def test_disc_robots_tolerance_matches_the_closed_form():
    """docs/oracles.md §A: a disc of radius R among n robots of radius r on a circle of radius ρ = spread; it
    touches a rigid robot after moving ρ − r − R (towards one robot)."""
    n, r_robot, s, rad = 3, 0.10, 0.02, 0.05
    for spread in (0.155, 0.165):
        scene = scene_from_dict({
            "object": {"shape": "disc", "params": {"radius": rad}, "pose": [0.0, 0.0, 0.0]},
            "hand": {"type": "disc_robots", "params": {"count": n, "robot_radius": r_robot, "soft_thickness": s,
                                                          "spread": spread}},
            "grid": {"resolution": [128, 128, 64]}})
        res = cagejax.check(scene, keep_fields=False)
        true = spread - r_robot - rad
        assert res.verdict == "grasp"
        assert 0 <= res.pose_tolerance_translation <= true + 1e-7
        assert true - res.pose_tolerance_translation <= 2 * np.linalg.norm(res.stats["cell_size"][:2]) \
            + res.stats["sample_spacing"]


def test_cross_tolerances_are_lower_bounds():
    """fig4: the cross may turn freely in the pocket (its arm ends reach 20.9 mm < 22 mm from its
    centre), so the rotation tolerance is any rotation; every pose drawn within the certified ball
    is still a certified grasp when the object is placed there."""
    scene = load_scene(os.path.join(ROOT, "configs/fig4_cross_parallel_gripper.yaml"))
    res = cagejax.check(scene, keep_fields=False)
    assert res.verdict == "grasp"
    assert res.pose_tolerance_rotation == math.pi
    t, ball = res.pose_tolerance_translation, res.pose_tolerance_ball
    assert 0.0005 < t < 0.002 and 0 < ball <= t            # the finger gap is 2 mm each side
    rho = scene.shape.circumradius()
    rng = np.random.default_rng(7)
    for _ in range(3):
        d = rng.normal(size=3)
        d *= 0.99 * ball / np.linalg.norm(d * [1, 1, rho])      # inside the ball of the (x, y, ρθ) metric
        moved = scene.replace(pose=tuple(np.asarray(scene.pose) + d))
        assert cagejax.check(moved, keep_fields=False).verdict == "grasp"


def test_tolerance_is_only_reported_for_grasps(tmp_path):
    r = cagejax.check(gripper_disc(0.060, res=(64, 64, 32)), keep_fields=False)
    assert r.verdict != "grasp" and r.pose_tolerance_translation is None
    d = r.to_json()
    assert {"pose_tolerance_translation", "pose_tolerance_rotation", "pose_tolerance_ball"} <= set(d)


@pytest.mark.parametrize("width", [0.043, 0.047])
def test_minimum_pad_thickness_brackets_the_closed_form(width):
    """docs/oracles.md §B: the pads must reach every pose of the cage: soft iff p > (w − 2R)/2. The certified
    bisection's bracket contains it, and the returned thickness is a certain grasp."""
    from cagejax.robustness import minimum_soft_thickness
    scene = gripper_disc(width, res=(128, 128, 64))
    res = minimum_soft_thickness(scene, max_refinements=None)
    true = (width - 2 * R) / 2
    lo, hi = res.bracket
    assert res.parameter == "pad_thickness" and res.thickness == hi
    assert lo <= true <= hi, (res.bracket, true)
    assert hi - lo <= 0.0015
    verdicts = dict(res.history)
    assert verdicts[hi] == "grasp" and (lo == 0.0 or verdicts[lo] == "cage_only")


def test_minimum_ring_thickness_of_disc_robots():
    """docs/oracles.md §A: soft iff ρ < R + r + s, so s_min = ρ − R − r."""
    from cagejax.robustness import minimum_soft_thickness
    scene = scene_from_dict({
        "object": {"shape": "disc", "params": {"radius": 0.05}, "pose": [0.0, 0.0, 0.0]},
        "hand": {"type": "disc_robots", "params": {"count": 3, "robot_radius": 0.10, "soft_thickness": 0.02,
                                                      "spread": 0.165}},
        "grid": {"resolution": [128, 128, 64]}})
    res = minimum_soft_thickness(scene, tol=1e-3)
    lo, hi = res.bracket
    assert res.parameter == "soft_thickness" and lo <= 0.015 <= hi and hi - lo <= 0.01


def test_minimum_soft_thickness_needs_a_cage():
    from cagejax.robustness import minimum_soft_thickness
    res = minimum_soft_thickness(gripper_disc(0.060, res=(64, 64, 32), tip_length=0.004))
    assert res.thickness is None and "not certainly caged" in res.reason
