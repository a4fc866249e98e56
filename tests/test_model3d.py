"""MJCF of 3D scenes (cagejax.sim.model3d): every shape and hand loads, the geoms are where the geometry
says, no rigid penetration at a clear pose, servos hold the joints, and classic MuJoCo agrees with the
closed-form shell oracle (docs/oracles.md): a sphere in a closed shell stays under gravity along ±x, ±y,
±z, through a hole wider than its diameter it falls out along the hole's axis."""

from __future__ import annotations

import math

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from cagejax.hands3d import HANDS_3D
from cagejax.shapes3d import SHAPES_3D
from cagejax.shapes3d.base import DEFAULT_DEVIATION
from cagejax.sim.model3d import HAND_BODY, HAND_TARGET, build_model_3d
from cagejax.sim.spec import VerifySpec
from cagejax.spec import ParamError
from examples3d import SHAPES    # the tests folder is on sys.path

PRIMITIVES = {"rigid": [{"box": {"center": [0, 0, -0.1], "half_size": [0.05, 0.05, 0.01],
                                 "quat": [0.9659258, 0, 0, 0.2588190]}},
                        {"sphere": {"center": [0, 0.08, 0], "radius": 0.01}},
                        {"capsule": {"from": [0, -0.08, 0], "to": [0, -0.08, 0.04], "radius": 0.006}},
                        {"cylinder": {"from": [0.1, 0, 0], "to": [0.1, 0.02, 0.05], "radius": 0.01}},
                        {"torus": {"center": [0, 0, 0.1], "axis": [1, 0, 1], "major_radius": 0.03,
                                   "minor_radius": 0.004}}],
              "soft": [{"box": {"center": [0, 0, -0.085], "half_size": [0.04, 0.04, 0.005]}},
                       {"cylinder": {"from": [0.1, 0, 0], "to": [0.1, 0.02, 0.05], "radius": 0.014}}]}
HANDS = {"finger_hand": {"theta1": 0.5, "theta2": 0.7}, "u_gripper": {"width": 0.05, "fingers": 4},
         "primitives": PRIMITIVES}
MJX_TYPES = {int(t) for t in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX,
                                 mujoco.mjtGeom.mjGEOM_MESH)}


def _shell(A=0.03, w=0.004, a=0.022, s=0.0):
    """A closed cubic shell of rigid plates (inner half-size A, wall w) with a square hole of side a
    in its +z wall (optionally a soft floor s thick)."""
    m, h = A + w / 2, A + w
    rigid = [{"box": {"center": [0, 0, -m], "half_size": [h, h, w / 2]}}]
    for axis in (0, 1):
        for sign in (1, -1):
            c, hs = [0.0, 0.0, 0.0], [h, h, h]
            c[axis], hs[axis] = sign * m, w / 2
            rigid.append({"box": {"center": c, "half_size": hs}})
    f = (h - a / 2) / 2
    rigid += [{"box": {"center": [sx * (a / 2 + f), 0, m], "half_size": [f, h, w / 2]}} for sx in (1, -1)]
    rigid += [{"box": {"center": [0, sy * (a / 2 + f), m], "half_size": [a / 2, f, w / 2]}} for sy in (1, -1)]
    soft = [{"box": {"center": [0, 0, -(A - s / 2)], "half_size": [A, A, s / 2]}}] if s else []
    return HANDS_3D["primitives"].from_params({"rigid": rigid, "soft": soft})


def _birdcage(n=3, rho=0.05, r=0.01, s=0.005, H=0.06):
    rigid = [{"cylinder": {"from": [0, 0, z], "to": [0, 0, z + dz], "radius": rho + 2 * r}}
             for z, dz in ((-H / 2, -0.005), (H / 2, 0.005))]
    posts = [[rho * math.cos(2 * math.pi * i / n + math.pi / 2), rho * math.sin(2 * math.pi * i / n + math.pi / 2)]
             for i in range(n)]
    rigid += [{"capsule": {"from": [x, y, -H / 2], "to": [x, y, H / 2], "radius": r}} for x, y in posts]
    soft = [{"capsule": {"from": [x, y, -H / 2], "to": [x, y, H / 2], "radius": r + s}} for x, y in posts]
    return HANDS_3D["primitives"].from_params({"rigid": rigid, "soft": soft})


def _load(xml):
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "grasp"))
    mujoco.mj_forward(m, d)
    return m, d


def _geom_type(m, name):
    return m.geom_type[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)]


def _mesh_world_vertices(m, d, gid):
    mid = m.geom_dataid[gid]
    v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    return v @ d.geom_xmat[gid].reshape(3, 3).T + d.geom_xpos[gid]


def _rigid_penetration(m, d, rigid_names):
    """The deepest penetration (m, >= 0) of any object-rigid contact."""
    ids = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in rigid_names}
    depth = [-c.dist for c in d.contact[:d.ncon] if c.geom1 in ids or c.geom2 in ids]
    return max([0.0, *depth])


@pytest.mark.parametrize("hand_name", sorted(HANDS))
def test_every_shape_and_hand_loads(hand_name):
    hand = HANDS_3D[hand_name].from_params(HANDS[hand_name])
    assert set(SHAPES) == set(SHAPES_3D)
    actuators = {"finger_hand": 6, "u_gripper": 2, "primitives": 0}[hand_name]
    for name, params in SHAPES.items():
        shape = SHAPES_3D[name].from_params(params)
        xml, info = build_model_3d(shape, hand, [0.0, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0])
        m, d = _load(xml)
        assert m.nu == actuators == len(info["actuators"]) and m.nmocap == 1
        assert m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HAND_TARGET)] == 0
        # the object and the hand base are free bodies, the base welded to the mocap target
        hand_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HAND_BODY)
        assert m.body_mocapid[hand_body] == -1 and m.body_gravcomp[hand_body] == 1.0
        assert m.jnt_type[0] == m.jnt_type[1] == mujoco.mjtJoint.mjJNT_FREE and m.nq == 14 + actuators
        assert m.neq == 1 and m.eq_type[0] == mujoco.mjtEq.mjEQ_WELD
        np.testing.assert_array_equal(info["qpos_hand"], np.arange(7, 14))
        # the decomposition's deviation as the shape states it; mass from the exact volume
        assert info["deviation"] == shape.decomposition(DEFAULT_DEVIATION).deviation
        assert info["hand_deviation"] <= DEFAULT_DEVIATION
        obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
        assert m.body_mass[obj] == pytest.approx(1000.0 * shape.volume(), rel=1e-6)
        np.testing.assert_allclose(m.opt.gravity, [0, 0, -9.81])
        # only geoms MJX collides with one another (no cylinders, no ellipsoids)
        for g in info["object_geoms"] + info["rigid_geoms"] + info["soft_geoms"]:
            assert int(_geom_type(m, g)) in MJX_TYPES, g


def test_mjx_collides_every_pair_of_the_types_used():
    cd = pytest.importorskip("mujoco.mjx._src.collision_driver")
    from mujoco.mjx._src.types import GeomType
    types = sorted(int(t) for t in MJX_TYPES)
    for a in types:
        for b in types:
            if a <= b:
                assert cd.has_collision_fn(GeomType(a), GeomType(b)), (a, b)


def _part_sdf_min_abs(parts, v):
    """For each point, min over the parts of |its exact SDF|: 0 on some part's surface."""
    each = np.asarray(parts.sdf_each(jnp.asarray(v, jnp.float32)))
    return np.min(np.abs(np.where(np.isfinite(each), each, 1e9)), -1)


@pytest.mark.parametrize("hand_name", sorted(HANDS))
def test_geoms_are_where_the_geometry_says(hand_name):
    hand = HANDS_3D[hand_name].from_params(HANDS[hand_name])
    shape = SHAPES_3D["hollow_cylinder"].from_params(SHAPES["hollow_cylinder"])
    quat = np.array([0.9, 0.3, -0.2, 0.25]) / np.linalg.norm([0.9, 0.3, -0.2, 0.25])
    pos = np.array([0.01, -0.02, 0.3])
    xml, info = build_model_3d(shape, hand, pos, quat)
    m, d = _load(xml)
    rigid, soft = hand.rigid_parts(), hand.soft_parts()
    for which, parts in (("rigid", rigid), ("soft", soft)):
        boxes = np.asarray(parts.boxes)[np.asarray(parts.box_active)]
        for name in info[f"{which}_geoms"]:
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
            if m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_MESH:          # prism vertices on the cylinder
                assert _part_sdf_min_abs(parts, _mesh_world_vertices(m, d, gid)).max() < 2e-6, name
            elif m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX:          # a box of the parts, in place
                k = np.argmin(np.linalg.norm(boxes[:, :3] - d.geom_xpos[gid], axis=1))
                np.testing.assert_allclose(d.geom_xpos[gid], boxes[k, :3], atol=1e-6)
                np.testing.assert_allclose(m.geom_size[gid], boxes[k, 3:6], atol=1e-7)
                rot = np.zeros(9)
                mujoco.mju_quat2Mat(rot, boxes[k, 6:10].astype(np.float64))
                np.testing.assert_allclose(d.geom_xmat[gid], rot, atol=1e-6)
            else:                                                       # sphere / capsule: its ends on
                r = m.geom_size[gid, 0]                                 # a part's skeleton, radius r
                ax = d.geom_xmat[gid].reshape(3, 3)[:, 2] * m.geom_size[gid, 1]
                tol = info["hand_deviation"] if "torus" in name else 0.0   # the torus's polygon
                for c in (d.geom_xpos[gid] + ax, d.geom_xpos[gid] - ax):
                    assert abs(float(parts.sdf(jnp.asarray(c, jnp.float32))) + r) <= tol + 2e-6, name
    # the object: at its pose, its mesh pieces within the stated deviation of the shape's surface
    np.testing.assert_allclose(d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")], pos, atol=1e-9)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    for name in info["object_geoms"]:
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        local = (_mesh_world_vertices(m, d, gid) - pos) @ rot.reshape(3, 3)
        err = np.abs(np.asarray(shape.sdf(jnp.asarray(local, jnp.float32))))
        assert err.max() <= info["deviation"] + 1e-6


def test_object_mass_and_inertia():
    spec = VerifySpec(density=2000.0)
    hand = _shell()
    r = 0.012
    ball = SHAPES_3D["sphere"].from_params({"radius": r})
    _, info = build_model_3d(ball, hand, [0, 0, 0], [1, 0, 0, 0], spec)
    m = 2000.0 * ball.volume()
    assert m == pytest.approx(2000.0 * 4 / 3 * math.pi * r ** 3, rel=1e-6)
    assert info["mass"] == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(info["inertia"], np.eye(3) * 0.4 * m * r * r, rtol=0.03, atol=1e-12)
    np.testing.assert_allclose(info["com"], 0.0, atol=1e-6)
    sx, sy, sz = 0.02, 0.03, 0.05
    _, info = build_model_3d(SHAPES_3D["cuboid"].from_params({"size": [sx, sy, sz]}), hand, [0, 0, 0],
                             [1, 0, 0, 0], spec)
    m = 2000.0 * sx * sy * sz
    np.testing.assert_allclose(np.diag(info["inertia"]), m / 12 * np.array([sy * sy + sz * sz, sx * sx + sz * sz,
                                                                             sx * sx + sy * sy]), rtol=0.02)
    # the torus's capsule polygon overlaps itself: its mass is the torus's, not the geoms' sum
    tor = SHAPES_3D["torus"].from_params({"major_radius": 0.03, "minor_radius": 0.008})
    xml, info = build_model_3d(tor, hand, [0, 0, 0], [1, 0, 0, 0], spec)
    assert info["mass"] == pytest.approx(2000.0 * 2 * math.pi ** 2 * 0.03 * 0.008 ** 2, rel=1e-6)
    big, small = 0.03, 0.008                       # I_zz = m (R² + 3r²/4) for a solid torus
    assert info["inertia"][2, 2] == pytest.approx(info["mass"] * (big ** 2 + 0.75 * small ** 2), rel=0.02)


def test_bad_pose_names_the_key():
    shape = SHAPES_3D["sphere"].from_params({"radius": 0.01})
    with pytest.raises(ParamError, match="pose.quat"):
        build_model_3d(shape, _shell(), [0, 0, 0], [0, 0, 0, 0])
    with pytest.raises(ParamError, match="pose.pos"):
        build_model_3d(shape, _shell(), [0, 0], [1, 0, 0, 0])


def test_no_rigid_penetration_at_a_clear_pose():
    """A sphere inside a closed three-finger hand and one in the birdcage: clear of the rigid parts
    (its radius below the rigid SDF at its centre), so no rigid contact penetrates; pushed into a
    link, one does (the check can fail)."""
    hand = HANDS_3D["finger_hand"].from_params({"theta1": 0.6, "theta2": 1.0})
    centre = np.array([0.0, 0.0, 0.05])
    clear = float(hand.rigid_parts().sdf(jnp.asarray(centre, jnp.float32)))
    assert clear > 0.02
    for h, c, r in ((hand, centre, clear - 1e-3), (_birdcage(), np.zeros(3), 0.028)):
        xml, info = build_model_3d(SHAPES_3D["sphere"].from_params({"radius": r}), h, c, [1, 0, 0, 0])
        m, d = _load(xml)
        assert _rigid_penetration(m, d, info["rigid_geoms"]) == 0.0
    xml, info = build_model_3d(SHAPES_3D["sphere"].from_params({"radius": clear + 2e-3}), hand, centre, [1, 0, 0, 0])
    m, d = _load(xml)
    assert _rigid_penetration(m, d, info["rigid_geoms"]) > 1e-3


def _run(m, d, steps):
    for _ in range(steps):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))


@pytest.mark.parametrize("gravity", [(0, 0, -1), (1, 0, 0)])
def test_servos_hold_the_joints_under_gravity(gravity):
    """0.5 s of classic MuJoCo with the fingers' own weight on the servos: the finger hand's angles
    stay within 1.5° of theta1 / theta2, the U gripper's slides within 0.5 mm of the width (the
    static sag of a 40 Hz servo is g/ω² = 0.16 mm)."""
    ball = SHAPES_3D["sphere"].from_params({"radius": 0.01})
    for name, params, tol in (("finger_hand", {"theta1": 0.5, "theta2": 0.8}, math.radians(1.5)),
                              ("u_gripper", {"width": 0.06}, 5e-4)):
        hand = HANDS_3D[name].from_params(params)
        xml, info = build_model_3d(ball, hand, [0.0, 0.0, 1.0], [1, 0, 0, 0], gravity_direction=gravity)
        m, d = _load(xml)
        target = info["ctrl_closed"]
        np.testing.assert_allclose(d.qpos[info["qpos_joints"]], target, atol=1e-12)
        np.testing.assert_allclose(d.ctrl, target, atol=1e-12)
        _run(m, d, 250)
        err = np.abs(d.qpos[info["qpos_joints"]] - target)
        assert err.max() < tol, (name, err)
        assert err.max() > 0 or name == "u_gripper"          # gravity does load the finger joints
    # without the servos the fingers fall: the criterion can fail
    hand = HANDS_3D["finger_hand"].from_params({"theta1": 0.5, "theta2": 0.8})
    xml, info = build_model_3d(ball, hand, [0.0, 0.0, 1.0], [1, 0, 0, 0], gravity_direction=gravity)
    m, d = _load(xml)
    m.actuator_gainprm[:, 0] = 0.0
    m.actuator_biasprm[:, 1] = 0.0
    _run(m, d, 250)
    assert np.abs(d.qpos[info["qpos_joints"]] - info["ctrl_closed"]).max() > 3 * math.radians(1.5)


A, W, R = 0.03, 0.004, 0.012


@pytest.mark.parametrize("axis,sign", [(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)])
def test_sphere_stays_in_the_closed_shell(axis, sign):
    """Hole a = 0.022 < 2R in the +z wall (caged): under gravity along each axis the sphere falls
    onto the wall, or into the hole's rim where it sits at A − √(R² − (a/2)²), and stays."""
    a = 0.022
    g = np.zeros(3)
    g[axis] = sign
    xml, info = build_model_3d(SHAPES_3D["sphere"].from_params({"radius": R}), _shell(A, W, a), [0, 0, 0],
                               [1, 0, 0, 0], gravity_direction=g)
    m, d = _load(xml)
    _run(m, d, 200)
    c = d.qpos[info["qpos_object"][:3]]
    rest = A - math.sqrt(R * R - a * a / 4) if (axis, sign) == (2, 1) else A - R
    assert float(np.dot(c, g)) == pytest.approx(rest, abs=1e-3)
    assert np.abs(c).max() < A
    assert np.linalg.norm(d.qvel[info["qvel_object"][:3]]) < 0.05


def test_sphere_escapes_the_open_shell_along_the_hole_axis():
    """Hole a = 0.026 > 2R (not caged): under gravity along the hole's axis the sphere falls out
    through it, along the axis; under gravity along −z it stays."""
    a = 0.026
    ball = SHAPES_3D["sphere"].from_params({"radius": R})
    xml, info = build_model_3d(ball, _shell(A, W, a), [0.0005, -0.0005, 0], [1, 0, 0, 0], gravity_direction=(0, 0, 1))
    m, d = _load(xml)
    crossing = None
    for _ in range(150):
        mujoco.mj_step(m, d)
        c = d.qpos[info["qpos_object"][:3]].copy()
        if crossing is None and c[2] > A + W:            # its centre passes the shell's outer face
            crossing = c
    assert crossing is not None and np.abs(crossing[:2]).max() < a / 2 - R / 2   # through the hole
    assert c[2] > info["region"][1, 2] + R                                     # and out of the hand
    xml, info = build_model_3d(ball, _shell(A, W, a), [0.001, -0.001, 0], [1, 0, 0, 0])
    m, d = _load(xml)
    _run(m, d, 150)
    assert d.qpos[info["qpos_object"][2]] == pytest.approx(-(A - R), abs=1e-3)


def test_soft_pad_sinks_by_the_foam_model():
    """A 0.16 kg cuboid resting on a soft pad 6 mm thick on a rigid plate comes to rest where it has
    sunk by its weight over the pad's face stiffness (pad_modulus · pad_area / t = 1000 N/m: 1.6 mm);
    a ball (one contact point instead of a face's four) at four times it. Sunk relative to the hand
    base (a free body welded to its mocap target, which gives way by about a micrometre); 6 s of
    classic MuJoCo, over five of the heavily damped pad's time constants (c/k about 1 s)."""
    t = 0.006
    hand = HANDS_3D["primitives"].from_params(
        {"rigid": [{"box": {"center": [0, 0, -0.005], "half_size": [0.05, 0.05, 0.005]}}],
         "soft": [{"box": {"center": [0, 0, t / 2 - 0.005], "half_size": [0.04, 0.04, t / 2 + 0.005]}}]})
    spec = VerifySpec(density=5000.0)
    for shape, half, points in ((SHAPES_3D["cuboid"].from_params({"size": [0.04, 0.04, 0.02]}), 0.01, 4),
                                (SHAPES_3D["sphere"].from_params({"radius": 0.0124}), 0.0124, 1)):
        xml, info = build_model_3d(shape, hand, [0.0, 0.0, t + half], [1, 0, 0, 0], spec)
        assert info["soft_thickness"] == pytest.approx(t, abs=1e-4)
        assert info["pad_stiffness"]["soft_box0"] == pytest.approx(1000.0, rel=0.02)
        expected = info["weight"] / info["pad_stiffness"]["soft_box0"] * 4 / points
        assert 1e-3 < expected < t
        m, d = _load(xml)
        _run(m, d, 3000)
        assert d.ncon == points
        sink = t + half - (d.qpos[info["qpos_object"][2]] - d.qpos[info["qpos_hand"][2]])
        assert sink == pytest.approx(expected, rel=0.02), (sink, expected)
        assert abs(d.qpos[info["qpos_hand"][2]]) < 1e-5          # the weld holds the hand
        assert np.linalg.norm(d.qvel[info["qvel_object"]]) < 1e-3


def test_the_mocap_target_carries_the_whole_hand():
    """Moving and turning the mocap target moves every hand body rigidly (the protocol's "gripper moved
    at random"): the hand base, welded to it, follows it within 0.1 mm once it has settled, and the
    fingers with it; the object is not attached."""
    hand = HANDS_3D["u_gripper"].from_params({"width": 0.06})
    xml, info = build_model_3d(SHAPES_3D["sphere"].from_params({"radius": 0.01}), hand, [0, 0, 1.0], [1, 0, 0, 0],
                               gravity_direction=None)
    m, d = _load(xml)
    before = d.xpos.copy()
    shift, quat = np.array([0.01, -0.02, 0.03]), np.array([math.cos(0.3), 0, 0, math.sin(0.3)])
    d.mocap_pos[0], d.mocap_quat[0] = shift, quat
    _run(m, d, 150)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    for name in ("hand", "finger_right", "finger_left"):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(d.xpos[b], rot.reshape(3, 3) @ before[b] + shift, atol=1e-4)
    np.testing.assert_allclose(d.qpos[info["qpos_hand"]], [*shift, *quat], atol=1e-4)
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
    np.testing.assert_allclose(d.xpos[obj], before[obj], atol=1e-12)


def test_the_hand_base_moves_with_the_velocity_of_its_path():
    """The target moved along x at 0.3 m/s (a new pose every step, as the protocol moves it): the
    base follows at that velocity, so the contacts see the hand's motion (a mocap body carrying the
    geoms would have none: MuJoCo gives mocap bodies no velocity), and lags the path by about
    2 × base_timeconst × the speed (2.4 mm here, 8 ms): the weld's critically damped follower at
    2 ms steps, with the target set to the path's pose when each step starts."""
    hand = HANDS_3D["u_gripper"].from_params({"width": 0.06})
    spec = VerifySpec()
    xml, info = build_model_3d(SHAPES_3D["sphere"].from_params({"radius": 0.01}), hand, [0, 0, 1.0], [1, 0, 0, 0],
                               spec, gravity_direction=None)
    m, d = _load(xml)
    v = 0.3
    for _ in range(150):
        d.mocap_pos[0] = [v * d.time, 0.0, 0.0]          # the path's pose when the step starts
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qvel[info["qvel_hand"]], [v, 0, 0, 0, 0, 0], atol=1e-3 * v)
    lag = v * d.time - d.qpos[info["qpos_hand"][0]]
    assert lag == pytest.approx(2 * spec.base_timeconst * v, rel=0.05)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "finger_right")
    assert d.cvel[b][3:] == pytest.approx([v, 0, 0], abs=1e-3 * v)      # the fingers move with it


def _model_object_pieces(m, d, pos, rot):
    """The compiled model's object geoms (MuJoCo's own sizes, positions and convex-hull vertices) as
    reference pieces in the object frame (``pos`` / ``rot``: the object body's pose)."""
    import surface3d as ref

    from test_shapes3d import _hull_piece
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
    pieces = []
    for gid in np.nonzero(m.geom_bodyid == obj)[0]:
        c = (d.geom_xpos[gid] - pos) @ rot
        frame = rot.T @ d.geom_xmat[gid].reshape(3, 3)
        size, t = m.geom_size[gid], m.geom_type[gid]
        if t == mujoco.mjtGeom.mjGEOM_SPHERE:
            pieces.append(ref.sphere(c, size[0]))
        elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = frame[:, 2] * size[1]
            pieces += ref.capsule(c - half, c + half, size[0])
        elif t == mujoco.mjtGeom.mjGEOM_BOX:
            pieces.append(ref.box(c, size, frame))
        else:
            assert t == mujoco.mjtGeom.mjGEOM_MESH, t
            pieces.append(_hull_piece((_mesh_world_vertices(m, d, gid) - pos) @ rot))
    # MuJoCo stores mesh vertices in float32 (nm off): two sector prisms' shared face would count as
    # boundary, so membership is taken 10 nm generously (a piece's pieces keep one test)
    fat = {}
    for q in pieces:
        if id(q.inside) not in fat:
            f = q.inside
            moves = np.concatenate([np.zeros((1, 3)), np.eye(3), -np.eye(3)]) * 1e-8
            fat[id(q.inside)] = lambda x, f=f, moves=moves: np.any([f(x + v) for v in moves], axis=0)
    return [ref.Piece(q.sample, fat[id(q.inside)], q.area) for q in pieces]


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_model_surface_within_the_stated_deviation_of_the_sdf(name):
    """Each shape's model (the MJCF as MuJoCo compiles it, at a turned pose): points sampled on the
    boundary of its geoms' union, taken back to the object frame, are within the stated deviation
    ``info["deviation"]`` of the shape's surface (|SDF| of the shape, float32 allowance 2 µm); the
    bound is not vacuous (polygons attain most of it). docs/physics.md lists the values."""
    import surface3d as ref
    shape = SHAPES_3D[name].from_params(SHAPES[name])
    quat = np.array([0.8, -0.2, 0.5, 0.25]) / np.linalg.norm([0.8, -0.2, 0.5, 0.25])
    pos = np.array([0.01, 0.02, -0.03])
    xml, info = build_model_3d(shape, _shell(0.2, 0.01, 0.05), pos, quat)
    assert info["deviation"] <= DEFAULT_DEVIATION
    m, d = _load(xml)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    pieces = _model_object_pieces(m, d, pos, rot.reshape(3, 3))
    surf = ref.union_surface(pieces, 30_000, np.random.default_rng(3), tol=1e-7)
    err = np.abs(np.asarray(shape.sdf(jnp.asarray(surf, jnp.float32)), np.float64))
    assert err.max() <= info["deviation"] + 2e-6, f"{name}: model surface {err.max():.2e} m off, " \
                                                  f"stated {info['deviation']:.2e}"
    if info["deviation"] > 0:
        assert err.max() >= (0.05 if name == "ellipsoid" else 0.5) * info["deviation"], (name, err.max())
