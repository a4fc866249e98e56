"""``verify``: run the protocol on a sweep's candidates; ``confusion``: geometry vs physics."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..caging import Scene
from ..spec import ParamError
from . import backends, protocol
from .model import build_model
from .spec import VerifySpec

ROW_KEYS = ("candidate", "test", "direction", "direction_angle", "passed", "status", "max_displacement",
            "max_rotation", "escape_time")


def prepare(scenes: list[Scene], spec: VerifySpec):
    """Models, infos, the tests that run, environments and row labels of a verification (host side)."""
    import mujoco
    if not scenes:
        raise ValueError("verify needs at least one scene")
    family = scenes[0].hand.name
    if any(s.hand.name != family for s in scenes):
        raise ValueError("scenes verified together must share the hand family")
    tests = spec.tests or protocol.default_tests(family)
    if "transport" in tests and family != "disc_robots":
        raise ParamError("verify.tests", list(tests), "transport applies to mobile robots (disc_robots) only")
    built = [build_model(s, spec) for s in scenes]
    xml_models: dict[str, object] = {}
    models = []
    for xml, _ in built:
        if xml not in xml_models:                      # candidates with equal MJCF share one MjModel
            xml_models[xml] = mujoco.MjModel.from_xml_string(xml)
        models.append(xml_models[xml])
    infos = [info for _, info in built]
    env, rows = protocol.environments(infos, tests, spec)
    return models, infos, tests, env, rows


def verify(scenes: list[Scene], spec: VerifySpec = VerifySpec(), on_chunk: Callable | None = None) -> list[dict]:
    """Physical outcomes of ``scenes`` (a sweep's candidates: one object and hand family, different
    hand parameters), one row per scene × test × direction, in that order:

    ``candidate`` (index into ``scenes``), ``test``, ``direction`` (index), ``direction_angle`` (rad,
    hand frame), ``passed`` (bool), ``status`` (``held`` | ``escaped`` | ``unstable``: NaN or an object
    faster than ``spec.unstable_speed``; never a pass), ``max_displacement`` (m) and ``max_rotation``
    (rad) of the object relative to the hand during the test, ``escape_time`` (s after the test
    started, NaN if held). ``on_chunk(done, total, env_steps, seconds)`` is called after each chunk
    of environments (for a progress bar)."""
    models, infos, _, env, rows = prepare(scenes, spec)
    run = backends.run_mjx if spec.backend == "mjx" else backends.run_mujoco
    outcomes = run(models, infos, env, spec, on_chunk)
    return [{k: ({**r, **o})[k] for k in ROW_KEYS} for r, o in zip(rows, outcomes)]


def held_all(rows: list[dict], n: int) -> list[bool]:
    """Per candidate ``0..n-1``: did it pass every test in every direction?"""
    ok = [True] * n
    seen = [False] * n
    for r in rows:
        seen[r["candidate"]] = True
        ok[r["candidate"]] = ok[r["candidate"]] and bool(r["passed"])
    return [a and b for a, b in zip(ok, seen)]


def confusion(verdicts: list[str], rows: list[dict]) -> dict:
    """The table *geometric verdict × physical outcome* (``held`` = passed every test and direction,
    ``failed`` otherwise), per test type as well, and the agreement: the fraction of candidates where
    "verdict is grasp" ⇔ "held". JSON-serialisable."""
    n = len(verdicts)
    held = held_all(rows, n)
    table: dict[str, dict[str, int]] = {}
    for v, h in zip(verdicts, held):
        cell = table.setdefault(v, {"held": 0, "failed": 0})
        cell["held" if h else "failed"] += 1
    agree = sum((v == "grasp") == h for v, h in zip(verdicts, held))
    per_test: dict[str, dict] = {}
    for test in dict.fromkeys(r["test"] for r in rows):
        sub = [r for r in rows if r["test"] == test]
        passed = [r["passed"] for r in sub]
        status = {s: sum(r["status"] == s for r in sub) for s in ("held", "escaped", "unstable")}
        per_test[test] = {"environments": len(sub), "passed": int(sum(passed)), **status}
    tp = sum(v == "grasp" and h for v, h in zip(verdicts, held))
    return {
        "table": table,
        "candidates": n,
        "held": int(sum(held)),
        "agreement": (agree / n) if n else math.nan,
        "grasp_held": int(tp),
        "grasp_total": int(sum(v == "grasp" for v in verdicts)),
        "per_test": per_test,
        "held_per_candidate": [bool(h) for h in held],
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
