"""Closed-form oracles (docs/oracles.md, cases A and B) against ``cagejax.check``.

The central property: a certain verdict (anything but ``unknown``) is never wrong, and a certain
boolean never contradicts the closed form. ``unknown`` is accepted only within 3 % of a threshold.
Measures are checked against their closed forms within the grid's resolution.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cagejax import GridSpec, Scene, check
from cagejax.caging import VERDICTS
from cagejax.hands import HANDS
from cagejax.shapes import SHAPES

# one grid for every oracle point: few compiled shapes; refinements only where the answer is unknown
GRID = GridSpec(resolution=(64, 64, 32), coarse_levels=1, max_refinements=4)
NEAR = 0.03  # relative distance to a threshold within which `unknown` is acceptable

# docs/oracles.md case A example: n = 3, r = 0.10, s = 0.02, R = 0.05
A_R, A_r, A_s = 0.05, 0.10, 0.02
# parallel gripper defaults (docs/contracts.md / the hand's docstring)
B_FINGER_LENGTH, B_TIP_THICKNESS = 0.06, 0.006
B_H = B_FINGER_LENGTH - B_TIP_THICKNESS


# --- closed forms ------------------------------------------------------------------------------

def oracle_disc_robots(n, rho, r=A_r, s=A_s, R=A_R):
    """Closed form of docs/oracles.md §A; thresholds are values of the swept ``rho``."""
    t_interf = R + r
    t_cage = (R + r) / math.sin(math.pi / n)
    t_soft = R + r + s
    interference = rho < t_interf
    caged = (not interference) and rho < t_cage
    soft = rho < t_soft
    thresholds = [(rho, t_interf), (rho, t_cage)]
    if s > 0:
        thresholds.append((rho, t_soft))
    depth = R + r + s - rho                     # -(best c') with the disc at the formation centre
    escape = rho * math.sin(math.pi / n) - r - R  # bottleneck at the midpoint between two robots
    return _oracle(interference, caged, soft, thresholds, depth, escape)


def _gripper_axis_clearances(y, w, t, p, R, pp, H=B_H, tt=B_TIP_THICKNESS):
    """Rigid and rigid+soft clearance of the disc centred at ``(0, y)`` (``y[N]``), in closed form:
    by symmetry ``x = 0`` is the best place at every height."""
    L = H + tt
    below = np.maximum(H - y, 0.0)
    tip = np.hypot(w / 2 - t, np.where(y > L, y - L, below)) if t > 0 else np.full_like(y, np.inf)
    rigid = np.minimum(np.minimum(y, w / 2), tip) - R            # palm top y = 0, fingers at ±w/2
    pad = np.hypot(w / 2 - p, np.maximum(y - H, 0.0)) if p > 0 else np.full_like(y, np.inf)
    soft = np.minimum(np.minimum(rigid + R, pad), y - pp if pp > 0 else np.inf) - R
    return rigid, soft


def oracle_gripper(w, t=0.008, p=0.005, R=0.02, pp=0.0, H=B_H):
    """Closed form of docs/oracles.md §B (disc at the pocket centre); thresholds are values of ``w`` (and of
    ``pp`` for the palm pad).

    A first reading of the closed form says that with a palm pad the soft condition also holds when ``H - pp < 2R``; that
    ignores that a caged disc can rise into the gap between the tips, up to its centre height
    ``y_max = H - sqrt(R² - (w/2 - t)²)``, so the exact palm-pad condition is ``pp > y_max - R``
    (which tends to ``H - 2R`` as ``w/2 - t`` tends to 0). We use the exact one."""
    assert H > 2 * R
    interference = w < 2 * R
    caged = (not interference) and (w - 2 * t < 2 * R)
    thresholds = [(w, 2 * R), (w, 2 * R + 2 * t)]
    if p > 0:
        thresholds.append((w, 2 * R + 2 * p))
    depth = escape = None
    soft = w - 2 * p < 2 * R
    if caged:
        y_max = H - math.sqrt(R * R - (w / 2 - t) ** 2)          # highest centre: touching both tip corners
        if pp > 0:
            soft = soft or pp > y_max - R
            thresholds.append((pp, y_max - R))
        y = np.linspace(R, y_max, 20001)                          # the disc's vertical range inside the cage
        rigid, soft_c = _gripper_axis_clearances(y, w, t, p, R, pp, H)
        assert np.all(rigid >= -1e-9)
        depth = -float(np.max(soft_c))                            # -(best rigid+soft clearance in ICS)
        assert (depth > 0) == soft
    elif not interference:
        escape = w / 2 - t - R                                    # passing between the tips
    return _oracle(interference, caged, soft, thresholds, depth, escape)


def _oracle(interference, caged, soft, thresholds, depth, escape):
    if interference:
        verdict = "interference"
    elif not caged:
        verdict = "not_caged"
    else:
        verdict = "grasp" if soft else "cage_only"
    near = any(abs(x - thr) <= NEAR * abs(thr) for x, thr in thresholds)
    return dict(verdict=verdict, interference=interference, caged=caged, soft=soft,
                grasp=caged and soft, near=near, depth=depth, escape=escape)


# --- scenes ------------------------------------------------------------------------------------

def scene_disc_robots(n, rho, r=A_r, s=A_s, R=A_R, grid=GRID):
    hand = HANDS["disc_robots"].from_params(
        {"count": n, "robot_radius": r, "soft_thickness": s, "spread": rho})
    return Scene(shape=SHAPES["disc"].from_params({"radius": R}), pose=(0.0, 0.0, 0.0), hand=hand, grid=grid)


def scene_gripper(w, t=0.008, p=0.005, R=0.02, pp=0.0, grid=GRID):
    hand = HANDS["parallel_gripper"].from_params(
        {"width": w, "tip_length": t, "pad_thickness": p, "palm_pad_thickness": pp,
         "finger_length": B_FINGER_LENGTH, "tip_thickness": B_TIP_THICKNESS})
    return Scene(shape=SHAPES["disc"].from_params({"radius": R}), pose=(0.0, B_H / 2, 0.0), hand=hand, grid=grid)


# --- assertions --------------------------------------------------------------------------------

def _and3(a, b):
    if a is False or b is False:
        return False
    if a is True and b is True:
        return True
    return None


def assert_consistent_booleans(res):
    """The booleans of a result agree with its verdict (docs/contracts.md)."""
    assert res.verdict in VERDICTS
    for b in (res.grasp, res.caged, res.soft_deformation, res.interference):
        assert b is None or isinstance(b, bool)
    v = res.verdict
    if v == "interference":
        assert res.interference is True and res.grasp is False and res.caged is not True
    elif v == "grasp":
        assert (res.grasp, res.caged, res.soft_deformation, res.interference) == (True, True, True, False)
    elif v == "cage_only":
        assert (res.grasp, res.caged, res.soft_deformation, res.interference) == (False, True, False, False)
    elif v == "not_caged":
        assert res.caged is False and res.grasp is False and res.interference is not True
    else:  # unknown
        assert res.interference is not True
        assert res.caged is None or res.soft_deformation is None
        assert res.grasp is not True
    if v != "interference":
        assert res.grasp == _and3(res.caged, res.soft_deformation)


def assert_matches_oracle(res, orc, scene, check_escape=True):
    assert_consistent_booleans(res)
    # the central property: certain answers are never wrong
    assert res.verdict == orc["verdict"] or (res.verdict == "unknown" and orc["near"]), (res.verdict, orc)
    if res.interference is not None:
        assert res.interference == orc["interference"], (res.interference, orc)
    if res.caged is not None:
        assert res.caged == orc["caged"], (res.caged, orc)
    if res.grasp is not None:
        assert res.grasp == orc["grasp"], (res.grasp, orc)
    # the soft condition is relative to ICS(q_obj): only defined by the closed form inside a cage
    if res.soft_deformation is not None and orc["caged"]:
        assert res.soft_deformation == orc["soft"], (res.soft_deformation, orc)
    if res.verdict == "interference":
        return
    # measures: signs follow from the certificates; the certified intervals hold the closed forms,
    # and the reported (nominal) values lie in their intervals
    eps = 1e-6
    if res.caged is True:
        assert res.escape_clearance < 0
    if res.caged is False:
        assert res.escape_clearance > 0
    if res.verdict == "grasp" and res.deformation_depth is not None:
        assert res.deformation_depth > 0
    if res.verdict == "cage_only":
        assert res.deformation_depth is not None and res.deformation_depth < 0
        assert res.capture_measure is not None and res.capture_measure > 0
    if res.caged is True and res.deformation_depth is not None:
        lo, hi = res.deformation_depth_bounds
        assert lo - eps <= orc["depth"] <= hi + eps, (lo, orc["depth"], hi)
        assert lo - eps <= res.deformation_depth <= hi + eps, (lo, res.deformation_depth, hi)
    if check_escape and orc["escape"] is not None and res.caged is not None:
        lo, hi = res.escape_clearance_bounds
        assert lo - eps <= orc["escape"] <= hi + eps, (lo, orc["escape"], hi)
        assert lo - eps <= res.escape_clearance <= hi + eps, (lo, res.escape_clearance, hi)


# --- the docs/oracles.md example numbers ------------------------------------------------------------

def test_oracle_example_thresholds():
    """docs/oracles.md §A example: interference below 0.15, grasp to 0.17, cage_only to 0.1732."""
    assert A_R + A_r == pytest.approx(0.15)
    assert A_R + A_r + A_s == pytest.approx(0.17)
    assert (A_R + A_r) / math.sin(math.pi / 3) == pytest.approx(0.1732, abs=1e-4)
    assert 1 / math.sin(math.pi / 3) == pytest.approx(1.1547, abs=1e-4)
    assert 1 / math.sin(math.pi / 4) == pytest.approx(1.4142, abs=1e-4)
    assert oracle_disc_robots(3, 0.149)["verdict"] == "interference"
    assert oracle_disc_robots(3, 0.16)["verdict"] == "grasp"
    assert oracle_disc_robots(3, 0.171)["verdict"] == "cage_only"
    assert oracle_disc_robots(3, 0.174)["verdict"] == "not_caged"
    # case B with the gripper defaults: w in (2R, 2R + 2p) grasp, [2R + 2p, 2R + 2t) cage_only
    assert oracle_gripper(0.045)["verdict"] == "grasp"
    assert oracle_gripper(0.053)["verdict"] == "cage_only"
    assert oracle_gripper(0.06)["verdict"] == "not_caged"
    assert oracle_gripper(0.039)["verdict"] == "interference"


# --- case A: disc robots around a disc ---------------------------------------------------------

A3_SPREADS = [0.140, 0.1470, 0.1485, 0.1520, 0.155, 0.160, 0.1650, 0.1680, 0.1705, 0.1715,
              0.1740, 0.1780, 0.185, 0.200, 0.250]
A4_SPREADS = [0.130, 0.1460, 0.1530, 0.158, 0.1655, 0.1685, 0.1720, 0.1750, 0.180, 0.190, 0.200,
              0.2070, 0.2100, 0.2140, 0.2180, 0.230, 0.280]


@pytest.mark.parametrize("rho", A3_SPREADS)
def test_disc_robots_n3(rho):
    scene = scene_disc_robots(3, rho)
    assert_matches_oracle(check(scene), oracle_disc_robots(3, rho), scene)


@pytest.mark.parametrize("rho", A4_SPREADS)
def test_disc_robots_n4(rho):
    scene = scene_disc_robots(4, rho)
    assert_matches_oracle(check(scene), oracle_disc_robots(4, rho), scene)


@pytest.mark.parametrize("n, rho, s", [
    (3, 0.162, 0.0),     # no foam: the soft condition cannot hold, cage_only
    (4, 0.172, 0.03),    # thicker foam: soft threshold 0.18, grasp
    (4, 0.195, 0.03),    # cage_only
])
def test_disc_robots_other_foam(n, rho, s):
    scene = scene_disc_robots(n, rho, s=s)
    orc = oracle_disc_robots(n, rho, s=s)
    assert not orc["near"]
    assert_matches_oracle(check(scene), orc, scene)


@pytest.mark.parametrize("n, rho", [(3, 0.16), (4, 0.16), (4, 0.19), (3, 0.20), (4, 0.25)])
def test_disc_robots_far_from_thresholds_is_certain(n, rho):
    scene = scene_disc_robots(n, rho)
    orc = oracle_disc_robots(n, rho)
    assert not orc["near"]
    res = check(scene)
    assert res.verdict == orc["verdict"]


# --- case B: parallel gripper around a disc ----------------------------------------------------

B_DEFAULT_WIDTHS = [0.036, 0.0392, 0.0395, 0.0406, 0.042, 0.045, 0.047, 0.0488, 0.0492, 0.0508,
                    0.0513, 0.053, 0.0545, 0.0552, 0.0565, 0.0570, 0.058, 0.062, 0.070]


@pytest.mark.parametrize("w", B_DEFAULT_WIDTHS)
def test_gripper_default(w):
    scene = scene_gripper(w)
    assert_matches_oracle(check(scene), oracle_gripper(w), scene)


B_OTHER = [  # (w, t, p, R, pp)
    (0.042, 0.004, 0.002, 0.020, 0.0),   # thresholds 0.040, 0.044, 0.048: grasp
    (0.046, 0.004, 0.002, 0.020, 0.0),   # cage_only
    (0.050, 0.004, 0.002, 0.020, 0.0),   # not_caged
    (0.036, 0.012, 0.006, 0.015, 0.0),   # thresholds 0.030, 0.042, 0.054: grasp
    (0.048, 0.012, 0.006, 0.015, 0.0),   # cage_only
    (0.058, 0.012, 0.006, 0.015, 0.0),   # not_caged
    (0.028, 0.012, 0.006, 0.015, 0.0),   # interference
    (0.049, 0.008, 0.005, 0.022, 0.0),   # thresholds 0.044, 0.054, 0.060: grasp
    (0.057, 0.008, 0.005, 0.022, 0.0),   # cage_only
    (0.045, 0.004, 0.007, 0.020, 0.0),   # p > t: grasp below 0.048
    (0.052, 0.004, 0.007, 0.020, 0.0),   # p > t: not_caged above 0.048
    (0.050, 0.0, 0.005, 0.020, 0.0),     # no tips: never caged
    (0.045, 0.008, 0.0, 0.020, 0.0),     # no pads: the soft condition cannot hold, cage_only
]


@pytest.mark.parametrize("w, t, p, R, pp", B_OTHER)
def test_gripper_other_dimensions(w, t, p, R, pp):
    scene = scene_gripper(w, t, p, R, pp)
    orc = oracle_gripper(w, t, p, R, pp)
    assert_matches_oracle(check(scene), orc, scene)


@pytest.mark.parametrize("w, pp, expected", [
    (0.053, 0.030, "grasp"),      # H - pp = 0.024 < 2R and pp > y_max - R = 0.0264: no room left
    (0.053, 0.010, "cage_only"),  # H - pp = 0.044 > 2R: room between palm pad and tips
    # H - pp = 0.038 < 2R, yet the disc can rise into the tip gap (centre up to y = 0.0464), clear of
    # the palm pad: the simple "H - pp < 2R" over-claims here; the exact answer is cage_only
    (0.053, 0.016, "cage_only"),
    (0.045, 0.016, "grasp"),      # both soft reasons at once
])
def test_gripper_palm_pad(w, pp, expected):
    scene = scene_gripper(w, pp=pp)
    orc = oracle_gripper(w, pp=pp)
    assert orc["verdict"] == expected and not orc["near"]
    res = check(scene)
    assert res.verdict == expected
    assert_matches_oracle(res, orc, scene)


def test_disc_robots_example_ranges():
    """One point inside each range of the docs/oracles.md §A example (n = 3), certain and right."""
    got = {rho: check(scene_disc_robots(3, rho)).verdict for rho in (0.14, 0.16, 0.19)}
    assert got == {0.14: "interference", 0.16: "grasp", 0.19: "not_caged"}
    # the cage_only band 0.17 <= rho < 0.1732 lies within 3 % of two thresholds: never wrong
    assert check(scene_disc_robots(3, 0.1716)).verdict in ("cage_only", "unknown")


# --- regular polygons: sandwiched between their inscribed and circumscribed discs -------------------
#
# A body containing a disc (centred at its origin) is caged whenever the disc is, and a body inside a
# disc escapes whenever the disc does; the same holds for interference and for the soft condition.
# So a regular m-gon's certain answers must respect both discs' closed forms (this exercises the θ
# axis, which a disc never has).

def regular_polygon(m, R, phase):
    ang = phase + 2 * np.pi * np.arange(m) / m
    return SHAPES["polygon"].from_params({"vertices": np.stack([R * np.cos(ang), R * np.sin(ang)], 1).tolist()})


def sandwich_verdict(inner, outer):
    """The verdict both discs imply, or None if they disagree."""
    if inner["interference"]:
        return "interference"
    if outer["interference"]:
        return None
    if not outer["caged"]:
        return "not_caged"
    if not inner["caged"]:
        return None
    if inner["soft"]:
        return "grasp"
    if not outer["soft"]:
        return "cage_only"
    return None


def assert_respects_sandwich(res, inner, outer):
    assert_consistent_booleans(res)
    if res.interference is True:
        assert outer["interference"]
    if res.interference is False:
        assert not inner["interference"]
    if res.caged is True:
        assert outer["caged"] or outer["interference"]
    if res.caged is False and res.interference is False:
        assert not inner["caged"]
    if res.soft_deformation is True and inner["caged"] and not outer["interference"]:
        assert outer["soft"]
    if res.soft_deformation is False and inner["caged"] and not outer["interference"]:
        assert not inner["soft"]
    expected = sandwich_verdict(inner, outer)
    if expected is not None:
        assert res.verdict in (expected, "unknown"), (res.verdict, expected)


GRID_POLY = GridSpec(resolution=(64, 64, 32), coarse_levels=1, max_refinements=2)

POLY_GRIPPER = [  # (m, R, phase, w, t, p)
    (6, 0.02, 0.3, 0.045, 0.008, 0.006),   # grasp
    (6, 0.02, 0.3, 0.050, 0.010, 0.003),   # cage_only
    (6, 0.02, 0.3, 0.054, 0.006, 0.003),   # not_caged
    (6, 0.02, 0.3, 0.033, 0.008, 0.005),   # interference
    (5, 0.022, 1.0, 0.046, 0.009, 0.007),  # pentagon: R_in = 0.0178, grasp
    (8, 0.02, 0.1, 0.049, 0.008, 0.002),   # octagon: R_in = 0.0185, cage_only
]


@pytest.mark.parametrize("m, R, phase, w, t, p", POLY_GRIPPER)
def test_regular_polygon_in_gripper(m, R, phase, w, t, p):
    scene = Scene(shape=regular_polygon(m, R, phase), pose=(0.0, B_H / 2, 0.0),
                  hand=HANDS["parallel_gripper"].from_params({"width": w, "tip_length": t, "pad_thickness": p}),
                  grid=GRID_POLY)
    inner = oracle_gripper(w, t, p, R * math.cos(math.pi / m))
    outer = oracle_gripper(w, t, p, R)
    assert sandwich_verdict(inner, outer) is not None
    res = check(scene)
    assert_respects_sandwich(res, inner, outer)
    assert res.verdict != "unknown"


POLY_ROBOTS = [  # (m, R, phase, n, rho, s)
    (5, 0.08, 0.2, 3, 0.15, 0.02),    # interference (inscribed disc already hits)
    (5, 0.08, 0.2, 3, 0.186, 0.03),   # grasp: R + r < rho < (R_in + r)/sin(π/3), rho < R_in + r + s
    (5, 0.08, 0.2, 3, 0.186, 0.0),    # cage_only: no foam
    (5, 0.08, 0.2, 3, 0.23, 0.02),    # not_caged
    (6, 0.08, 0.0, 4, 0.22, 0.02),    # hexagon, four robots: caged, room inside: cage_only
]


@pytest.mark.parametrize("m, R, phase, n, rho, s", POLY_ROBOTS)
def test_regular_polygon_in_disc_robots(m, R, phase, n, rho, s):
    hand = HANDS["disc_robots"].from_params({"count": n, "robot_radius": A_r, "soft_thickness": s, "spread": rho})
    scene = Scene(shape=regular_polygon(m, R, phase), pose=(0.0, 0.0, 0.0), hand=hand, grid=GRID_POLY)
    inner = oracle_disc_robots(n, rho, s=s, R=R * math.cos(math.pi / m))
    outer = oracle_disc_robots(n, rho, s=s, R=R)
    assert sandwich_verdict(inner, outer) is not None
    res = check(scene)
    assert_respects_sandwich(res, inner, outer)
    assert res.verdict != "unknown"
