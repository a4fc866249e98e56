"""The verification protocol, written once for both backends (docs/physics.md).

An *environment* is one candidate × test × direction. Its parameters (:func:`environments`) are plain
arrays; :func:`controls` gives the actuator targets and the external force at time ``t`` and
:func:`update` folds one simulated state into the running outcome. Both take the array module ``xp``
(``numpy`` for classic MuJoCo, ``jax.numpy`` for MJX), so the two backends run the same formulas.
All arrays carry a leading batch axis (environments). SI units throughout.
"""

from __future__ import annotations

import math

import numpy as np

from .spec import VerifySpec

ROBOT_TESTS = ("drop", "push", "shake", "transport")
GRIPPER_TESTS = ("drop", "push", "shake")


def default_tests(family: str) -> tuple[str, ...]:
    """The tests that apply to a hand family (transport is for mobile robots)."""
    return ROBOT_TESTS if family == "disc_robots" else GRIPPER_TESTS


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


def test_duration(test: str, spec: VerifySpec) -> float:
    return {"drop": spec.drop_time, "push": spec.push_time, "shake": spec.shake_time,
            "transport": spec.transport_time + spec.transport_hold}[test]


def environments(infos: list[dict], tests: tuple[str, ...], spec: VerifySpec) -> tuple[dict, list[dict]]:
    """Parameters of every environment of ``infos`` (one per candidate, from :func:`build_model`) and
    its row labels ``{candidate, test, direction}``. Arrays (leading axis = environment): ``model``
    (index into ``infos``), ``qpos0``, ``load`` (N, hand frame), ``shake`` (m, hand frame),
    ``transport`` (1 or 0), ``t0`` / ``t_load_end`` / ``t_end`` (s: start of the test, end of its load
    phase, end of the recovery that follows), ``hold_distance`` (m) / ``hold_angle`` (rad) (the
    scene's hold tolerance, :meth:`VerifySpec.hold_tolerance`), ``anchor_closed``, ``anchor_open``,
    ``finger_open``, ``region``."""
    rows, p = [], {k: [] for k in ("model", "qpos0", "load", "shake", "transport", "t0", "t_load_end", "t_end",
                                   "hold_distance", "hold_angle")}
    t0 = spec.close_time + spec.settle_time
    for c, info in enumerate(infos):
        for test in tests:
            for k, ang in enumerate(test_directions(test, spec)):
                u = np.array([math.cos(ang), math.sin(ang)])
                w = info["weight"]
                if test == "drop":
                    load = w * u
                elif test == "push":
                    load = spec.push_factor * w * u
                elif test == "shake" and not info["floor"]:
                    g = spec.shake_gravity_angle
                    load = w * np.array([math.cos(g), math.sin(g)])
                else:
                    load = np.zeros(2)
                p["model"].append(c)
                p["qpos0"].append(info["qpos0"])
                p["load"].append(load)
                p["shake"].append(spec.shake_amplitude * u if test == "shake" else np.zeros(2))
                p["transport"].append(1.0 if test == "transport" else 0.0)
                p["t0"].append(t0)
                p["t_load_end"].append(t0 + test_duration(test, spec))
                p["t_end"].append(t0 + test_duration(test, spec) + info["recovery_time"])
                tol_distance, tol_angle = spec.hold_tolerance(info["soft_thickness"], info["circumradius"])
                p["hold_distance"].append(tol_distance)
                p["hold_angle"].append(tol_angle)
                rows.append({"candidate": c, "test": test,
                             "direction": k if test != "transport" else 0,
                             "direction_angle": float(ang)})
    env = {k: np.asarray(v, np.float64) for k, v in p.items()}
    env["model"] = env["model"].astype(np.int32)
    for k in ("anchor_closed", "anchor_open", "finger_open", "region"):
        env[k] = np.stack([infos[m][k] for m in env["model"]]).astype(np.float64)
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


STATUSES = ("held", "displaced", "escaped", "unstable")


def initial_stats(n: int, xp, dtype=None) -> dict:
    """The running outcome of ``n`` environments before the first step (see :func:`update`)."""
    f = (lambda v: xp.full((n,), v)) if dtype is None else (lambda v: xp.full((n,), v, dtype))
    return {"has_ref": f(0.0), "ref_x": f(0.0), "ref_y": f(0.0), "ref_theta": f(0.0), "max_displacement": f(0.0),
            "max_rotation": f(0.0), "final_displacement": f(0.0), "final_rotation": f(0.0),
            "exceed_time": f(np.nan), "escape_time": f(np.nan), "unstable": f(0.0), "unstable_time": f(np.nan),
            "outside": f(0.0), "last_t": f(-1.0)}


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


def update(stats: dict, t, qpos, qvel, env: dict, layout: dict, spec: VerifySpec, xp) -> dict:
    """Fold the state after a step (time ``t[B]``, ``qpos[B, nq]``, ``qvel[B, nv]``) into ``stats``.
    ``layout`` holds the qpos / qvel indices (``qpos_object``, ``qpos_anchor``, ``qvel_object``).

    Tracked from the test's start to the end of its recovery: the largest displacement / rotation
    from the reference pose (the first in-test state), the last ones (the pose after the recovery),
    the first time beyond the hold tolerance (``exceed_time``) and outside the hand's region
    (``escape_time``, s after the test started), and an explosion before any escape: NaN, an object
    faster than ``spec.unstable_speed``, or time not increasing from one step to the next (classic
    MuJoCo's reset of a blown-up state puts time back to 0)."""
    ob = layout["qpos_object"]
    anchor = env["anchor_closed"] + qpos[:, layout["qpos_anchor"]]
    trans, ang = hand_frame(anchor, env["anchor_closed"], xp)
    p = _rot(-ang, qpos[:, ob[:2]] - trans, xp)
    th = qpos[:, ob[2]] - ang
    tau = t - env["t0"]
    live = t <= env["t_end"] + 0.5 * spec.dt
    in_test = (tau >= 0.0) & live
    first = in_test & (stats["has_ref"] < 0.5)
    ref_x = xp.where(first, p[:, 0], stats["ref_x"])
    ref_y = xp.where(first, p[:, 1], stats["ref_y"])
    ref_t = xp.where(first, th, stats["ref_theta"])
    has_ref = xp.where(in_test, 1.0, stats["has_ref"])
    disp = xp.sqrt((p[:, 0] - ref_x) ** 2 + (p[:, 1] - ref_y) ** 2)
    dth = th - ref_t
    rot = xp.abs(xp.arctan2(xp.sin(dth), xp.cos(dth)))
    r = env["region"]
    outside = (p[:, 0] < r[:, 0, 0]) | (p[:, 0] > r[:, 1, 0]) | (p[:, 1] < r[:, 0, 1]) | (p[:, 1] > r[:, 1, 1])
    exceeded = in_test & ((disp >= env["hold_distance"]) | (rot >= env["hold_angle"]) | outside)
    escaped_now = in_test & outside
    speed = xp.sqrt(qvel[:, layout["qvel_object"][0]] ** 2 + qvel[:, layout["qvel_object"][1]] ** 2)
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
    return {
        "has_ref": has_ref, "ref_x": ref_x, "ref_y": ref_y, "ref_theta": ref_t,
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
                "exceed_time", "escape_time", "hold_distance", "hold_angle")


def outcome(stats: dict, spec: VerifySpec, env: dict) -> list[dict]:
    """Host-side rows of finished environments: ``passed`` (status is ``held``), ``status`` (one of
    :data:`STATUSES`, see :class:`VerifySpec`), ``max_displacement`` (m) / ``max_rotation`` (rad)
    during the test and its recovery, ``final_displacement`` / ``final_rotation`` after the recovery,
    ``exceed_time`` (s after the test started: first beyond the hold tolerance; NaN if never),
    ``escape_time`` (first outside the hand's region; NaN if never), ``hold_distance`` /
    ``hold_angle`` (the tolerance applied, from ``env``). An explosion is
    ``unstable`` if it happened while the object's origin was still inside the region, ``escaped``
    if it had already left it."""
    s = {k: np.asarray(v, np.float64) for k, v in stats.items()}
    n = len(s["unstable"])
    tol_d, tol_a = np.asarray(env["hold_distance"], np.float64), np.asarray(env["hold_angle"], np.float64)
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
        else:
            status = "displaced"
        out.append({"passed": status == "held", "status": status,
                    "max_displacement": float(s["max_displacement"][i]), "max_rotation": float(s["max_rotation"][i]),
                    "final_displacement": float(s["final_displacement"][i]),
                    "final_rotation": float(s["final_rotation"][i]),
                    "exceed_time": float(s["exceed_time"][i]),
                    "escape_time": float(s["escape_time"][i]) if escaped else float("nan"),
                    "hold_distance": float(tol_d[i]), "hold_angle": float(tol_a[i])})
    return out
