"""Physics verification (docs/physics.md): model building, protocol outcomes, MJX vs classic MuJoCo.

MJX compiles slowly on CPU (a minute or more per program on a 2-core machine), so few tests run MJX
and those that do build one program: fig4 candidates of different widths (the same model fields vary)
in chunks of 8 environments (``MJX_CHUNK``). Loads, directions and durations are per-environment
arrays, not part of the program, so after the first test it comes from JAX's persistent cache. The
two-device child of the sharding test starts with the module (:func:`shard_child`). The others use the
classic backend, which runs the same MJCF and protocol."""

import math

import numpy as np
import pytest

from cagejax.config import load_scene
from cagejax.sim import VerifySpec, agreement, build_model, confusion, parse_verify, verify
from cagejax.sim import protocol
from cagejax.spec import ParamError

FIG4 = "configs/fig4_cross_parallel_gripper.yaml"
MJX_CHUNK = 8       # every MJX run here: chunks of 8 environments, one compiled program (see above)


def fig4(**params):
    return load_scene(FIG4, [f"hand.params.{k}={v}" for k, v in params.items()])


def test_parse_verify_defaults_and_errors():
    spec = parse_verify(None)
    assert spec.backend == "auto" and spec.directions == 8 and spec.push_factor == 10.0
    assert spec.hold_distance is None and spec.hold_angle is None     # from the scene
    assert parse_verify({"backend": "mjx"}).backend == "mjx" and parse_verify({"hold_distance": None}).hold_distance is None
    assert spec.squeeze_depth is None and spec.squeeze_fraction == 0.1
    s = parse_verify({"squeeze_depth": 0.0005, "squeeze_fraction": 0.2})
    assert s.squeeze_depth == 0.0005 and s.squeeze_fraction == 0.2 and parse_verify({"squeeze_depth": None}).squeeze_depth is None
    assert spec.shake_amplitude == 0.02 and spec.shake_frequency == 3.0 and spec.shake_directions == 3
    s = parse_verify({"hold_tolerance": [0.005, 10], "backend": "mujoco", "tests": ["drop"]})
    assert s.hold_distance == 0.005 and math.isclose(s.hold_angle, math.radians(10)) and s.tests == ("drop",)
    s = parse_verify({"solver_tolerance": 1e-8, "max_contact_points": 0, "max_geom_pairs": 0})
    assert s.solver_tolerance == 1e-8 and s.max_contact_points == 0 and s.max_geom_pairs == 0
    xml, _ = build_model(fig4(), s)
    assert "<custom>" not in xml                         # 0 = no MJX contact budget
    default = build_model(fig4(), VerifySpec())[0]
    assert 'name="max_contact_points"' in default and 'name="max_geom_pairs"' not in default   # no cull by default
    assert 'name="max_geom_pairs" data="6"' in build_model(fig4(), VerifySpec(max_geom_pairs=6))[0]
    for raw, key in [({"bogus": 1}, "verify.bogus"), ({"max_geom_pairs": -1}, "verify.max_geom_pairs"), ({"backend": "ode"}, "verify.backend"),
                     ({"tests": ["drop", "wiggle"]}, "verify.tests"), ({"dt": -1}, "verify.dt"),
                     ({"chunk_size": 512}, "verify.chunk_size"), ({"directions": 0}, "verify.directions"),
                     ({"hold_tolerance": [0.01]}, "verify.hold_tolerance"), ({"open_factor": 0.5}, "verify.open_factor"),
                     ({"squeeze_depth": 0}, "verify.squeeze_depth"), ({"squeeze_fraction": -0.1}, "verify.squeeze_fraction")]:
        with pytest.raises(ParamError) as e:
            parse_verify(raw)
        assert e.value.key == key


def _sagitta(r: float, n: int = 20) -> float:
    """How far an n-gon scaled by 2/(1 + cos(π/n)) around a circle of radius r sticks out and cuts in."""
    c = math.cos(math.pi / n)
    return r * (1 - c) / (1 + c)


@pytest.mark.parametrize("config", [
    FIG4, "configs/fig5c_H_parallel_gripper.yaml", "configs/fig5d_L_parallel_gripper.yaml",
    "configs/fig2_triangle_disc_robots.yaml", "configs/fig3b_rectangle_disc_robots.yaml",
    "configs/fig3a_ellipse_disc_robots.yaml"])
def test_model_builds_and_deviation_is_small(config):
    import mujoco
    from cagejax.sim.backends import import_mjx
    scene = load_scene(config)
    xml, info = build_model(scene, VerifySpec())
    m = mujoco.MjModel.from_xml_string(xml)
    import_mjx().put_model(m)                   # every pair is one MJX implements
    if scene.shape.name == "ellipse":
        # one 20-gon: its vertices stick out and its edges cut in by the sagitta of the major axis
        # (1.30 mm for a = 0.21 m), never more; a polygon with its vertices on the ellipse is 2x off
        s = _sagitta(float(scene.shape.a))
        assert 0.9 * s <= info["deviation"] <= 1.01 * s, (info["deviation"], s)
    else:
        # boxes and polygons are exact: only the float32 SDF's rounding at this size remains
        assert 0 <= info["deviation"] <= 1e-6, info["deviation"]
    assert info["mass"] > 0 and info["soft_geoms"] and set(info["soft_geoms"]) <= set(info["hand_geoms"])
    # only hand-object contacts: object contype 1 / conaffinity 0, hand contype 0 / conaffinity 1
    obj = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in info["object_geoms"]]
    hand = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in info["hand_geoms"]]
    assert all(m.geom_contype[g] == 1 and m.geom_conaffinity[g] == 0 for g in obj)
    assert all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 1 for g in hand)


def test_disc_deviation_bounded():
    from cagejax.shapes import SHAPES
    from cagejax.sim import deviation
    disc = SHAPES["disc"].build(radius=0.02)
    assert deviation(disc) < 1e-6                   # a capsule along z is exact in the plane
    ell = SHAPES["ellipse"].build(a=0.03, b=0.02)
    d = deviation(ell)
    assert 0.9 * _sagitta(0.03) <= d <= 1.01 * _sagitta(0.03), d


def test_mjx_and_classic_agree():
    """≥ 20 candidates from too narrow to too wide (fig4 cross), push in 4 directions, short."""
    widths = np.linspace(0.036, 0.062, 20)
    scenes = [fig4(width=round(float(w), 4)) for w in widths]
    spec = VerifySpec(tests=("push",), directions=4, push_time=0.3)
    rows_c = verify(scenes, spec.replace(backend="mujoco"))
    rows_j = verify(scenes, spec.replace(backend="mjx", chunk_size=MJX_CHUNK))
    a = agreement(rows_c, rows_j)
    assert a["environments"] >= 0.95 and a["candidates"] >= 0.95, a
    held = [r["passed"] for r in rows_c]
    assert any(held) and not all(held)               # the set spans held and escaping cases


def test_mjx_defaults_agree_with_classic_on_a_three_box_object():
    """The H letter (3 boxes: 21 hand-object box pairs) at 53 mm, where MJX's broad-phase cull to the
    6 closest pairs (bounding spheres) dropped touching pairs and let the caged object fall 20 mm:
    the defaults (no cull) keep it as classic MuJoCo does, environment for environment."""
    scene = load_scene("configs/fig5c_H_parallel_gripper.yaml", ["hand.params.width=0.053"])
    spec = VerifySpec(tests=("drop",), directions=4, drop_time=0.3)
    rows_c = verify([scene], spec.replace(backend="mujoco"))
    rows_j = verify([scene], spec)
    # classic: no escape, at most 7.5 mm of travel (the pads only touch the H at 53 mm: under gravity
    # it settles 7.5 mm down onto the tips, and nothing pushes it back: beyond the 6 mm pads, displaced
    # or, where the pads still press it there, squeezed)
    assert all(r["status"] in ("held", "squeezed", "displaced") and r["max_displacement"] < 0.01 for r in rows_c), rows_c
    assert [r["status"] for r in rows_j] == [r["status"] for r in rows_c], rows_j
    assert max(r["max_displacement"] for r in rows_j) < 0.01


def test_tips_removed_escapes_under_push():
    """At 52 mm the pads (40 mm apart) only touch the 40 mm cross: no grip, only the cage. Without the
    tips a 10x-weight push up carries the object out; with them it stops at the tips (21 mm of free
    travel, caged). (At 44 mm the pads' grip holds it with or without tips: 3 N x mu 1 per pad.)"""
    spec = VerifySpec(backend="mujoco", tests=("push",))
    rows = verify([fig4(tip_length=0, width=0.052)], spec)
    up = [r for r in rows if math.isclose(r["direction_angle"], math.pi / 2)]
    assert up and up[0]["status"] == "escaped" and up[0]["max_displacement"] > 0.03
    assert not math.isnan(up[0]["escape_time"])
    rows_tips = verify([fig4(width=0.052)], spec)       # with the tips the cage stops it
    up_tips = [r for r in rows_tips if math.isclose(r["direction_angle"], math.pi / 2)]
    assert up_tips[0]["max_displacement"] < 0.03


def test_grasp_candidate_holds():
    """The documented grasp (44 mm) of fig4 survives drop and push (10x weight) in all 8 directions
    and the 3 shakes: the pose is back within the scene's hold tolerance (the 6 mm pads; 16.4°, the
    rotation moving the cross's tips by 6 mm) after the load; its pads grip with about 3 N at 3 mm."""
    scene = fig4()
    rows = verify([scene], VerifySpec(backend="mujoco"))
    assert len(rows) == 8 + 8 + 3
    assert all(r["passed"] and r["status"] == "held" for r in rows), rows
    assert all(r["hold_distance"] == pytest.approx(0.006) for r in rows)
    assert all(r["hold_angle"] == pytest.approx(0.006 / scene.shape.circumradius()) for r in rows)
    assert max(r["max_displacement"] for r in rows) < 0.006 and max(r["final_displacement"] for r in rows) < 0.004
    c = confusion(["grasp"], rows)
    assert c["agreement"] == c["grasp_agreement"] == c["cage_agreement"] == 1.0 and not c["disagreements"]
    assert c["table"] == {"grasp": {"held": 1, "squeezed": 0, "displaced": 0, "escaped": 0, "unstable": 0}}
    # the closed pads press the cross about 3 mm deep (half the 6 mm foam) after every test
    assert all(r["soft_depth"] > 0.002 and r["squeeze_depth"] == pytest.approx(0.1 * 0.006) for r in rows), rows
    rows = verify([fig4(width=0.056)], VerifySpec(backend="mujoco", tests=("push",)))
    assert not all(r["passed"] for r in rows)           # too wide: no grip, the push carries it off
    assert any(r["status"] == "escaped" for r in rows)


def test_pad_stiffness_is_mass_independent():
    """The pad model's grip force at a given squeeze does not depend on the object's density."""
    import mujoco
    forces = []
    for density in (1000.0, 4000.0):
        spec = VerifySpec(density=density)
        xml, info = build_model(fig4(), spec)
        assert info["pad_stiffness"] == pytest.approx(1000.0)
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        d.qpos[:] = info["qpos0"]
        d.qpos[info["qpos_finger"]] = 0.0
        for _ in range(300):
            mujoco.mj_step(m, d)
        forces.append(abs(float(d.actuator_force[-1])))
    assert 2.0 < forces[0] < 4.5 and forces[1] == pytest.approx(forces[0], rel=0.05), forces


def test_exploding_state_is_unstable_never_a_pass():
    # a held object faster than unstable_speed counts as exploding (here the threshold is set below
    # the 0.38 m/s the 2 cm, 3 Hz shake gives it), never as a pass
    spec = VerifySpec(backend="mujoco", tests=("shake",), shake_time=0.5, shake_directions=1, unstable_speed=0.05)
    rows = verify([fig4(width=0.040)], spec)
    assert rows[0]["status"] == "unstable" and not rows[0]["passed"]
    # NaN states (MJX propagates them) are unstable, whatever the displacement says
    _, info = build_model(fig4(), VerifySpec())
    spec = VerifySpec()
    env, _ = protocol.environments([info], ("drop",), spec)
    layout = {k: info[k] for k in ("qpos_object", "qpos_anchor", "qvel_object")}
    n = len(env["model"])
    stats = protocol.initial_stats(n, np)
    q = np.tile(info["qpos0"], (n, 1))
    v = np.zeros((n, len(q[0])))
    t = np.full(n, env["t0"][0] + 0.01)
    stats = protocol.update(stats, t, q, v, env, layout, spec, np)
    q[0, 0] = np.nan
    stats = protocol.update(stats, t + 0.002, q, v, env, layout, spec, np)
    out = protocol.outcome(stats, spec, env)
    assert out[0]["status"] == "unstable" and not out[0]["passed"]
    assert all(o["status"] == "held" for o in out[1:])


def test_classic_reset_after_a_blow_up_is_unstable_on_both_backends():
    """A push of 1e12 x the weight makes classic MuJoCo's accelerations blow up (beyond 1e10): it
    resets the state to the model's default and time back to 0, every step, so the object sits still
    and the pose never leaves the tolerance: the time check must call it unstable. MJX, without a
    reset, runs into huge speeds or NaN: unstable too. A 10x push of the same grasp is held."""
    spec = VerifySpec(tests=("push",), directions=2, push_time=0.1, recovery_time=0.05)
    kick = spec.replace(push_factor=1e12)
    import os
    import sys
    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = os.dup(2)
    try:                                        # MuJoCo warns on stderr for each reset: keep the log short
        sys.stderr.flush()
        os.dup2(devnull, 2)
        classic = verify([fig4()], kick.replace(backend="mujoco"))
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    assert [r["status"] for r in classic] == ["unstable", "unstable"], classic
    assert not any(r["passed"] for r in classic)
    assert [r["status"] for r in verify([fig4()], spec.replace(backend="mujoco"))] == ["held", "held"]
    # a second width: candidates that differ in the fields the other MJX tests vary (the same program)
    mjx = verify([fig4(), fig4(width=0.046)], kick.replace(backend="mjx"))
    assert [r["status"] for r in mjx] == ["unstable"] * 4, mjx


def test_time_going_back_is_unstable():
    """The reset check itself: a state whose time is not after the previous one (as after classic
    MuJoCo's reset) marks the environment unstable, also when the reset lands before the test's start
    (time back to 0); later in-order steps do not clear it. An escaped object stays escaped."""
    _, info = build_model(fig4(), VerifySpec())
    spec = VerifySpec()
    env, _ = protocol.environments([info], ("drop",), spec)
    layout = {k: info[k] for k in ("qpos_object", "qpos_anchor", "qvel_object")}
    n = len(env["model"])
    ox = info["qpos_object"][0]
    stats = protocol.initial_stats(n, np)
    q = np.tile(info["qpos0"], (n, 1))
    v = np.zeros_like(q)
    t = np.full(n, env["t0"][0] + 0.01)
    stats = protocol.update(stats, t, q, v, env, layout, spec, np)
    q1 = q.copy()
    q1[1, ox] += 1.0                                             # env 1 leaves the region
    stats = protocol.update(stats, t + spec.dt, q1, v, env, layout, spec, np)
    t2 = t + 2 * spec.dt
    t2[[0, 1]] = spec.dt                                          # envs 0, 1: time back to one step
    stats = protocol.update(stats, t2, q1, v, env, layout, spec, np)
    stats = protocol.update(stats, t2 + spec.dt, q1, v, env, layout, spec, np)
    out = protocol.outcome(stats, spec, env)
    assert [o["status"] for o in out[:3]] == ["unstable", "escaped", "held"], out


def test_explosion_before_escape_is_unstable_after_escape_is_escaped():
    """Both orders: a NaN or an explosion (speed > unstable_speed) while the object is still inside the
    region (held, or failed by displacement only) is ``unstable``; after its origin clearly left the
    region (at an earlier step) the object stays ``escaped``."""
    _, info = build_model(fig4(), VerifySpec())
    spec = VerifySpec()
    env, _ = protocol.environments([info], ("drop",), spec)
    layout = {k: info[k] for k in ("qpos_object", "qpos_anchor", "qvel_object")}
    n = len(env["model"])                       # 8 drop directions of one candidate
    assert n >= 7
    ox, oy = info["qpos_object"][:2]
    vx = info["qvel_object"][0]
    stats = protocol.initial_stats(n, np)
    q = np.tile(info["qpos0"], (n, 1))
    v = np.zeros((n, q.shape[1]))
    t = np.full(n, env["t0"][0] + 0.01)
    stats = protocol.update(stats, t, q, v, env, layout, spec, np)        # reference pose, all held
    # step 1: envs 2, 3 leave the region (1 m away), env 4 slides 12 mm (beyond the 6 mm tolerance,
    # still inside)
    q1 = q.copy()
    q1[[2, 3], ox] += 1.0
    q1[4, oy] += 0.012
    stats = protocol.update(stats, t + spec.dt, q1, v, env, layout, spec, np)
    # step 2: env 0 NaN while held, env 1 explodes while held, env 2 NaN and env 3 explodes after
    # escaping, env 4 NaN after moving beyond the tolerance inside the region; env 5 stays 12 mm
    # off (displaced); the rest stay held
    q2, v2 = q1.copy(), v.copy()
    q2[[0, 2, 4], ox] = np.nan
    q2[5, oy] += 0.012
    v2[[1, 3], vx] = 10 * spec.unstable_speed
    stats = protocol.update(stats, t + 2 * spec.dt, q2, v2, env, layout, spec, np)
    out = protocol.outcome(stats, spec, env)
    assert [o["status"] for o in out[:6]] == ["unstable", "unstable", "escaped", "escaped", "unstable", "displaced"], out
    assert not any(o["passed"] for o in out[:6])
    assert all(o["status"] == "held" for o in out[6:])
    assert out[2]["escape_time"] == pytest.approx(0.01 + spec.dt) and out[3]["escape_time"] == pytest.approx(0.01 + spec.dt)
    assert out[5]["exceed_time"] == pytest.approx(0.01 + 2 * spec.dt) and math.isnan(out[5]["escape_time"])
    # displaced, then back within the tolerance by the last step: held
    q3 = q2.copy()
    q3[5, oy] -= 0.010
    stats = protocol.update(stats, t + 3 * spec.dt, q3, v, env, layout, spec, np)
    assert protocol.outcome(stats, spec, env)[5]["status"] == "held"


def _row(c, status, test="drop", **kw):
    r = {"candidate": c, "test": test, "direction": 0, "direction_angle": 0.0,
         "passed": status in protocol.GRASP_STATUSES,
         "status": status, "max_displacement": 0.002, "max_rotation": 0.01, "final_displacement": 0.001,
         "final_rotation": 0.0, "exceed_time": float("nan"), "escape_time": float("nan"),
         "hold_distance": 0.006, "hold_angle": 0.29, "soft_depth": 0.003, "squeeze_depth": 0.0006}
    return {**r, **kw}


def test_confusion_table():
    """Like with like: caged (grasp, cage_only) against not escaped, grasp against held or squeezed;
    each broken claim listed with the simulation that breaks it."""
    rows = [_row(0, "held"), _row(0, "held", "push"),
            _row(1, "escaped", escape_time=0.31, max_displacement=0.5),
            _row(2, "displaced", "push", exceed_time=0.2, max_displacement=0.02, final_displacement=0.015), _row(2, "held"),
            _row(3, "held"),
            _row(4, "displaced", exceed_time=0.1, final_displacement=0.01),
            _row(5, "escaped", escape_time=0.4),
            _row(6, "squeezed", "push", exceed_time=0.3, final_displacement=0.02, soft_depth=0.002), _row(6, "held"),
            _row(7, "squeezed", exceed_time=0.3, final_displacement=0.02, soft_depth=0.002),
            _row(7, "displaced", "push", exceed_time=0.2, final_displacement=0.02, soft_depth=0.0001)]
    verdicts = ["grasp", "not_caged", "grasp", "cage_only", "not_caged", "grasp", "grasp", "cage_only"]
    c = confusion(verdicts, rows, [f"w{i}" for i in range(8)])
    assert c["outcome_per_candidate"] == ["held", "escaped", "displaced", "held", "displaced", "escaped",
                                          "squeezed", "displaced"]
    assert c["table"]["grasp"] == {"held": 1, "squeezed": 1, "displaced": 1, "escaped": 1, "unstable": 0}
    assert c["table"]["not_caged"] == {"held": 0, "squeezed": 0, "displaced": 1, "escaped": 1, "unstable": 0}
    # caged <=> not escaped: 0 yes, 1 yes, 2 yes, 3 yes, 4 no (not caged, stayed), 5 no (grasp escaped), 6, 7 yes
    assert math.isclose(c["cage_agreement"], 6 / 8)
    # grasp <=> held or squeezed: 0 yes, 1 yes, 2 no, 3 no (cage_only held), 4 yes, 5 no, 6 yes (squeezed),
    # 7 yes (cage_only: squeezed in one test but displaced in another, the worst)
    assert math.isclose(c["grasp_agreement"], 5 / 8) and c["agreement"] == c["grasp_agreement"]
    assert (c["held"], c["squeezed"], c["passed"]) == (2, 1, 3)
    assert (c["grasp_held"], c["grasp_squeezed"], c["grasp_passed"], c["grasp_total"]) == (1, 1, 2, 4)
    dis = {(d["candidate"], d["claim"]): d for d in c["disagreements"]}
    assert set(dis) == {(2, "grasp"), (3, "grasp"), (4, "cage"), (5, "cage"), (5, "grasp")}
    assert dis[(2, "grasp")]["label"] == "w2" and "push 0°: displaced" in dis[(2, "grasp")]["reason"]
    assert "0.20 s" in dis[(2, "grasp")]["reason"] and "15.0 mm" in dis[(2, "grasp")]["reason"]
    assert dis[(2, "grasp")]["expected"] == "held or squeezed"
    assert dis[(3, "grasp")]["expected"] == "neither held nor squeezed"
    assert "escaped at 0.40 s" in dis[(5, "cage")]["reason"] and dis[(5, "cage")]["expected"] == "not escaped"
    assert dis[(4, "cage")]["expected"] == "escaped"
    assert c["caged_escaped"] == 1 and c["caged_total"] == 6
    assert c["not_caged_escaped"] == 1 and c["not_caged_total"] == 2
    import json
    json.dumps(c)


def test_squeezed_is_still_pressed_by_the_soft_parts_after_the_recovery():
    """The classification on recorded data: after the recovery an object back within the hold
    tolerance is ``held`` however deep the soft parts press it; one beyond it is ``squeezed`` where
    its deepest soft contact is at least ``squeeze_depth`` deep, ``displaced`` below that or where no
    depth was measured (NaN: never a squeeze). The state after the recovery is the last in-test
    ``qpos`` (``final_qpos``), not a later one; a candidate's outcome is its worst environment's."""
    _, info = build_model(fig4(), VerifySpec())
    spec = VerifySpec()
    env, _ = protocol.environments([info], ("drop",), spec)
    layout = {k: info[k] for k in ("qpos_object", "qpos_anchor", "qvel_object")}
    n = len(env["model"])
    thr = env["squeeze_depth"][0]
    assert thr == pytest.approx(spec.squeeze_fraction * 0.006) and np.all(env["squeeze_depth"] == thr)
    oy = info["qpos_object"][1]
    stats = protocol.initial_stats(n, np, nq=len(info["qpos0"]))
    q = np.tile(info["qpos0"], (n, 1))
    v = np.zeros_like(q)
    t0 = env["t0"][0]
    stats = protocol.update(stats, np.full(n, t0 + 0.01), q, v, env, layout, spec, np)
    q1 = q.copy()
    q1[1:5, oy] += 0.02                                  # envs 1-4: 20 mm off, beyond the 6 mm tolerance
    t_end = np.full(n, env["t_end"][0])
    stats = protocol.update(stats, t_end, q1, v, env, layout, spec, np)
    np.testing.assert_array_equal(stats["final_qpos"], q1)
    later = protocol.update(stats, t_end + 0.1, q, v, env, layout, spec, np)    # past the end: ignored
    np.testing.assert_array_equal(later["final_qpos"], q1)
    depth = np.zeros(n)
    depth[[0, 1, 2, 3, 4]] = [3 * thr, thr, 2 * thr, 0.5 * thr, np.nan]
    out = protocol.outcome(later, spec, env, depth)
    assert [o["status"] for o in out[:5]] == ["held", "squeezed", "squeezed", "displaced", "displaced"], out
    assert [o["passed"] for o in out[:5]] == [True, True, True, False, False]
    assert out[1]["soft_depth"] == pytest.approx(thr) and out[1]["squeeze_depth"] == pytest.approx(thr)
    assert math.isnan(out[4]["soft_depth"])
    # without a measured depth (the default) nothing is squeezed: the old three outcomes
    assert [o["status"] for o in protocol.outcome(later, spec, env)[:3]] == ["held", "displaced", "displaced"]
    # spec: an absolute depth overrides the fraction; no soft parts, nothing can squeeze
    assert spec.replace(squeeze_depth=0.001).squeeze_threshold(0.006) == 0.001
    assert spec.squeeze_threshold(0.0) == math.inf
    assert protocol.worst_status(["held", "squeezed"]) == "squeezed"
    assert protocol.worst_status(["squeezed", "displaced", "held"]) == "displaced"
    assert protocol.worst_status([]) == "unstable"


SHARD_CHILD = r"""
import json, sys
import jax
from cagejax.cli import enable_compilation_cache
enable_compilation_cache()              # as the CLI: a second run loads the compiled blocks
from cagejax.config import load_scene
from cagejax.sim import VerifySpec, verify, backends
assert len(jax.local_devices()) == 2, jax.local_devices()
scenes = [load_scene(sys.argv[1], [f"hand.params.width={w}"]) for w in (0.044, 0.056)]
spec = VerifySpec(tests=("push",), directions=4, push_time=0.1, backend="mjx")
assert backends._sharding(8) is not None
two = verify(scenes, spec)
print(json.dumps([[r["passed"], r["max_displacement"]] for r in two]))
"""


SHARD_TEST = "test_mjx_sharded_over_two_host_devices_gives_the_same_outcomes"


@pytest.fixture(scope="module", autouse=True)
def shard_child(request, tmp_path_factory):
    """The two-device child process of the sharding test, started with this module's first test: its
    cold MJX compile (minutes on CPU, on one core) runs beside this process's own tests instead of
    after them. Yields the process and its stdout / stderr paths (None when that test is not run)."""
    import os
    import subprocess
    import sys
    if not any(item.name == SHARD_TEST for item in request.session.items):
        yield None
        return
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    work = tmp_path_factory.mktemp("shard_child")
    stdout, stderr = work / "stdout.txt", work / "stderr.txt"
    with open(stdout, "w") as out, open(stderr, "w") as err:
        proc = subprocess.Popen([sys.executable, "-c", SHARD_CHILD, os.path.abspath(FIG4)], env=env, cwd=work,
                                stdout=out, stderr=err, text=True)
    yield proc, stdout, stderr
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def test_mjx_sharded_over_two_host_devices_gives_the_same_outcomes(shard_child):
    import json
    proc, stdout, stderr = shard_child
    proc.wait(timeout=900)          # a cold compile on a loaded 2-core machine took 8 min
    assert proc.returncode == 0, stderr.read_text()[-3000:]
    two = json.loads(stdout.read_text().strip().splitlines()[-1])
    scenes = [fig4(width=w) for w in (0.044, 0.056)]        # the same on this process's one device
    rows = verify(scenes, VerifySpec(tests=("push",), directions=4, push_time=0.1, backend="mjx"))
    one = [[r["passed"], r["max_displacement"]] for r in rows]
    assert [p for p, _ in two] == [p for p, _ in one]
    # float32: the two programs fuse differently (differences of ~1 um)
    assert np.allclose([d for _, d in two], [d for _, d in one], rtol=1e-3, atol=2e-5)
    assert any(p for p, _ in one) and not all(p for p, _ in one)
