"""Invariances every scene must satisfy (docs/oracles.md §C).

(a) moving hand and object together by a rigid motion changes no verdict and no measure beyond the
resolution; (b) a disc's verdict does not depend on its orientation, a body's not on a rotation of
its symmetry group; (c) thicker soft parts never turn a satisfied soft condition false and never
change the rigid caging verdict; (d) two resolutions that both answer with certainty agree.
"""

from __future__ import annotations

import functools
import math
import os
import tempfile

import numpy as np
import pytest
from hypothesis import configuration, given, settings, strategies as st

from cagejax import GridSpec, Scene, check
from cagejax.caging import prepare
from cagejax.cspace import clearance
from cagejax.hands import HANDS
from cagejax.shapes import SHAPES

GRID_2D = GridSpec(resolution=(64, 64, 32), coarse_levels=1, max_refinements=3)
GRID_3D = GridSpec(resolution=(64, 64, 32), coarse_levels=2, max_refinements=1)

# keep hypothesis' files out of the repository (no example database either: derandomized, few examples)
configuration.set_hypothesis_home_dir(os.path.join(tempfile.gettempdir(), "cagejax-tests-hypothesis"))

HAND_POSES = [(0.0, 0.0, 0.0), (0.1, -0.05, 1.0), (-0.03, 0.02, -2.5)]

# a gripper with long, thick tips: bar shapes are caged with a clear margin
THICK_TIPS = dict(width=0.05, tip_length=0.016, tip_thickness=0.014)
BAR = {"size": 0.036, "thickness": 0.012}
BAR_POSE = (0.0, 0.023, 0.1)


# --- scene builders (hashable keys, so results can be shared between tests) --------------------

def gripper(**params):
    return HANDS["parallel_gripper"].from_params(params)


def disc_gripper_scene(w, p=0.005, pp=0.0, theta=0.0, hand_pose=(0.0, 0.0, 0.0), grid=GRID_2D):
    return Scene(shape=SHAPES["disc"].from_params({"radius": 0.02}), pose=(0.0, 0.027, theta),
                 hand=gripper(width=w, pad_thickness=p, palm_pad_thickness=pp), grid=grid, hand_pose=hand_pose)


def bar_scene(kind, p, hand_pose=(0.0, 0.0, 0.0), pose=BAR_POSE, grid=GRID_3D):
    return Scene(shape=SHAPES[kind].from_params(BAR), pose=pose, hand=gripper(**THICK_TIPS, pad_thickness=p),
                 grid=grid, hand_pose=hand_pose)


def robots_scene(rho, s=0.02, n=3, hand_pose=(0.0, 0.0, 0.0), grid=GRID_2D):
    hand = HANDS["disc_robots"].from_params({"count": n, "robot_radius": 0.1, "soft_thickness": s, "spread": rho})
    return Scene(shape=SHAPES["disc"].from_params({"radius": 0.05}), pose=(0.0, 0.0, 0.0), hand=hand, grid=grid,
                 hand_pose=hand_pose)


BUILDERS = {"disc_gripper": disc_gripper_scene, "bar": bar_scene, "robots": robots_scene}


@functools.lru_cache(maxsize=None)
def cached(builder, *args, **kw):
    scene = BUILDERS[builder](*args, **kw)
    return scene, check(scene, keep_fields=False)


def run(builder, *args, **kw):
    kw.setdefault("hand_pose", (0.0, 0.0, 0.0))
    return cached(builder, *args, **kw)


# --- helpers -----------------------------------------------------------------------------------

def motion_cell(res, scene):
    """How far an object point moves across one finest cell (translation diagonal + ρ × θ width)."""
    cell = np.asarray(res.stats["cell_size"], float)
    d = float(np.linalg.norm(cell[:2]))
    if len(cell) > 2:
        d += scene.shape.circumradius() * cell[2]
    return d


def certain_verdicts(results):
    return [r.verdict for r in results if r.verdict != "unknown"]


def assert_same_certain(results, at_least=2, expected=None):
    v = certain_verdicts(results)
    assert len(v) >= at_least, [r.verdict for r in results]
    assert len(set(v)) <= 1, [r.verdict for r in results]
    if expected is not None:
        assert v[0] == expected


def assert_same_booleans(results):
    for name in ("caged", "soft_deformation", "interference", "grasp"):
        vals = {getattr(r, name) for r in results} - {None}
        assert len(vals) <= 1, (name, [getattr(r, name) for r in results])


def assert_measures_close(pairs):
    """``pairs``: [(scene, result)]; measures agree within two finest cells of motion + sampling."""
    (s0, r0) = pairs[0]
    for s1, r1 in pairs[1:]:
        if r0.verdict == "interference" or r1.verdict == "interference":
            continue
        tol = 2 * max(motion_cell(r0, s0), motion_cell(r1, s1)) + r0.stats["sample_spacing"] + r1.stats["sample_spacing"]
        assert abs(r0.escape_clearance - r1.escape_clearance) <= tol, (r0.escape_clearance, r1.escape_clearance, tol)
        if r0.deformation_depth is not None and r1.deformation_depth is not None:
            assert abs(r0.deformation_depth - r1.deformation_depth) <= tol
        if r0.capture_measure is not None and r1.capture_measure is not None:
            # a volume counted in cells: its boundary layer depends on how the grid meets the scene
            assert r0.capture_measure > 0 and r1.capture_measure > 0
            assert max(r0.capture_measure, r1.capture_measure) <= 2 * min(r0.capture_measure, r1.capture_measure)


# --- (a) rigid motion of the whole scene ---------------------------------------------------------

@pytest.mark.parametrize("w, expected", [(0.045, "grasp"), (0.053, "cage_only"), (0.062, "not_caged"),
                                         (0.036, "interference")])
def test_rigid_motion_disc_in_gripper(w, expected):
    pairs = [run("disc_gripper", w, hand_pose=hp) for hp in HAND_POSES]
    results = [r for _, r in pairs]
    assert_same_certain(results, at_least=len(HAND_POSES), expected=expected)
    assert_same_booleans(results)
    assert_measures_close(pairs)


def test_rigid_motion_disc_robots():
    pairs = [run("robots", 0.16, hand_pose=hp) for hp in HAND_POSES]
    results = [r for _, r in pairs]
    assert_same_certain(results, at_least=len(HAND_POSES), expected="grasp")
    assert_same_booleans(results)
    assert_measures_close(pairs)


@pytest.mark.parametrize("kind, p, expected", [("T", 0.012, "grasp"), ("L", 0.003, "cage_only")])
def test_rigid_motion_bar_in_gripper(kind, p, expected):
    pairs = [run("bar", kind, p, hand_pose=hp) for hp in HAND_POSES]
    results = [r for _, r in pairs]
    assert_same_certain(results, at_least=2, expected=expected)
    assert_same_booleans(results)
    assert_measures_close(pairs)


def test_rigid_motion_moves_the_grid_with_the_hand():
    """The object pose is read in the hand frame: a moved hand moves the object with it. The check
    works in the hand frame (same grid, same q_obj); world outputs are the hand pose applied to them."""
    s0, r0 = run("bar", "T", 0.012)
    s1, r1 = run("bar", "T", 0.012, hand_pose=HAND_POSES[1])
    assert r0.verdict == r1.verdict == "grasp"
    p0, p1 = prepare(s0), prepare(s1)
    assert p0.target == p1.target and np.array_equal(p0.q, p1.q)
    assert p1.q == pytest.approx(BAR_POSE, abs=0)
    r = check(s1, keep_fields=True)
    x, y, phi = HAND_POSES[1]
    px, py, th = BAR_POSE
    want = (x + math.cos(phi) * px - math.sin(phi) * py, y + math.sin(phi) * px + math.cos(phi) * py, phi + th)
    assert r.cspace.to_world(r.cspace.q_obj) == pytest.approx(want, abs=1e-15)


# hand placements from the origin to 100 km away (and rotated): the check works in the hand frame, so
# verdicts and measures are the same bit for bit; world outputs carry only float64 rounding
FAR_POSES = [(0.0, 0.0, 0.0), (100.0, 0.0, 0.0), (1000.0, 0.0, 0.0), (1e5, 0.0, 0.0), (1e5, -1e5, 2.0),
             (-3e4, 7e4, -1.0)]


def _disc_at(x, hand_pose):
    """A disc of radius 0.02 at (x, 0.027) in a 45 mm parallel gripper (defaults otherwise): the
    right finger's inner face is at x = 0.0225, so x = 0.003 is 0.5 mm into the rigid finger and
    x = 0.002499 is 1 µm clear of it."""
    return disc_gripper_scene(0.045, hand_pose=hand_pose).replace(pose=(x, 0.027, 0.0))


def test_half_a_millimetre_into_a_finger_is_interference_at_every_hand_pose():
    for hp in FAR_POSES:
        r = check(_disc_at(0.003, hp), keep_fields=False)
        assert r.verdict == "interference" and r.interference is True, (hp, r.verdict)


def test_a_micrometre_clear_is_never_a_certain_interference():
    results = [check(_disc_at(0.002499, hp), keep_fields=False) for hp in FAR_POSES]
    for hp, r in zip(FAR_POSES, results):
        assert r.interference is not True and r.verdict != "interference", (hp, r.verdict)
        assert (r.verdict, r.caged, r.soft_deformation, r.interference) == \
            (results[0].verdict, results[0].caged, results[0].soft_deformation, results[0].interference)
        assert r.escape_clearance == results[0].escape_clearance


@pytest.mark.parametrize("builder, args", [("disc_gripper", (0.045,)), ("disc_gripper", (0.053,)),
                                           ("robots", (0.16,)), ("bar", ("T", 0.012))])
def test_far_hand_poses_give_identical_answers(builder, args):
    """Verdicts and measures from the origin to 1e5 m, rotated too: identical, since the kernels
    see hand-frame coordinates only (a float32 world frame gave a certain grasp 0.5 mm inside a
    finger at 1e5 m)."""
    base = BUILDERS[builder](*args)
    results = [check(base.replace(hand_pose=hp), keep_fields=True) for hp in FAR_POSES[::2] + FAR_POSES[4:5]]
    r0 = results[0]
    assert r0.verdict != "unknown"
    for r in results[1:]:
        for name in ("verdict", "grasp", "caged", "soft_deformation", "interference", "escape_clearance",
                     "capture_measure", "deformation_depth", "pose_tolerance_translation",
                     "pose_tolerance_rotation", "resolution"):
            assert getattr(r, name) == getattr(r0, name), name
        assert np.array_equal(r.cspace.fields, r0.cspace.fields, equal_nan=True)   # NaN: cells never evaluated


def test_world_outputs_are_the_hand_pose_applied_in_float64():
    hp = (1e5, -1e5, 2.0)
    r = check(disc_gripper_scene(0.062, hand_pose=hp), keep_fields=True)
    assert r.verdict == "not_caged"
    path, value = r.cspace.escape_path()
    world, value_w = r.cspace.escape_path(world=True)
    assert value_w == value
    c, s = math.cos(hp[2]), math.sin(hp[2])
    want = np.stack([hp[0] + c * path[:, 0] - s * path[:, 1], hp[1] + s * path[:, 0] + c * path[:, 1]], 1)
    assert world.dtype == np.float64
    # float64 at 1e5 m: a few 1e-11 m, far below the engine's rounding allowance
    np.testing.assert_allclose(world, want, rtol=0, atol=1e-10)
    assert np.max(np.abs(world - want)) <= prepare(disc_gripper_scene(0.062)).geom.rounding / 100


# --- (b) orientation and symmetry -------------------------------------------------------------

@pytest.mark.parametrize("w", [0.045, 0.053])
def test_disc_orientation_irrelevant(w):
    results = [check(disc_gripper_scene(w, theta=th), keep_fields=False) for th in (0.0, 1.0, -2.5, 7.0)]
    assert_same_certain(results, at_least=4)
    for r in results[1:]:
        assert r.escape_clearance == pytest.approx(results[0].escape_clearance, abs=1e-7)
        assert r.resolution == results[0].resolution


@pytest.mark.parametrize("p, expected", [(0.012, "grasp"), (0.003, "cage_only")])
def test_cross_quarter_turn(p, expected):
    """A cross is unchanged by a quarter turn: θ and θ + π/2 (and θ - π) give the same answer."""
    results = [run("bar", "cross", p, pose=(0.0, 0.023, 0.1 + k * math.pi / 2))[1] for k in (0, 1, -2)]
    assert_same_certain(results, at_least=2, expected=expected)
    assert_same_booleans(results)


def _rotated(vertices, angle):
    v = np.asarray(vertices, np.float64)
    c, s = math.cos(angle), math.sin(angle)
    return (v @ np.array([[c, s], [-s, c]])).tolist()


@pytest.mark.parametrize("kind, p, angle", [("L", 0.012, 0.4), ("T", 0.003, -0.7)])
def test_pose_rotation_equals_rotated_vertices(kind, p, angle):
    """The bar at pose angle θ and the polygon of its outline rotated by θ (pose angle 0) are the
    same body at the same place: same certain verdict (checks the rotation convention)."""
    bar = SHAPES[kind].from_params(BAR)
    poly = SHAPES["polygon"].from_params({"vertices": _rotated(np.asarray(bar.vertices), angle)})
    hand = gripper(**THICK_TIPS, pad_thickness=p)
    pose = (0.002, 0.023)
    a = check(Scene(shape=bar, pose=pose + (angle,), hand=hand, grid=GRID_3D), keep_fields=False)
    b = check(Scene(shape=poly, pose=pose + (0.0,), hand=hand, grid=GRID_3D), keep_fields=False)
    assert_same_certain([a, b], at_least=1)
    assert_same_booleans([a, b])


@pytest.mark.parametrize("kind, angle", [("L", 0.4), ("T", -2.2)])
def test_pose_rotation_equals_rotated_vertices_clearance(kind, angle):
    """Same as above at the level of the raw clearance: the bar at (x, y, θ + angle) and its outline
    rotated by angle at (x, y, θ) have the same object-sample term, and the same signs elsewhere."""
    bar = SHAPES[kind].from_params(BAR)
    poly = SHAPES["polygon"].from_params({"vertices": _rotated(np.asarray(bar.vertices), angle)})
    hand = gripper(**THICK_TIPS, pad_thickness=0.006)
    grid = GridSpec((64, 64, 32), sample_spacing=0.001)
    ga = prepare(Scene(shape=bar, pose=BAR_POSE, hand=hand, grid=grid)).geom
    gb = prepare(Scene(shape=poly, pose=BAR_POSE, hand=hand, grid=grid)).geom
    rng = np.random.default_rng(5)
    q = np.concatenate([rng.uniform([-0.04, -0.02], [0.04, 0.08], size=(256, 2)),
                        rng.uniform(-math.pi, math.pi, size=(256, 1))], 1)
    ra = clearance.evaluate(ga, q + np.array([0.0, 0.0, angle]))
    rb = clearance.evaluate(gb, q)
    for row in (0, 3):                      # min over object samples of the hand's SDF
        np.testing.assert_allclose(ra[row], rb[row], atol=2e-5)
    for row in (1, 2, 4, 5):                # object SDF at the hand's reference points
        sure = (np.abs(ra[row]) > 1e-5) & (np.abs(rb[row]) > 1e-5)
        np.testing.assert_array_equal(np.sign(ra[row][sure]), np.sign(rb[row][sure]))


def test_ellipse_half_turn():
    ell = SHAPES["ellipse"].from_params({"a": 0.024, "b": 0.015})
    hand = gripper(width=0.056, pad_thickness=0.005)
    results = [check(Scene(shape=ell, pose=(0.0, 0.027, th), hand=hand, grid=GRID_3D), keep_fields=False)
               for th in (0.2, 0.2 + math.pi, 0.2 - 3 * math.pi)]
    assert_same_certain(results, at_least=3)
    assert_same_booleans(results)


# --- (c) growing the soft parts -----------------------------------------------------------------

PADS = [0.0, 0.002, 0.004, 0.0055, 0.0075, 0.009]


def assert_monotone_soft(results):
    """``results`` ordered by growing soft parts."""
    for a, b in zip(results, results[1:]):
        if a.soft_deformation is True:
            assert b.soft_deformation is not False
        if a.caged is not None and b.caged is not None:
            assert a.caged == b.caged
        if a.interference is not None and b.interference is not None:
            assert a.interference == b.interference
    # and over the whole sequence: once certainly true, never certainly false later
    seen_true = False
    for r in results:
        seen_true |= r.soft_deformation is True
        if seen_true:
            assert r.soft_deformation is not False


@pytest.mark.parametrize("w", [0.045, 0.049, 0.053, 0.0545])
def test_thicker_pads_disc(w):
    results = [run("disc_gripper", w, p=p)[1] for p in PADS]
    assert_monotone_soft(results)
    assert len({r.caged for r in results} - {None}) == 1


def test_thicker_palm_pad_disc():
    results = [run("disc_gripper", 0.053, pp=pp)[1] for pp in (0.0, 0.01, 0.02, 0.03, 0.04)]
    assert_monotone_soft(results)
    assert results[0].verdict == "cage_only" and results[-1].verdict == "grasp"


def test_thicker_foam_disc_robots():
    results = [run("robots", 0.165, s=s)[1] for s in (0.0, 0.005, 0.01, 0.02, 0.03)]
    assert_monotone_soft(results)
    assert results[0].verdict == "cage_only" and results[-1].verdict == "grasp"


def test_thicker_pads_bar():
    results = [run("bar", "T", p)[1] for p in (0.003, 0.012)]
    assert_monotone_soft(results)
    assert results[1].verdict == "grasp"


@settings(max_examples=8, deadline=None, derandomize=True, database=None)
@given(w=st.floats(0.042, 0.058), p=st.floats(0.0, 0.008), dp=st.floats(0.0005, 0.006))
def test_thicker_pads_disc_property(w, p, dp):
    q = min(p + dp, 0.0095)
    results = [check(disc_gripper_scene(w, p=x), keep_fields=False) for x in (p, q)]
    assert_monotone_soft(results)


# --- (d) agreement across resolutions ---------------------------------------------------------

RESOLUTIONS = [GridSpec((32, 32, 16), coarse_levels=1, max_refinements=0),
               GridSpec((64, 64, 32), coarse_levels=1, max_refinements=0),
               GridSpec((64, 64, 32), coarse_levels=0, max_refinements=0),
               GridSpec((128, 128, 64), coarse_levels=2, max_refinements=0),
               GridSpec((64, 64, 32), coarse_levels=1, max_refinements=3)]


# (value, how many of the resolutions must answer with certainty): near a threshold none need to
@pytest.mark.parametrize("w, need", [(0.041, 3), (0.045, 3), (0.0495, 1), (0.0508, 1), (0.053, 1), (0.0555, 1),
                                     (0.0565, 0), (0.062, 1)])
def test_resolutions_agree_disc_gripper(w, need):
    results = [check(disc_gripper_scene(w, grid=g), keep_fields=False) for g in RESOLUTIONS]
    assert_same_certain(results, at_least=need)
    assert_same_booleans(results)


@pytest.mark.parametrize("rho, need", [(0.152, 3), (0.16, 3), (0.165, 2), (0.171, 0), (0.18, 1), (0.2, 3)])
def test_resolutions_agree_disc_robots(rho, need):
    results = [check(robots_scene(rho, grid=g), keep_fields=False) for g in RESOLUTIONS]
    assert_same_certain(results, at_least=need)
    assert_same_booleans(results)


def test_resolutions_agree_bar():
    grids = [GridSpec((32, 32, 16), coarse_levels=1, max_refinements=0), GRID_3D]
    results = [check(bar_scene("T", 0.012, grid=g), keep_fields=False) for g in grids]
    assert_same_certain(results, at_least=1, expected="grasp")
    assert_same_booleans(results)
