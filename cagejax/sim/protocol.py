"""The verification protocol, written once for both backends (docs/physics.md).

An *environment* is one candidate × test × direction. Its parameters (:func:`environments`) are plain
arrays; :func:`inputs` gives the actuator targets, the external force on the object and (3D) the pose
of the hand base's mocap target at time ``t``, and :func:`update` folds one simulated state into the running
outcome. Both take the array module ``xp`` (``numpy`` for classic MuJoCo, ``jax.numpy`` for MJX), so
the two backends run the same formulas. All arrays carry a leading batch axis (environments). SI
units throughout.

One protocol for 2D and 3D scenes: the dimension comes from the models' ``info["dimension"]`` (2 when
absent) and only three things depend on it: the load directions (:func:`test_vectors`), how the hand
is driven (2D: anchors on actuated slides, :func:`controls`; 3D: joint servos plus a base welded to a mocap target,
:func:`controls_3d`) and how the object's pose relative to the hand and its rotation are measured
(:func:`pose_in_hand`, :func:`rotation_between`). Timing, loads, recovery, the tracked measures and
the classification (:func:`update`, :func:`outcome`) are shared.
"""

from __future__ import annotations

import math

import numpy as np

from ..poses import quaternion
from .spec import VerifySpec

ROBOT_TESTS = ("drop", "push", "shake", "transport")
GRIPPER_TESTS = ("drop", "push", "shake")
U_GRIPPER_TESTS = ("drop", "push", "shake", "move")
#: drop / push directions of a 3D scene: ±x, ±y, ±z of the hand frame
AXES_3D = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])
AXIS_NAMES_3D = ("+x", "-x", "+y", "-y", "+z", "-z")


def default_tests(family: str, dimension: int = 2) -> tuple[str, ...]:
    """The tests that apply to a hand family: transport for mobile robots (2D), the random move of the
    gripper for 3D U grippers."""
    if dimension == 3:
        return U_GRIPPER_TESTS if family == "u_gripper" else GRIPPER_TESTS
    return ROBOT_TESTS if family == "disc_robots" else GRIPPER_TESTS


def allowed_tests(family: str, dimension: int = 2) -> tuple[str, ...]:
    """Every test a scene of ``family`` in ``dimension`` may run (the defaults)."""
    return default_tests(family, dimension)


def shake_directions(spec: VerifySpec) -> np.ndarray:
    """``[k]`` random in-plane angles (rad, hand frame) from ``spec.shake_seed``."""
    return np.random.default_rng(spec.shake_seed).uniform(0.0, 2 * math.pi, spec.shake_directions)


def test_directions(test: str, spec: VerifySpec) -> np.ndarray:
    """Direction angles (rad, hand frame) of a test: the ``directions`` evenly spaced ones for drop and
    push, the random ones for shake, one (the formation's +x axis) for transport."""
    if test in ("drop", "push"):
        return 2 * math.pi * np.arange(spec.directions) / spec.directions
    if test == "shake":
        return shake_directions(spec)
    return np.zeros(1)


def test_vectors(test: str, spec: VerifySpec, dimension: int = 2) -> np.ndarray:
    """Unit direction vectors ``[k, dimension]`` (hand frame) of a test's environments: in 2D
    ``(cos a, sin a)`` of :func:`test_directions`; in 3D the six axes :data:`AXES_3D` for drop and push,
    ``shake_directions`` random directions (uniform on the sphere, seed ``shake_seed``) for shake, and
    for move the direction of each random path's first waypoint (see :func:`move_paths`)."""
    if dimension == 2:
        return np.array([[math.cos(a), math.sin(a)] for a in test_directions(test, spec)])
    if test in ("drop", "push"):
        return AXES_3D.copy()
    if test == "shake":
        v = np.random.default_rng(spec.shake_seed).normal(size=(spec.shake_directions, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)
    if test == "move":
        pos, _ = move_paths(spec)
        first = pos[:, 1]
        return first / np.maximum(np.linalg.norm(first, axis=1, keepdims=True), 1e-12)
    raise ValueError(f"test {test!r} has no 3D directions")


def move_paths(spec: VerifySpec) -> tuple[np.ndarray, np.ndarray]:
    """The random moves of the hand (3D ``move`` test), seeded by ``spec.shake_seed``: waypoint
    positions ``[move_paths, move_waypoints + 1, 3]`` (m) and rotation vectors (axis × angle, rad) of
    the hand base, the first waypoint the start pose (zero). Each later waypoint is a point uniform in
    the ball of radius ``move_distance`` and a rotation about a uniform random axis by an angle
    uniform in ``[0, move_angle]``."""
    rng = np.random.default_rng([spec.shake_seed, 3])
    n, k = spec.move_paths, spec.move_waypoints
    d = rng.normal(size=(n, k, 3))
    d *= (spec.move_distance * rng.uniform(size=(n, k, 1)) ** (1 / 3)) / np.linalg.norm(d, axis=-1, keepdims=True)
    axis = rng.normal(size=(n, k, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    rot = axis * rng.uniform(0.0, spec.move_angle, size=(n, k, 1))
    z = np.zeros((n, 1, 3))
    return np.concatenate([z, d], 1), np.concatenate([z, rot], 1)


def direction_label(row: dict) -> str:
    """A row's direction in words: ``90°`` (2D, hand frame), ``+x`` ... (3D drop / push), or the test's
    index (3D shake / move, random directions)."""
    if row["test"] == "transport":
        return "transport"
    if math.isfinite(row.get("direction_angle", math.nan)):
        return f"{math.degrees(row['direction_angle']):.0f}°"
    if row["test"] in ("drop", "push"):
        return AXIS_NAMES_3D[row["direction"]]
    return f"#{row['direction']}"


def test_duration(test: str, spec: VerifySpec) -> float:
    return {"drop": spec.drop_time, "push": spec.push_time, "shake": spec.shake_time,
            "transport": spec.transport_time + spec.transport_hold,
            "move": spec.move_waypoints * spec.move_segment_time + spec.move_hold}[test]


def _symmetry(sym) -> tuple[int, np.ndarray]:
    """``(kind, group[G, 4])`` of a 3D shape's rotational symmetry ``sym`` (its ``symmetry()``) for :func:`rotation_between`: kind 3
    every rotation (a ball), 2 / 1 rotations about the object's z axis with / without the half turns
    about horizontal axes, 0 the finite group ``group`` (unit quaternions; the identity alone for an
    asymmetric shape)."""
    if sym == "all":
        return 3, np.array([[1.0, 0, 0, 0]])
    if isinstance(sym, tuple) and len(sym) == 2 and sym[0] == "revolution":
        return (2 if sym[1] else 1), np.array([[1.0, 0, 0, 0]])
    if sym is None:
        return 0, np.array([[1.0, 0, 0, 0]])
    return 0, np.asarray(sym, np.float64).reshape(-1, 4)


def environments(infos: list[dict], tests: tuple[str, ...], spec: VerifySpec) -> tuple[dict, list[dict]]:
    """Parameters of every environment of ``infos`` (one per candidate, from :func:`build_model` or
    :func:`~cagejax.sim.model3d.build_model_3d`; all of one dimension) and its row labels
    ``{candidate, test, direction, direction_angle}``. Arrays (leading axis = environment): ``model``
    (index into ``infos``), ``qpos0``, ``load`` (N, hand frame = world at the start: the constant
    external force on the object during the load phase), ``shake`` (m, the shake's amplitude vector,
    hand frame), ``t0`` / ``t_load_end`` / ``t_end`` (s: start of the test, end of its load phase, end
    of the recovery that follows), ``hold_distance`` (m) / ``hold_angle`` (rad) (the scene's hold
    tolerance, :meth:`VerifySpec.hold_tolerance`), ``region`` (hand frame: 2D the hand's box; 3D the
    hand's box grown by the object's circumradius on every side, the box the origin of an object that
    has a point in the hand's box lies in: a caged object always meets the hand's convex hull, so an
    origin outside it has escaped, while one outside the hand's box alone need not have: fig. 13's
    dumbbell resting with a ball between the rods has its origin 0.1 mm inside it). 2D also:
    ``transport`` (1 or 0), ``anchor_closed``, ``anchor_open``, ``finger_open``. 3D also:
    ``ctrl_closed`` / ``ctrl_open`` (joint targets), ``move`` (1 or 0) with ``move_pos`` /
    ``move_rot`` (the path's waypoints, :func:`move_paths`), ``sym_kind`` / ``sym_group`` (the
    object's symmetry, :func:`_symmetry`). A 3D row's ``direction_angle`` is NaN and
    ``direction_vector`` its unit vector (hand frame)."""
    dims = {int(info.get("dimension", 2)) for info in infos}
    if len(dims) != 1:
        raise ValueError("environments of one verification must share the dimension")
    dim = dims.pop()
    keys = ["model", "qpos0", "load", "shake", "t0", "t_load_end", "t_end", "hold_distance", "hold_angle",
            "squeeze_depth"]
    keys += ["transport"] if dim == 2 else ["move", "move_pos", "move_rot"]
    rows, p = [], {k: [] for k in keys}
    t0 = spec.close_time + spec.settle_time
    if dim == 3:
        mpos, mrot = move_paths(spec)
    for c, info in enumerate(infos):
        for test in tests:
            for k, u in enumerate(test_vectors(test, spec, dim)):
                w = info["weight"]
                if test == "drop":
                    load = w * u
                elif test == "push":
                    load = spec.push_factor * w * u
                elif dim == 2 and test == "shake" and not info["floor"]:
                    g = spec.shake_gravity_angle
                    load = w * np.array([math.cos(g), math.sin(g)])
                elif dim == 3 and test in ("shake", "move"):
                    load = w * np.asarray(info["down"], np.float64)     # the world's gravity
                else:
                    load = np.zeros(dim)
                p["model"].append(c)
                qpos0 = np.array(info["qpos0"], np.float64)
                if dim == 3:                                           # joints start open
                    qpos0[info["qpos_joints"]] = info["ctrl_open"]
                    p["move"].append(1.0 if test == "move" else 0.0)
                    p["move_pos"].append(mpos[k] if test == "move" else np.zeros_like(mpos[0]))
                    p["move_rot"].append(mrot[k] if test == "move" else np.zeros_like(mrot[0]))
                else:
                    p["transport"].append(1.0 if test == "transport" else 0.0)
                p["qpos0"].append(qpos0)
                p["load"].append(load)
                p["shake"].append(spec.shake_amplitude * u if test == "shake" else np.zeros(dim))
                p["t0"].append(t0)
                p["t_load_end"].append(t0 + test_duration(test, spec))
                p["t_end"].append(t0 + test_duration(test, spec) + info["recovery_time"])
                tol_distance, tol_angle = spec.hold_tolerance(info["soft_thickness"], info["circumradius"])
                p["hold_distance"].append(tol_distance)
                p["hold_angle"].append(tol_angle)
                p["squeeze_depth"].append(spec.squeeze_threshold(info["soft_thickness"]))
                if dim == 2:
                    ang = float(test_directions(test, spec)[k])
                    rows.append({"candidate": c, "test": test,
                                 "direction": k if test != "transport" else 0,
                                 "direction_angle": ang})
                else:
                    rows.append({"candidate": c, "test": test, "direction": k, "direction_angle": float("nan"),
                                 "direction_vector": [float(x) for x in u]})
    env = {k: np.asarray(v, np.float64) for k, v in p.items()}
    env["model"] = env["model"].astype(np.int32)
    per_model = ("anchor_closed", "anchor_open", "finger_open", "region") if dim == 2 else \
        ("ctrl_closed", "ctrl_open", "region")
    for k in per_model:
        env[k] = np.stack([np.asarray(infos[m][k], np.float64) for m in env["model"]]).astype(np.float64)
    if dim == 3:
        # a caged object always meets the hand's convex hull, so its origin stays within its
        # circumradius of the hand's box; only beyond that is no point of it in the box
        reach = np.array([float(infos[m]["circumradius"]) for m in env["model"]])
        env["region"] = env["region"] + np.array([-1.0, 1.0])[None, :, None] * reach[:, None, None]
        syms = [_symmetry(info.get("symmetry")) for info in infos]
        g = max(len(grp) for _, grp in syms)
        pad = [np.concatenate([grp, np.repeat(grp[:1], g - len(grp), 0)]) for _, grp in syms]
        env["sym_kind"] = np.array([float(syms[m][0]) for m in env["model"]])
        env["sym_group"] = np.stack([pad[m] for m in env["model"]])
    return env, rows


def _minjerk(s, xp):
    s = xp.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _rot(a, v, xp):
    """Rotate ``v[..., 2]`` by angles ``a[...]`` (broadcast over the trailing axis)."""
    c, s = xp.cos(a)[..., None], xp.sin(a)[..., None]
    return xp.stack([c[..., 0] * v[..., 0] - s[..., 0] * v[..., 1],
                     s[..., 0] * v[..., 0] + c[..., 0] * v[..., 1]], -1)


def controls(t, env: dict, spec: VerifySpec, xp):
    """Actuator targets ``ctrl[B, nu]`` (m: anchor x, y offsets from their closed positions, then the
    finger offsets) and the external force on the object ``force[B, 2]`` (N, world) at times ``t[B]``
    (s), before the step from ``t`` to ``t + dt``. The load acts from ``t0`` to ``t_load_end``; in the
    recovery after it the force is off and the shake's offset stays where the shake ended."""
    o = 1.0 - _minjerk(t / spec.close_time, xp)            # 1 = open, 0 = closed
    tau = t - env["t0"]
    active = ((tau >= 0.0) & (t < env["t_load_end"])).astype(t.dtype)
    tau = xp.clip(tau, 0.0, env["t_load_end"] - env["t0"])
    s = env["shake"] * xp.sin(2 * math.pi * spec.shake_frequency * tau)[:, None]
    u = _minjerk(tau / spec.transport_time, xp) * env["transport"]
    phi = spec.transport_turn * u
    trans = xp.stack([spec.transport_distance * u, xp.zeros_like(u)], -1)
    c = env["anchor_closed"]                               # [B, A, 2]
    target = _rot(phi[:, None], c + o[:, None, None] * env["anchor_open"], xp) + (trans + s)[:, None, :]
    ctrl = xp.concatenate([(target - c).reshape(target.shape[0], -1), o[:, None] * env["finger_open"]], -1)
    force = _rot(phi, env["load"], xp) * active[:, None]
    return ctrl, force


def hand_pose_3d(t, env: dict, spec: VerifySpec, xp):
    """Pose of the hand's path (the mocap target the hand base is welded to, which follows it about
    8 ms behind, see :mod:`cagejax.sim.model3d`) at times ``t[B]`` (s): ``(pos[B, 3] m, quat[B, 4])`` in the world
    (= the hand frame at the start). Shake: ``shake · sin(2π f τ)`` during the load phase, frozen where
    it ended afterwards; move: minimum-jerk segments of ``move_segment_time`` s between the path's
    waypoints (position and rotation vector interpolated), then at rest on the last one; otherwise at
    the origin."""
    tau = xp.clip(t - env["t0"], 0.0, env["t_load_end"] - env["t0"])
    pos = env["shake"] * xp.sin(2 * math.pi * spec.shake_frequency * tau)[:, None]
    k = spec.move_waypoints
    x = xp.clip(tau / spec.move_segment_time, 0.0, float(k))
    seg = xp.clip(xp.floor(x), 0.0, float(k - 1))
    s = _minjerk(x - seg, xp)[:, None]
    i0 = seg.astype(np.int32)[:, None, None]
    wp, wr = env["move_pos"], env["move_rot"]
    p0, p1 = xp.take_along_axis(wp, i0, 1)[:, 0], xp.take_along_axis(wp, i0 + 1, 1)[:, 0]
    r0, r1 = xp.take_along_axis(wr, i0, 1)[:, 0], xp.take_along_axis(wr, i0 + 1, 1)[:, 0]
    m = env["move"][:, None]
    pos = pos + m * (p0 + s * (p1 - p0))
    quat = quaternion.from_rotvec(m * (r0 + s * (r1 - r0)), xp)
    return pos, quat


def controls_3d(t, env: dict, spec: VerifySpec, xp) -> dict:
    """Inputs of 3D environments at times ``t[B]`` (see :func:`inputs`): ``ctrl[B, nu]`` the joint
    targets (rad / m) going from ``ctrl_open`` to ``ctrl_closed`` in ``close_time`` (minimum jerk), then
    held; ``force[B, 3]`` (N, world) the load from ``t0`` to ``t_load_end``; ``mocap_pos`` /
    ``mocap_quat`` the hand base's target (:func:`hand_pose_3d`)."""
    o = 1.0 - _minjerk(t / spec.close_time, xp)
    ctrl = env["ctrl_closed"] + o[:, None] * (env["ctrl_open"] - env["ctrl_closed"])
    tau = t - env["t0"]
    active = ((tau >= 0.0) & (t < env["t_load_end"])).astype(t.dtype)
    pos, quat = hand_pose_3d(t, env, spec, xp)
    return {"ctrl": ctrl, "force": env["load"] * active[:, None], "mocap_pos": pos, "mocap_quat": quat}


def dimension_of(env: dict) -> int:
    """2 or 3: the dimension of the environments ``env`` (from :func:`environments`)."""
    return 3 if "ctrl_closed" in env else 2


def inputs(t, env: dict, spec: VerifySpec, xp) -> dict:
    """What the backends apply before the step from ``t[B]`` to ``t + dt``: ``ctrl``, ``force`` (on the
    object's centre of mass, world, N; 2 or 3 components) and, in 3D, ``mocap_pos`` / ``mocap_quat``."""
    if dimension_of(env) == 3:
        return controls_3d(t, env, spec, xp)
    ctrl, force = controls(t, env, spec, xp)
    return {"ctrl": ctrl, "force": force}


#: an environment's outcomes, best first (see :class:`~cagejax.sim.spec.VerifySpec`)
STATUSES = ("held", "squeezed", "displaced", "escaped", "unstable")
#: the order in which a candidate's outcome is its worst environment's (:func:`worst_status`)
WORST_FIRST = ("escaped", "unstable", "displaced", "squeezed", "held")
#: the outcomes that are the physical counterpart of a geometric ``grasp`` (caged, and the soft
#: parts deformed at every pose of the cage): back in place, or still pressed by the soft parts
GRASP_STATUSES = ("held", "squeezed")


def worst_status(statuses) -> str:
    """The worst of ``statuses`` in the order :data:`WORST_FIRST`; ``unstable`` when there are none
    (nothing was measured)."""
    seen = set(statuses)
    return next((k for k in WORST_FIRST if k in seen), "unstable")


def initial_stats(n: int, xp, dtype=None, dimension: int = 2, nq: int | None = None) -> dict:
    """The running outcome of ``n`` environments before the first step (see :func:`update`);
    ``ref_pos`` / ``ref_rot`` hold the reference pose (2D: x, y and θ; 3D: x, y, z and a quaternion).
    With ``nq`` (the model's qpos size) the state after the recovery is kept too (``final_qpos``), from
    which the backends measure how deep the soft parts still press the object
    (:func:`cagejax.sim.backends.soft_press_depth`)."""
    f = (lambda v, *s: xp.full((n, *s), v)) if dtype is None else (lambda v, *s: xp.full((n, *s), v, dtype))
    stats = {"has_ref": f(0.0), "ref_pos": f(0.0, dimension), "ref_rot": f(0.0, 1 if dimension == 2 else 4),
             "max_displacement": f(0.0),
             "max_rotation": f(0.0), "final_displacement": f(0.0), "final_rotation": f(0.0),
             "exceed_time": f(np.nan), "escape_time": f(np.nan), "unstable": f(0.0), "unstable_time": f(np.nan),
             "outside": f(0.0), "last_t": f(-1.0)}
    if nq is not None:
        stats["final_qpos"] = f(np.nan, int(nq))
    return stats


def hand_frame(anchor_pos, anchor_closed, xp):
    """Hand frame ``(translation[B, 2], angle[B])`` from the anchors' actual positions ``[B, A, 2]``
    and their closed positions in the hand frame (a rigid least-squares fit; one anchor, as the
    gripper's base, gives the translation alone)."""
    ma, mb = anchor_closed.mean(1), anchor_pos.mean(1)
    a, b = anchor_closed - ma[:, None], anchor_pos - mb[:, None]
    cross = (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]).sum(1)
    dot = (a * b).sum((1, 2))
    ang = xp.arctan2(cross, dot + 1e-30)
    return mb - _rot(ang, ma, xp), ang


def pose_in_hand(t, qpos, env: dict, layout: dict, spec: VerifySpec, xp):
    """The object's pose relative to the hand after the step that ended at ``t``: ``(p[B, D] m, r[B, R])``.
    2D: the hand frame fitted to the anchors (:func:`hand_frame`), ``r`` = [θ]; 3D: the hand base's pose
    in ``qpos`` (``layout["qpos_hand"]``, the free body welded to the path), ``r`` the object's
    quaternion in it."""
    ob = layout["qpos_object"]
    if dimension_of(env) == 3:
        hq = layout["qpos_hand"]
        hpos, hquat = qpos[:, hq[:3]], qpos[:, hq[3:7]]
        hquat = hquat / xp.sqrt(xp.sum(hquat * hquat, -1, keepdims=True))
        inv = quaternion.conjugate(hquat, xp)
        p = quaternion.rotate(inv, qpos[:, ob[:3]] - hpos, xp)
        q = qpos[:, ob[3:7]]
        q = q / xp.sqrt(xp.sum(q * q, -1, keepdims=True))
        return p, quaternion.multiply(inv, q, xp)
    anchor = env["anchor_closed"] + qpos[:, layout["qpos_anchor"]]
    trans, ang = hand_frame(anchor, env["anchor_closed"], xp)
    p = _rot(-ang, qpos[:, ob[:2]] - trans, xp)
    return p, (qpos[:, ob[2]] - ang)[:, None]


def rotation_between(ref, r, env: dict, xp):
    """Rotation angle (rad, >= 0) from the reference orientation ``ref`` to ``r`` (as from
    :func:`pose_in_hand`), up to the object's symmetries in 3D: 0 for a ball, the tilt of the
    object's z axis for a solid of revolution (folded to ``[0, π/2]`` with the half turns), the least
    over the finite group otherwise (``2 acos max_g |⟨g, ref⁻¹ r⟩|``)."""
    if dimension_of(env) == 2:
        d = r[:, 0] - ref[:, 0]
        return xp.abs(xp.arctan2(xp.sin(d), xp.cos(d)))
    delta = quaternion.multiply(quaternion.conjugate(ref, xp), r, xp)
    kind = env["sym_kind"]
    best = xp.max(xp.abs(xp.sum(env["sym_group"] * delta[:, None, :], -1)), -1)
    finite = 2.0 * xp.arccos(xp.clip(best, 0.0, 1.0))
    czz = 1.0 - 2.0 * (delta[:, 1] ** 2 + delta[:, 2] ** 2)
    tilt = xp.arccos(xp.clip(czz, -1.0, 1.0))
    folded = xp.minimum(tilt, math.pi - tilt)
    return xp.where(kind > 2.5, 0.0 * tilt, xp.where(kind > 1.5, folded, xp.where(kind > 0.5, tilt, finite)))


def update(stats: dict, t, qpos, qvel, env: dict, layout: dict, spec: VerifySpec, xp) -> dict:
    """Fold the state after a step (time ``t[B]``, ``qpos[B, nq]``, ``qvel[B, nv]``) into ``stats``.
    ``layout`` holds the qpos / qvel indices (``qpos_object``, ``qvel_object``; 2D ``qpos_anchor``;
    3D ``qpos_hand``).

    Tracked from the test's start to the end of its recovery: the largest displacement / rotation
    from the reference pose (the first in-test state; rotations up to the object's symmetries,
    :func:`rotation_between`), the last ones (the pose after the recovery), the first time beyond the
    hold tolerance (``exceed_time``) and outside the hand's region (``escape_time``, s after the test
    started), and an explosion before any escape: NaN, an object faster than ``spec.unstable_speed``,
    or time not increasing from one step to the next (classic MuJoCo's reset of a blown-up state puts
    time back to 0). Where ``stats`` has ``final_qpos`` (:func:`initial_stats` with ``nq``) it is the
    last in-test ``qpos``, the state after the recovery."""
    dim = dimension_of(env)
    p, r = pose_in_hand(t, qpos, env, layout, spec, xp)
    tau = t - env["t0"]
    live = t <= env["t_end"] + 0.5 * spec.dt
    in_test = (tau >= 0.0) & live
    first = in_test & (stats["has_ref"] < 0.5)
    ref_p = xp.where(first[:, None], p, stats["ref_pos"])
    ref_r = xp.where(first[:, None], r, stats["ref_rot"])
    has_ref = xp.where(in_test, 1.0, stats["has_ref"])
    dp = p - ref_p
    disp = xp.sqrt(xp.sum(dp * dp, -1)) if dim == 3 else xp.sqrt(dp[:, 0] ** 2 + dp[:, 1] ** 2)
    rot = rotation_between(ref_r, r, env, xp)
    reg = env["region"]
    outside = xp.any((p < reg[:, 0]) | (p > reg[:, 1]), axis=1)
    exceeded = in_test & ((disp >= env["hold_distance"]) | (rot >= env["hold_angle"]) | outside)
    escaped_now = in_test & outside
    v = qvel[:, layout["qvel_object"][:dim]]
    speed = xp.sqrt(xp.sum(v * v, -1)) if dim == 3 else xp.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2)
    finite = xp.all(xp.isfinite(qpos), axis=1) & xp.all(xp.isfinite(qvel), axis=1)
    # an explosion (NaN, too fast, or a reset: time did not increase) counts unless the object had
    # already escaped (its origin left the region at an earlier step): an escaped object may fly off
    # freely and stays "escaped"; before that (inside the region, held or not) it is "unstable"
    reset = (stats["last_t"] >= 0.0) & (t <= stats["last_t"])
    bad = ((~finite) | (speed > spec.unstable_speed) | reset) & (stats["outside"] < 0.5)
    # a reset puts time back to ~0, so it counts when the step before it was still in this
    # environment's window (before its end), whatever the time after it says
    flag = bad & (live | (reset & (stats["last_t"] <= env["t_end"] + 0.5 * spec.dt)))
    big = xp.where(finite, 0.0, np.inf)                    # NaN states count as unbounded motion
    d_now, r_now = xp.where(finite, disp, 0.0) + big, xp.where(finite, rot, 0.0) + big
    extra = {}
    if "final_qpos" in stats:                              # the state at the end of the recovery
        extra["final_qpos"] = xp.where(in_test[:, None], qpos.astype(stats["final_qpos"].dtype), stats["final_qpos"])
    return {**extra,
        "has_ref": has_ref, "ref_pos": ref_p, "ref_rot": ref_r,
        "max_displacement": xp.where(in_test, xp.maximum(stats["max_displacement"], d_now), stats["max_displacement"]),
        "max_rotation": xp.where(in_test, xp.maximum(stats["max_rotation"], r_now), stats["max_rotation"]),
        "final_displacement": xp.where(in_test, d_now, stats["final_displacement"]),
        "final_rotation": xp.where(in_test, r_now, stats["final_rotation"]),
        "exceed_time": xp.where(exceeded & xp.isnan(stats["exceed_time"]), tau, stats["exceed_time"]),
        "escape_time": xp.where(escaped_now & xp.isnan(stats["escape_time"]), tau, stats["escape_time"]),
        "unstable": xp.where(flag, 1.0, stats["unstable"]),
        "unstable_time": xp.where(flag & xp.isnan(stats["unstable_time"]), tau, stats["unstable_time"]),
        "outside": xp.where(escaped_now, 1.0, stats["outside"]),
        "last_t": t + 0.0 * stats["last_t"],
    }


OUTCOME_KEYS = ("passed", "status", "max_displacement", "max_rotation", "final_displacement", "final_rotation",
                "exceed_time", "escape_time", "hold_distance", "hold_angle", "soft_depth", "squeeze_depth")


def outcome(stats: dict, spec: VerifySpec, env: dict, soft_depth=None) -> list[dict]:
    """Host-side rows of finished environments: ``passed`` (status ``held`` or ``squeezed``, the
    physical counterpart of a geometric grasp, :data:`GRASP_STATUSES`), ``status`` (one of
    :data:`STATUSES`, see :class:`VerifySpec`), ``max_displacement`` (m) / ``max_rotation`` (rad)
    during the test and its recovery, ``final_displacement`` / ``final_rotation`` after the recovery,
    ``exceed_time`` (s after the test started: first beyond the hold tolerance; NaN if never),
    ``escape_time`` (first outside the hand's region; NaN if never), ``hold_distance`` /
    ``hold_angle`` (the tolerance applied, from ``env``), ``soft_depth`` (m: how deep the soft parts
    still press the object after the recovery, the deepest soft–object contact; ``soft_depth[B]``
    from the backend, NaN where not measured) and ``squeeze_depth`` (m, the threshold applied, from
    ``env``). An explosion is ``unstable`` if it happened while the object's origin was still inside
    the region, ``escaped`` if it had already left it. Not back within the tolerance is ``squeezed``
    when ``soft_depth >= squeeze_depth`` (the soft parts still press it), else ``displaced``."""
    s = {k: np.asarray(v, np.float64) for k, v in stats.items()}
    n = len(s["unstable"])
    tol_d, tol_a = np.asarray(env["hold_distance"], np.float64), np.asarray(env["hold_angle"], np.float64)
    depth = np.full(n, np.nan) if soft_depth is None else np.asarray(soft_depth, np.float64)
    squeeze = np.asarray(env["squeeze_depth"], np.float64) if "squeeze_depth" in env else np.full(n, np.inf)
    out = []
    for i in range(n):
        escaped = bool(s["outside"][i] > 0.5)
        # the flag is only raised while the origin had not yet left the region (an explosion that
        # throws the object out in one step is an explosion); non-finite motion without an escape too
        unstable = bool(s["unstable"][i] > 0.5) or (not escaped and not np.isfinite(s["max_displacement"][i]))
        if unstable:
            status = "unstable"
        elif escaped:
            status = "escaped"
        elif s["has_ref"][i] > 0.5 and s["final_displacement"][i] < tol_d[i] and s["final_rotation"][i] < tol_a[i]:
            status = "held"
        elif s["has_ref"][i] > 0.5 and depth[i] >= squeeze[i]:       # NaN (not measured) is never squeezed
            status = "squeezed"
        else:
            status = "displaced"
        out.append({"passed": status in GRASP_STATUSES, "status": status,
                    "max_displacement": float(s["max_displacement"][i]), "max_rotation": float(s["max_rotation"][i]),
                    "final_displacement": float(s["final_displacement"][i]),
                    "final_rotation": float(s["final_rotation"][i]),
                    "exceed_time": float(s["exceed_time"][i]),
                    "escape_time": float(s["escape_time"][i]) if escaped else float("nan"),
                    "hold_distance": float(tol_d[i]), "hold_angle": float(tol_a[i]),
                    "soft_depth": float(depth[i]), "squeeze_depth": float(squeeze[i])})
    return out
