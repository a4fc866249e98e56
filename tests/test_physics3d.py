"""Physics verification of 3D scenes (cagejax.sim with cagejax.caging3d.Scene3D): the 2D protocol in three
dimensions on classic MuJoCo (the reference) and MJX, the same rows and agreements as 2D.

Fig. 15's ball in the four-finger U gripper (a certified grasp) is held under gravity along every axis and
under a push along ±x, ±y; it never escapes. Along z the cage has play (7 mm from the ball to the palm,
only the vertical rods' foam beside it, which acts sideways): a 10x push along ±z, a free direction of
the cage, leaves it off its pose after the load-free recovery but still pressed by that foam
(``squeezed``, never ``escaped``); docs/physics.md. Opened to 96 mm (not
caged) it falls out along −z."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cagejax.caging3d import Scene3D
from cagejax.config import load_scene
from cagejax.hands3d import HANDS_3D
from cagejax.shapes3d import SHAPES_3D
from cagejax.sim import VerifySpec, confusion, protocol, verify
from cagejax.sim.verify import ROW_KEYS_3D
from cagejax.spec import ParamError

FIG15 = "configs/fig15_sphere_u_gripper.yaml"


def _by(rows, test):
    return [r for r in rows if r["test"] == test]


def test_fig15_sphere_grasp_in_classic_mujoco():
    scene = load_scene(FIG15)
    rows = verify([scene], VerifySpec(backend="mujoco"))
    assert [r["test"] for r in rows] == ["drop"] * 6 + ["push"] * 6 + ["shake"] * 3 + ["move"] * 3
    assert all(tuple(r) == ROW_KEYS_3D for r in rows) and all(math.isnan(r["direction_angle"]) for r in rows)
    np.testing.assert_allclose([r["direction_vector"] for r in _by(rows, "drop")], protocol.AXES_3D)
    assert not any(r["status"] in ("escaped", "unstable") for r in rows), rows
    assert all(r["status"] == "held" for r in _by(rows, "drop")), _by(rows, "drop")
    push = _by(rows, "push")
    assert [r["status"] for r in push[:4]] == ["held"] * 4, push
    # ±z, a free direction of the cage (the play between the palm and the prongs, no restoring force
    # along the vertical rods): not back in place, but the rods' foam still presses it sideways
    assert all(r["status"] == "squeezed" and r["final_displacement"] > r["hold_distance"] for r in push[4:]), push[4:]
    assert all(r["soft_depth"] >= r["squeeze_depth"] for r in push[4:]), push[4:]
    assert all(r["max_rotation"] == 0.0 for r in rows)          # a ball: rotations are symmetries
    assert rows[0]["hold_distance"] == pytest.approx(0.003, rel=1e-4)   # the 3 mm foam
    assert rows[0]["squeeze_depth"] == pytest.approx(0.0003, rel=1e-4)  # 10 % of it
    # the closed hand presses the ball after every test, held or not: more than 1 mm of the 3 mm foam
    assert all(r["soft_depth"] > 0.001 for r in rows), rows
    conf = confusion(["grasp"], rows)
    assert conf["cage_agreement"] == 1.0 and conf["grasp_agreement"] == 1.0 and not conf["disagreements"]
    assert conf["outcome_per_candidate"] == ["squeezed"] and conf["grasp_squeezed"] == 1


def test_fig15_opened_is_not_caged_and_falls_out():
    """At 96 mm the ball drops out between the prongs under gravity along −z (the fingers' direction):
    it slides through the prongs' foam and has left the hand (no point of it in the hand's box) after
    about 1.1 s of a 1.5 s drop."""
    open_ = load_scene(FIG15, ["hand.params.width=0.096"])
    spec = VerifySpec(backend="mujoco", tests=("drop",), drop_time=1.5, recovery_time=0.1, recovery_periods=0.0)
    rows = verify([open_], spec)
    assert rows[5]["status"] == "escaped" and np.allclose(rows[5]["direction_vector"], [0, 0, -1]), rows[5]
    assert rows[5]["escape_time"] < spec.drop_time
    assert not any(r["status"] == "escaped" for r in rows[:5])
    conf = confusion(["not_caged"], rows)
    assert conf["cage_agreement"] == 1.0 and conf["not_caged_escaped"] == 1


def test_fig13_dumbbell_stays_linked_under_the_random_moves():
    """Fig. 13's dumbbell hooked through the U gripper's slot, moved along the three random paths
    (5 cm, up to 90° per 0.5 s segment) and shaken: it never escapes, and in the first path (the one
    the kinematic hand base of the earlier model lost it in) the object is never faster than 1 m/s
    (the hand's own points move up to about 0.5 m/s), no rigid contact is deeper than 0.5 mm and the
    U fingers' slides stay within 1 mm of their targets. With a mocap base carrying the rods directly
    (no velocity in the contacts) the rods sank 4.1 mm into the bar, the slides opened 3.4 mm and the
    bar left through the prong tips' gap, then fell at up to 11 m/s under its weight."""
    import mujoco

    from cagejax.sim.verify import prepare_simulations
    scene = load_scene("configs/fig13_dumbbell_u_gripper.yaml")
    spec = VerifySpec(backend="mujoco", tests=("move",))
    models, infos, _, env, _ = prepare_simulations([scene], spec)
    m, info = models[0], infos[0]
    e = {k: v[:1] for k, v in env.items()}
    d = mujoco.MjData(m)
    d.qpos[:] = e["qpos0"][0]
    rigid = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in info["rigid_geoms"]}
    speed = depth = slide = 0.0
    for _ in range(int(np.ceil(e["t_end"][0] / spec.dt))):
        inp = protocol.inputs(np.array([d.time]), e, spec, np)
        d.ctrl[:] = inp["ctrl"][0]
        d.xfrc_applied[info["object_body_id"], :3] = inp["force"][0]
        d.mocap_pos[0], d.mocap_quat[0] = inp["mocap_pos"][0], inp["mocap_quat"][0]
        mujoco.mj_step(m, d)
        speed = max(speed, float(np.linalg.norm(d.qvel[info["qvel_object"][:3]])))
        depth = max([depth] + [-c.dist for c in d.contact[:d.ncon] if c.geom1 in rigid or c.geom2 in rigid])
        if d.time > e["t0"][0]:
            slide = max(slide, float(np.abs(d.qpos[info["qpos_joints"]] - info["ctrl_closed"]).max()))
    assert np.all(np.isfinite(d.qpos))
    assert speed < 1.0 and depth < 5e-4 and slide < 1e-3, (speed, depth, slide)
    rows = verify([scene], spec.replace(tests=("shake", "move")))
    assert all(r["status"] in ("held", "squeezed") for r in rows), rows
    assert max(r["max_displacement"] for r in rows) < 0.02, rows


def test_solid_cylinder_in_the_four_finger_u_gripper_holds_under_its_weight():
    """A non-sphere scene from the example shapes: the solid cylinder (20 mm radius, 50 mm tall, an
    N-gon prism in the model) upright in a four-finger U gripper whose stems and side fingers stand
    25.5 mm from its axis (1.5 mm of rigid clearance, into 3 mm of foam): held under its weight along
    all six axes, with rotations measured up to its symmetry (turns about its axis do not count)."""
    from examples3d import SHAPES
    hand = HANDS_3D["u_gripper"].from_params({"fingers": 4, "width": 0.051, "finger_length": 0.062,
                                               "u_span": 0.02, "prong_length": 0.02, "link_radius": 0.004,
                                               "soft_radius": 0.007, "side_offset": 0.0255})
    cyl = SHAPES_3D["solid_cylinder"].from_params(SHAPES["solid_cylinder"])
    scene = Scene3D(shape=cyl, pose=(0.0, 0.0, -0.031, 1.0, 0.0, 0.0, 0.0), hand=hand, name="cylinder_u4")
    rows = verify([scene], VerifySpec(backend="mujoco", tests=("drop",)))
    assert [r["status"] for r in rows] == ["held"] * 6, rows
    assert all(r["max_displacement"] < 1e-3 and r["max_rotation"] < math.radians(1) for r in rows), rows


def _box_cage(soft=0.004):
    """A closed cubic box (inner half-size 30 mm, 4 mm plates) with a soft floor: boxes only, the pairs
    MJX compiles fastest (sphere-box)."""
    A, w = 0.03, 0.004
    m, h = A + w / 2, A + w
    rigid = []
    for axis in (0, 1, 2):
        for sign in (1, -1):
            c, hs = [0.0, 0.0, 0.0], [h, h, h]
            c[axis], hs[axis] = sign * m, w / 2
            rigid.append({"box": {"center": c, "half_size": hs}})
    softs = [{"box": {"center": [0, 0, -(A - soft / 2)], "half_size": [A, A, soft / 2]}}]
    return HANDS_3D["primitives"].from_params({"rigid": rigid, "soft": softs})


def test_mjx_agrees_with_classic_on_a_3d_model():
    """Same 3D model, same protocol (drop along the six axes, one shake of the hand base): MJX and
    classic MuJoCo give the same statuses and displacements within 0.3 mm."""
    pytest.importorskip("mujoco.mjx")
    ball = SHAPES_3D["sphere"].from_params({"radius": 0.012})
    scene = Scene3D(shape=ball, pose=(0.0, 0.0, -0.014, 1.0, 0.0, 0.0, 0.0), hand=_box_cage(), name="box_cage")
    spec = VerifySpec(tests=("drop", "shake"), shake_directions=1, drop_time=0.25, shake_time=0.25,
                      recovery_time=0.1, recovery_periods=0.0, close_time=0.05, settle_time=0.05)
    classic = verify([scene], spec.replace(backend="mujoco"))
    mjx = verify([scene], spec.replace(backend="mjx"))
    assert [r["status"] for r in mjx] == [r["status"] for r in classic], (classic, mjx)
    for a, b in zip(classic, mjx):
        assert abs(a["max_displacement"] - b["max_displacement"]) < 3e-4, (a, b)
        assert abs(a["final_displacement"] - b["final_displacement"]) < 3e-4, (a, b)
    # the drops moved the ball to the walls (the check can fail): 30 - 12 - 14 mm along +z
    assert classic[4]["max_displacement"] > 0.01


def test_rotation_is_measured_up_to_the_symmetry():
    """A torus (revolution, flip) turned about its axis has not rotated; tilted by 30° it has, and a
    half turn about a horizontal axis is a symmetry; a cuboid's half turn is one too, a quarter turn not."""
    def angle(sym, q_ref, q):
        kind, group = protocol._symmetry(sym)
        env = {"ctrl_closed": np.zeros((1, 1)), "sym_kind": np.array([float(kind)]), "sym_group": group[None]}
        return float(protocol.rotation_between(np.asarray([q_ref], float), np.asarray([q], float), env, np)[0])

    def rz(a, axis=(0, 0, 1)):
        return [math.cos(a / 2), *(math.sin(a / 2) * np.asarray(axis, float))]
    torus = SHAPES_3D["torus"].from_params({"major_radius": 0.03, "minor_radius": 0.008}).symmetry()
    assert angle(torus, rz(0.0), rz(1.0)) == pytest.approx(0.0, abs=1e-6)
    assert angle(torus, rz(0.2), rz(math.radians(30), (1, 0, 0))) == pytest.approx(math.radians(30), abs=1e-6)
    assert angle(torus, rz(0.0), rz(math.pi, (0, 1, 0))) == pytest.approx(0.0, abs=1e-6)
    cuboid = SHAPES_3D["cuboid"].from_params({"size": [0.03, 0.04, 0.05]}).symmetry()
    assert angle(cuboid, rz(0.0), rz(math.pi, (1, 0, 0))) == pytest.approx(0.0, abs=1e-6)
    assert angle(cuboid, rz(0.0), rz(math.pi / 2)) == pytest.approx(math.pi / 2, abs=1e-6)
    assert angle("all", rz(0.0), rz(2.0, (1, 1, 0))) == 0.0


def test_3d_tests_and_errors():
    scene = load_scene(FIG15)
    with pytest.raises(ParamError, match="transport"):
        verify([scene], VerifySpec(backend="mujoco", tests=("transport",)))
    two_d = load_scene("configs/fig4_cross_parallel_gripper.yaml")
    with pytest.raises(ParamError, match="move"):
        verify([two_d], VerifySpec(backend="mujoco", tests=("move",)))
    with pytest.raises(ValueError, match="2D or all 3D"):
        verify([scene, two_d], VerifySpec(backend="mujoco"))
    assert protocol.default_tests("u_gripper", 3) == ("drop", "push", "shake", "move")
    assert protocol.default_tests("finger_hand", 3) == ("drop", "push", "shake")
    # the random moves are seeded: same seed, same paths; within the distance and angle asked
    spec = VerifySpec()
    a, b = protocol.move_paths(spec), protocol.move_paths(spec)
    np.testing.assert_array_equal(a[0], b[0])
    assert np.linalg.norm(a[0], axis=-1).max() <= spec.move_distance
    assert np.linalg.norm(a[1], axis=-1).max() <= spec.move_angle
    assert not np.array_equal(a[0], protocol.move_paths(spec.replace(shake_seed=1))[0])


def test_mjx_refuses_an_unsupported_pair_by_name():
    pytest.importorskip("mujoco.mjx")
    import mujoco
    from cagejax.sim.backends import check_mjx_pairs
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom name="plate" type="box" size=".1 .1 .01"/><body><freejoint/>'
        '<geom name="can" type="cylinder" size=".02 .05"/></body></worldbody></mujoco>')
    with pytest.raises(ValueError, match=r"plate \(box\) - can \(cylinder\)"):
        check_mjx_pairs([m])
