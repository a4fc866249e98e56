"""``verify``: run the protocol on a sweep's candidates; ``confusion``: geometry vs physics (docs/physics.md)."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..poses.quaternion import to_matrix
from ..spec import ParamError
from . import backends, protocol
from .model import build_model
from .spec import VerifySpec, resolve_backend

ROW_KEYS = ("candidate", "test", "direction", "direction_angle") + protocol.OUTCOME_KEYS
ROW_KEYS_3D = ROW_KEYS + ("direction_vector",)
CAGED = ("grasp", "cage_only")
DECIDED = ("grasp", "cage_only", "not_caged")      # the verdicts the agreements compare


def _hand_down(scene) -> np.ndarray:
    """The world's gravity direction (−z of the world) in the hand frame of a 3D scene: the inverse
    rotation of its ``hand_pose`` quaternion applied to (0, 0, −1)."""
    q = np.asarray(scene.hand_pose[3:7], np.float64)
    return to_matrix(q / np.linalg.norm(q)).T @ np.array([0.0, 0.0, -1.0])


def build(scene, spec: VerifySpec) -> tuple[str, dict]:
    """MJCF and info of one scene for the protocol: :func:`~cagejax.sim.model.build_model` for a 2D
    :class:`~cagejax.caging.Scene`, :func:`~cagejax.sim.model3d.build_model_3d` without gravity (the
    protocol applies the loads) for a :class:`~cagejax.caging3d.Scene3D`, whose info also gets
    ``down`` (the world's gravity direction in the hand frame)."""
    if getattr(scene, "dimension", 2) != 3:
        return build_model(scene, spec)
    from .model3d import build_model_3d
    pose = np.asarray(scene.pose, np.float64)
    xml, info = build_model_3d(scene.shape, scene.hand, pose[:3], pose[3:7], spec, gravity_direction=None)
    info["down"] = _hand_down(scene)
    return xml, info


def prepare_simulations(scenes: list, spec: VerifySpec):
    """Models, infos, the tests that run, environments and row labels of a verification (host side)."""
    import mujoco
    if not scenes:
        raise ValueError("verify needs at least one scene")
    dims = {getattr(s, "dimension", 2) for s in scenes}
    if len(dims) != 1:
        raise ValueError("scenes verified together must all be 2D or all 3D")
    dim = dims.pop()
    family = scenes[0].hand.name
    if any(s.hand.name != family for s in scenes):
        raise ValueError("scenes verified together must share the hand family")
    if dim == 3 and len({s.shape.name for s in scenes}) != 1:
        raise ValueError("3D scenes verified together must share the object's shape")
    allowed = protocol.allowed_tests(family, dim)
    tests = spec.tests or protocol.default_tests(family, dim)
    for test in tests:
        if test not in allowed:
            why = {"transport": "transport applies to mobile robots (disc_robots, 2D) only",
                   "move": "move (the gripper moved at random) applies to 3D U grippers (u_gripper) only"}
            raise ParamError("verify.tests", list(tests), why.get(test, f"{test} does not apply to {family} "
                                                                        f"({dim}D); allowed: {', '.join(allowed)}"))
    built = [build(s, spec) for s in scenes]
    xml_models: dict[str, object] = {}
    models = []
    for xml, _ in built:
        if xml not in xml_models:                      # candidates with equal MJCF share one MjModel
            xml_models[xml] = mujoco.MjModel.from_xml_string(xml)
        models.append(xml_models[xml])
    infos = [info for _, info in built]
    env, rows = protocol.environments(infos, tests, spec)
    return models, infos, tests, env, rows


def verify(scenes: list, spec: VerifySpec = VerifySpec(), on_chunk: Callable | None = None) -> list[dict]:
    """Physical outcomes of ``scenes`` (a sweep's candidates: one object and hand family, different
    hand parameters; all 2D :class:`~cagejax.caging.Scene` or all 3D
    :class:`~cagejax.caging3d.Scene3D`), one row per scene × test × direction, in that order:

    ``candidate`` (index into ``scenes``), ``test``, ``direction`` (index), ``direction_angle`` (rad,
    hand frame; NaN in 3D), then the outcome of :func:`cagejax.sim.protocol.outcome`: ``passed`` (bool: status
    ``held`` or ``squeezed``), ``status`` (``held`` | ``squeezed`` | ``displaced`` | ``escaped`` |
    ``unstable``, see :class:`VerifySpec`), ``max_displacement`` (m) / ``max_rotation`` (rad) of the
    object relative to the hand during the test and its recovery, ``final_displacement`` /
    ``final_rotation`` after the recovery, ``exceed_time`` / ``escape_time`` (s after the test
    started: first beyond the hold tolerance / outside the hand's region, NaN if never),
    ``hold_distance`` (m) / ``hold_angle`` (rad), ``soft_depth`` (m: the deepest soft–object contact
    after the recovery) / ``squeeze_depth`` (m: the threshold of ``squeezed``); 3D rows end with ``direction_vector`` (the unit vector of the load or shake, hand frame;
    for ``move`` the direction of the path's first waypoint). Rotations of 3D objects are measured up
    to their symmetries (none for a ball). ``spec.backend`` ``auto`` is resolved by
    :func:`cagejax.sim.spec.resolve_backend`.
    ``on_chunk(done, total, env_steps, seconds)`` is called after each chunk of environments (for a
    progress bar). :func:`confusion` compares the rows with the geometric verdicts."""
    models, infos, _, env, rows = prepare_simulations(scenes, spec)
    run = backends.run_mjx if resolve_backend(spec.backend) == "mjx" else backends.run_mujoco
    outcomes = run(models, infos, env, spec, on_chunk)
    keys = ROW_KEYS_3D if protocol.dimension_of(env) == 3 else ROW_KEYS
    return [{k: ({**r, **o})[k] for k in keys} for r, o in zip(rows, outcomes)]


def held_all(rows: list[dict], n: int) -> list[bool]:
    """Per candidate ``0..n-1``: did it pass every test and direction (``held`` or ``squeezed``,
    :data:`cagejax.sim.protocol.GRASP_STATUSES`)?"""
    return [o in protocol.GRASP_STATUSES for o in candidate_outcomes(rows, n)]


def candidate_outcomes(rows: list[dict], n: int) -> list[str]:
    """Per candidate ``0..n-1`` the outcome over all its tests and directions, the worst of them
    (:func:`cagejax.sim.protocol.worst_status`): ``escaped`` if it escaped in any, else ``unstable``
    if any blew up, else ``displaced`` if displaced in any, else ``squeezed`` if squeezed in any, else
    ``held`` (a candidate without rows is ``unstable``: nothing was measured)."""
    seen: list[list] = [[] for _ in range(n)]
    for r in rows:
        seen[r["candidate"]].append(r["status"])
    return [protocol.worst_status(s) for s in seen]


def _env_reason(r: dict) -> str:
    """One environment's outcome in words: which test, how far, when."""
    where = f"{r['test']} {protocol.direction_label(r)}" if r["test"] != "transport" else "transport"
    far = (f"moved up to {r['max_displacement'] * 1e3:.1f} mm / {math.degrees(r['max_rotation']):.1f}°, "
           f"{r['final_displacement'] * 1e3:.1f} mm / {math.degrees(r['final_rotation']):.1f}° after the recovery "
           f"(tolerance {r['hold_distance'] * 1e3:.1f} mm / {math.degrees(r['hold_angle']):.1f}°)")
    if r["status"] == "escaped":
        return f"{where}: escaped at {r['escape_time']:.2f} s; {far}"
    if r["status"] == "unstable":
        return f"{where}: unstable (the simulation blew up); {far}"
    press = r.get("soft_depth", math.nan)
    pressed = (f"; soft parts pressed {press * 1e3:.2f} mm deep after it (squeezed from "
               f"{r['squeeze_depth'] * 1e3:.2f} mm)") if math.isfinite(press) else ""
    if r["status"] == "displaced":
        return f"{where}: displaced, beyond the tolerance from {r['exceed_time']:.2f} s; {far}{pressed}"
    if r["status"] == "squeezed":
        return f"{where}: squeezed, beyond the tolerance from {r['exceed_time']:.2f} s; {far}{pressed}"
    return f"{where}: held; {far}"


def _worst(sub: list[dict], status: str | None) -> list[dict]:
    """Environments of one candidate with ``status`` (all if None), the farthest first."""
    pick = [r for r in sub if status is None or r["status"] == status]
    return sorted(pick, key=lambda r: -np.nan_to_num(r["max_displacement"], nan=np.inf, posinf=np.inf))


def _disagreement(c: int, verdict: str, outcome: str, sub: list[dict], label: str | None) -> list[dict]:
    """The disagreements of candidate ``c`` (one per claim it breaks: ``caged`` ⇔ not ``escaped``,
    ``grasp`` ⇔ ``held`` or ``squeezed``), each with its reason from the environments that decide it
    (for a ``grasp``, those that failed; for another verdict, all, the farthest first)."""
    out = []
    caged, held = verdict in CAGED, outcome in protocol.GRASP_STATUSES
    if verdict in DECIDED and (outcome == "unstable" or caged == (outcome == "escaped")):
        if outcome == "unstable":
            claim, envs = "cage", _worst(sub, "unstable")
        elif caged:
            claim, envs = "cage", _worst(sub, "escaped")          # certified caged, yet it escaped
        else:
            claim, envs = "cage", _worst(sub, None)               # not caged, yet it never escaped
        out.append((claim, envs))
    if verdict in DECIDED and (verdict == "grasp") != held:
        envs = _worst([r for r in sub if r["status"] not in protocol.GRASP_STATUSES], None) if verdict == "grasp" \
            else _worst(sub, None)
        out.append(("grasp", envs))
    rows = []
    for claim, envs in out:
        expected = {"cage": "not escaped" if caged else "escaped",
                    "grasp": "held or squeezed" if verdict == "grasp" else "neither held nor squeezed"}[claim]
        reasons = [_env_reason(r) for r in envs]
        rows.append({"candidate": c, "label": label, "verdict": verdict, "outcome": outcome, "claim": claim,
                     "expected": expected, "environments": len(envs),
                     "reason": "; ".join(reasons[:3]) + (f"; and {len(reasons) - 3} more" if len(reasons) > 3 else "")})
    return rows


def confusion(verdicts: list[str], rows: list[dict], labels: list[str] | None = None) -> dict:
    """Geometry against physics, like with like (JSON-serialisable).

    ``table``: geometric verdict × candidate outcome (:func:`candidate_outcomes`: ``held`` /
    ``squeezed`` / ``displaced`` / ``escaped`` / ``unstable``). Two agreements over the candidates
    with a decided verdict (``grasp``, ``cage_only``, ``not_caged``): ``cage_agreement``, "caged
    (``grasp`` or ``cage_only``)" ⇔ "not ``escaped`` in any test", and ``grasp_agreement``,
    "``grasp``" ⇔ "``held`` or ``squeezed`` in every test" (caged, and the soft parts either brought
    it back or still press it: the physical side of "the soft parts are deformed at every pose of its
    cage"; ``agreement`` is the grasp agreement too); an ``unstable`` candidate agrees with no claim. ``disagreements``: one entry per broken claim, with the reason (which test and direction,
    how far, when; ``labels[c]`` names candidate ``c``). ``per_test``: environment counts per test
    and status."""
    n = len(verdicts)
    outcomes = candidate_outcomes(rows, n)
    table: dict[str, dict[str, int]] = {}
    for v, o in zip(verdicts, outcomes):
        cell = table.setdefault(v, {s: 0 for s in protocol.STATUSES})
        cell[o] += 1
    by_cand: list[list[dict]] = [[] for _ in range(n)]
    for r in rows:
        by_cand[r["candidate"]].append(r)
    decided = [c for c in range(n) if verdicts[c] in DECIDED]
    cage_ok = [outcomes[c] != "unstable" and (verdicts[c] in CAGED) == (outcomes[c] != "escaped") for c in decided]
    passed = [o in protocol.GRASP_STATUSES for o in outcomes]
    grasp_ok = [(verdicts[c] == "grasp") == passed[c] for c in decided]
    disagreements = []
    for c in range(n):
        disagreements += _disagreement(c, verdicts[c], outcomes[c], by_cand[c], labels[c] if labels else None)
    per_test: dict[str, dict] = {}
    for test in dict.fromkeys(r["test"] for r in rows):
        sub = [r for r in rows if r["test"] == test]
        status = {s: sum(r["status"] == s for r in sub) for s in protocol.STATUSES}
        per_test[test] = {"environments": len(sub), "passed": int(sum(r["passed"] for r in sub)), **status}
    frac = (lambda ok: sum(ok) / len(ok) if ok else math.nan)
    caged = [c for c in range(n) if verdicts[c] in CAGED]
    not_caged = [c for c in range(n) if verdicts[c] == "not_caged"]
    return {
        "table": table,
        "candidates": n,
        "decided": len(decided),
        "held": int(sum(o == "held" for o in outcomes)),
        "squeezed": int(sum(o == "squeezed" for o in outcomes)),
        "passed": int(sum(passed)),
        "cage_agreement": frac(cage_ok),
        "grasp_agreement": frac(grasp_ok),
        "agreement": frac(grasp_ok),
        "grasp_held": int(sum(v == "grasp" and o == "held" for v, o in zip(verdicts, outcomes))),
        "grasp_squeezed": int(sum(v == "grasp" and o == "squeezed" for v, o in zip(verdicts, outcomes))),
        "grasp_passed": int(sum(v == "grasp" and p for v, p in zip(verdicts, passed))),
        "grasp_total": int(sum(v == "grasp" for v in verdicts)),
        "caged_escaped": int(sum(outcomes[c] == "escaped" for c in caged)),
        "caged_total": len(caged),
        "not_caged_escaped": int(sum(outcomes[c] == "escaped" for c in not_caged)),
        "not_caged_total": len(not_caged),
        "per_test": per_test,
        "outcome_per_candidate": outcomes,
        "held_per_candidate": [o == "held" for o in outcomes],
        "passed_per_candidate": passed,
        "disagreements": disagreements,
    }


def agreement(rows_a: list[dict], rows_b: list[dict]) -> dict:
    """Pass/fail agreement between two backends' rows of the same verification: overall, per test
    type, and per candidate (held all tests)."""
    assert len(rows_a) == len(rows_b)
    same = [a["passed"] == b["passed"] for a, b in zip(rows_a, rows_b)]
    per_test = {}
    for test in dict.fromkeys(r["test"] for r in rows_a):
        s = [x for x, r in zip(same, rows_a) if r["test"] == test]
        per_test[test] = sum(s) / len(s)
    n = 1 + max(r["candidate"] for r in rows_a)
    ha, hb = held_all(rows_a, n), held_all(rows_b, n)
    return {"environments": float(np.mean(same)), "per_test": per_test,
            "candidates": float(np.mean([a == b for a, b in zip(ha, hb)]))}
