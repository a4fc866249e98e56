"""Refinement with optax (cagejax.refinement): gradients (finite at kinks, agreeing with finite
differences away from them), bounds and validity projection, certified acceptance on fig4, spec errors."""

from __future__ import annotations

import dataclasses
import importlib
import itertools
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cagejax.caging import check
from cagejax.config import load_scene
from cagejax.spec import ParamError
from cagejax.sweeps import parse_sweep, point_scene
R = importlib.import_module("cagejax.refinement")

CONFIG = os.path.join(os.path.dirname(__file__), "..", "configs", "fig4_cross_parallel_gripper.yaml")
RES = "grid.resolution=[64,64,32]"
REFINEMENTS = "grid.max_refinements=2"      # certain verdicts up to the thresholds (the config caps at 1)
GRIPPER = ("width", "finger_length", "finger_thickness", "palm_thickness", "tip_length", "tip_thickness",
           "pad_thickness", "palm_pad_thickness")


@pytest.fixture(scope="module")
def fig4():
    return load_scene(CONFIG, [RES, REFINEMENTS])


@pytest.fixture(scope="module")
def refined(fig4):
    return R.refine(fig4, {"width": 0.046})


def _witnesses(scene, q_b, q_obj, q_d, has_escape=True, has_depth=True, spacing=None):
    samples = scene.shape.boundary_samples(spacing or scene.shape.circumradius() / 100)
    f = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    return R.Witnesses(f(q_b), f(q_obj), f(q_d), f(samples), jnp.bool_(has_escape), jnp.bool_(has_depth))


def _params(scene, names=GRIPPER):
    return {n: scene.hand.value(n) for n in names}


# --- spec ----------------------------------------------------------------------------------------

def test_parse_refine_defaults_and_values():
    assert R.parse_refine(None) == R.RefineSpec()
    spec = R.parse_refine({"steps": 10, "rounds": 2, "learning_rate": 1e-4, "schedule": "exponential",
                           "params": ["width"], "bounds": {"width": [0.04, 0.05]},
                           "weights": {"depth": 5}, "min_squeeze": 0.001, "combine": "sum"})
    assert (spec.steps, spec.rounds, spec.schedule, spec.params) == (10, 2, "exponential", ("width",))
    assert spec.bounds == (("width", (0.04, 0.05)),)
    assert spec.weights == (1.0, 1.0, 5.0) and spec.min_squeeze == 0.001 and spec.combine == "sum"


@pytest.mark.parametrize("raw, key", [
    ({"stepz": 3}, "refine.stepz"),
    ({"steps": 0}, "refine.steps"),
    ({"rounds": 1.5}, "refine.rounds"),
    ({"learning_rate": -1e-3}, "refine.learning_rate"),
    ({"learning_rate": "fast"}, "refine.learning_rate"),
    ({"schedule": "linear"}, "refine.schedule"),
    ({"combine": "max"}, "refine.combine"),
    ({"decay": 0}, "refine.decay"),
    ({"min_squeeze": -0.001}, "refine.min_squeeze"),
    ({"smoothing": 0}, "refine.smoothing"),
    ({"params": [1]}, "refine.params"),
    ({"params": []}, "refine.params"),
    ({"bounds": {"width": [0.05, 0.04]}}, "refine.bounds.width"),
    ({"bounds": [0.04, 0.05]}, "refine.bounds"),
    ({"weights": {"escap": 1.0}}, "refine.weights.escap"),
    ({"weights": {"escape": -1.0}}, "refine.weights.escape"),
    ({"weights": 3}, "refine.weights"),
    ({"backtracks": -1}, "refine.backtracks"),
    ({"sample_spacing": 0}, "refine.sample_spacing"),
    ([1, 2], "refine"),
])
def test_parse_refine_errors_name_the_key(raw, key):
    with pytest.raises(ParamError) as e:
        R.parse_refine(raw)
    assert e.value.key == key and e.value.allowed


def test_parse_refine_checks_names_against_the_hand(fig4):
    hand_cls = type(fig4.hand)
    with pytest.raises(ParamError) as e:
        R.parse_refine({"params": ["widht"]}, hand_cls)
    assert e.value.key == "refine.params" and "width" in e.value.allowed
    with pytest.raises(ParamError) as e:
        R.parse_refine({"bounds": {"widht": [0.04, 0.05]}}, hand_cls)
    assert e.value.key == "refine.bounds.widht"


# --- gradients -----------------------------------------------------------------------------------

def _dyadic_scene():
    """fig4 with dimensions exactly representable in float32, so contacts below are exact."""
    return load_scene(CONFIG, [RES, REFINEMENTS, "object.params.size=0.03125", "object.params.thickness=0.0078125",
                               "hand.params.width=0.03125", "hand.params.finger_length=0.0625",
                               "hand.params.finger_thickness=0.0078125", "hand.params.palm_thickness=0.0078125",
                               "hand.params.tip_length=0.0078125", "hand.params.tip_thickness=0.00390625",
                               "hand.params.pad_thickness=0.00390625", "object.pose=[0.0, 0.03125, 0.0]"])


# object configurations (world = hand frame) at kinks of the clearance, for the dyadic scene:
KINKS = {
    "touching fingers": (0.0, 0.03125, 0.0),              # arm ends exactly on both inner faces
    "inside a finger": (0.002, 0.03125, 0.0),             # right arm 2 mm deep in the finger
    "corner on tip corner": (0.00390625, 0.04296875, 0.0),  # cross vertex (t/2, s/2) = tip's inner corner
                                                          # (and the right arm t/2 into the finger)
    "on the palm face": (0.0, 0.015625, 0.0),             # bottom arm flat on y = 0
    "arm end on a palm corner": (0.0234375, -0.0234375, 0.0),  # top arm end straddles the palm's lower-right corner
    "rotated 45 degrees": (0.0, 0.015625 * math.sqrt(2) / 2 + 0.00390625, math.pi / 4),
    "deep inside": (0.0, -0.005, 0.0),                    # centre inside the palm
}


@pytest.fixture(scope="module")
def dyadic():
    """The dyadic scene and jitted functions of ``(params, witnesses)``: the objective's gradient for
    each ``combine`` and the terms' values and Jacobian (compiled once for the tests below)."""
    scene = _dyadic_scene()
    grads = {c: jax.jit(jax.grad(lambda p, w, c=c: R.objective(scene, w, p, R.RefineSpec(combine=c))))
             for c in R.COMBINE}
    terms = jax.jit(lambda p, w: R.terms(scene, w, p))
    jac = jax.jit(jax.jacobian(lambda p, w: R.terms(scene, w, p)))
    return scene, grads, terms, jac


def test_gradient_finite_everywhere_including_kinks(dyadic):
    scene, grads, _, jac = dyadic
    params = _params(scene)
    qs = list(KINKS.values())
    checked = 0
    for (qb, qo, qd), flags in itertools.product(itertools.product(qs, repeat=3),
                                                 [(True, True), (False, False)]):
        if not (qb == qo or qo == qd):   # every kink in every role, without the full cube
            continue
        w = _witnesses(scene, qb, qo, qd, *flags)
        for combine, grad in grads.items():
            g = grad(params, w)
            assert all(np.isfinite(float(v)) for v in g.values()), (combine, qb, qo, qd, g)
        for name, d in jac(params, w).items():
            assert all(np.isfinite(float(v)) for v in d.values()), (name, qb, qo, qd)
        checked += 1
    assert checked > 150
    # with the pads removed (inactive parts: pad_thickness exactly 0)
    p0 = dict(params, pad_thickness=0.0)
    for q in qs:
        g = grads["softmin"](p0, _witnesses(scene, q, q, q))
        assert all(np.isfinite(float(v)) for v in g.values()), (q, g)


def test_touching_clearance_is_zero_and_slopes_are_exact(dyadic):
    scene, _, terms, jac = dyadic
    params = _params(scene)
    w = _witnesses(scene, KINKS["corner on tip corner"], KINKS["touching fingers"], KINKS["touching fingers"])
    t = terms(params, w)
    assert abs(float(t["pose_slack"])) < 1e-7
    # shifted right by t/2 the right arm is t/2 deep in the finger (its vertex on the tip's corner)
    assert float(t["penetration"]) == pytest.approx(0.00390625, abs=1e-7)
    # away from the contact, the slack to a finger face grows with half the width
    d = jac(dict(params, width=0.034), w)
    assert float(d["pose_slack"]["width"]) == pytest.approx(0.5, abs=1e-4)


def test_objective_is_invariant_under_moving_the_whole_scene(fig4):
    """Witnesses and objective live in the hand frame: a check of the scene with the hand placed far
    away and turned gives the same witnesses, and the objective the same value, bit for bit."""
    pose = (1e4, -3e3, 0.7)
    s0 = point_scene(fig4, {"width": 0.045})
    moved = s0.replace(hand_pose=pose)
    w0, w1 = R.witnesses(s0, check(s0, keep_fields=True)), R.witnesses(moved, check(moved, keep_fields=True))
    for a, b in zip(jax.tree.leaves(w0), jax.tree.leaves(w1)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    params = _params(s0, ("width", "tip_length"))
    a, b = R.terms(s0, w0, params), R.terms(moved, w1, params)
    assert all(float(a[k]) == float(b[k]) for k in a), (a, b)
    assert float(R.objective(s0, w0, params)) == float(R.objective(moved, w1, params))


def _slopes(f, p, n, h):
    """One-sided differences of every entry of ``f`` (a dict) along parameter ``n`` at steps ``h`` and
    ``h/4``, both sides: name -> 4 values."""
    at = lambda d: {k: float(v) for k, v in f(dict(p, **{n: p[n] + d})).items()}  # noqa: E731
    mid = at(0.0)
    out = {k: [] for k in mid}
    for step in (h, h / 4):
        up, down = at(step), at(-step)
        for k in mid:
            out[k] += [(up[k] - mid[k]) / step, (mid[k] - down[k]) / step]
    return {k: np.array(v) for k, v in out.items()}


def test_gradient_agrees_with_finite_differences_away_from_kinks(fig4):
    """Between kinks every term is linear in the parameters; a point is "away from kinks" when the
    one-sided differences at 1e-4 m and 2.5e-5 m on both sides agree (a kink inside ±h would show).
    The minimum over boundary samples makes a fine staircase (kinks a fraction of the sample spacing
    apart), so such points are found by sampling."""
    s = point_scene(fig4, {"width": 0.044})
    res = check(s, keep_fields=True)
    w = R.witnesses(s, res)
    # the escape witness is the cell that sets the escape clearance of the C-space fields (the final
    # cells painted onto the target grid), which lies in the check's certified escape interval
    cs = res.cspace
    cell = R.bottleneck_cell(cs)
    v = float(np.max(np.where(cs.grid.outer_ring(), cs.fill, -np.inf)))
    assert float(cs.fields[1][tuple(cell)]) == v
    lo, hi = res.escape_clearance_bounds
    assert lo <= v <= hi
    names = ("width", "tip_length", "pad_thickness", "finger_length")
    base = _params(s, names)

    def every(p):
        return dict(R.terms(s, w, p), objective=R.objective(s, w, p))

    values, jac = jax.jit(every), jax.jit(jax.jacobian(every))
    h = 1e-4
    compared = {"objective": 0, "penetration": 0, "pose_slack": 0, "squeeze": 0}
    rng = np.random.default_rng(0)
    for _ in range(30):
        p = {n: base[n] * (1 + rng.uniform(-0.06, 0.06)) for n in names}
        d_all = jac(p)
        for n in names:
            slopes = _slopes(values, p, n, h)
            for k in compared:
                d = slopes[k]
                if np.ptp(d) < 0.01:
                    assert float(d_all[k][n]) == pytest.approx(d[:2].mean(), abs=0.01), (k, n, p)
                    compared[k] += 1
    assert all(v >= 20 for v in compared.values()), compared


# --- refinement ----------------------------------------------------------------------------------

def test_project_shrinks_invalid_steps(fig4):
    names = ("tip_length",)
    # tip_length must stay below width/2 = 0.022: the step to 0.03 is halved until valid
    x = R.project(fig4, names, np.array([0.01]), np.array([0.03]), np.array([0.0]), np.array([0.05]))
    assert 0.01 < x[0] < 0.022
    # the box comes first
    x = R.project(fig4, names, np.array([0.01]), np.array([0.012]), np.array([0.0]), np.array([0.011]))
    assert x[0] == 0.011


def test_refine_fig4_gives_a_more_robust_certified_grasp(fig4, refined):
    r = refined
    assert r.accepted, r.reason
    assert r.start == {"width": 0.046} and r.point["width"] != 0.046
    assert r.start_result.verdict == "grasp" and r.result.verdict == "grasp"
    assert r.objective >= r.start_objective
    widths = parse_sweep(fig4.config["sweep"], type(fig4.hand)).values[0]
    assert r.bounds == {"width": (min(widths), max(widths))}   # the config's sweep range
    assert r.checks >= 2 and r.seconds > 0
    assert len(r.trace) == len(r.iterates) >= R.RefineSpec().steps and all(np.isfinite(r.trace))
    assert r.round_starts[0] == 0
    # certified again, independently
    again = check(point_scene(fig4, r.point), keep_fields=True)
    assert again.verdict == "grasp"
    j = float(R.objective(fig4, R.witnesses(point_scene(fig4, r.point), again), r.point))
    assert j == pytest.approx(r.objective, abs=1e-7)


def test_bounds_respected_by_every_iterate(fig4):
    lo, hi = 0.0455, 0.0462
    spec = dataclasses.replace(R.RefineSpec(), steps=15, rounds=2)
    r = R.refine(fig4, {"width": 0.046}, spec, bounds={"width": (lo, hi)})
    xs = [it["width"] for it in r.iterates]
    assert xs and all(lo <= x <= hi for x in xs)
    assert min(xs) == lo                                       # the optimum lies below: the bound binds
    # the objective grows towards the lower bound (the unconstrained optimum lies below it), so the
    # certified end point is the bound itself, a certain grasp more robust than the start
    assert r.accepted, r.reason
    assert r.point == {"width": lo} and r.result.verdict == "grasp"
    assert r.objective > r.start_objective + 1e-4


def test_refine_candidates_keeps_the_most_robust_certified_end_point(fig4):
    """``candidates`` starts are refined, each on its own; the result is the one with the largest
    certified objective (here the second start: the first is not a grasp), and only that many."""
    spec = dataclasses.replace(R.RefineSpec(), steps=6, rounds=1, candidates=2)
    starts = [{"width": 0.038}, {"width": 0.046}, {"width": 0.047}]
    r = R.refine_candidates(fig4, starts, spec)
    assert r.candidate == 1 and len(r.tried) == 2
    assert r.start == {"width": 0.046} and r.result.verdict == "grasp" and r.accepted, r.reason
    first, second = r.tried
    assert first["start"] == {"width": 0.038} and first["objective"] is None and not first["accepted"]
    assert second["point"] == r.point and second["objective"] == r.objective
    assert r.checks == first["checks"] + second["checks"]
    assert r.to_json()["candidate"] == 1 and len(r.to_json()["candidates"]) == 2
    one = R.refine_candidates(fig4, starts, dataclasses.replace(spec, candidates=1))
    assert one.candidate == 0 and len(one.tried) == 1 and not one.accepted


def test_start_that_is_not_a_grasp_is_returned(fig4):
    r = R.refine(fig4, {"width": 0.038})
    assert not r.accepted and r.point == r.start == {"width": 0.038}
    assert "not a certain grasp" in r.reason and r.start_result.verdict in r.reason
    assert r.checks == 1 and r.trace == [] and r.objective is None


def test_refine_input_errors(fig4):
    with pytest.raises(ParamError) as e:
        R.refine(fig4, spec=R.RefineSpec(params=("widht",)))
    assert e.value.key == "refine.params"
    with pytest.raises(ParamError) as e:
        R.refine(fig4, {"width": 0.06})
    assert e.value.key == "refine.start.width"
    no_sweep = fig4.replace(config={k: v for k, v in fig4.config.items() if k != "sweep"})
    with pytest.raises(ParamError) as e:
        R.refine(no_sweep)
    assert e.value.key == "refine.params"
    with pytest.raises(ParamError) as e:
        R.refine(fig4, bounds={"width": (0.05, 0.04)})
    assert e.value.key == "refine.bounds.width"


def test_default_bounds_without_a_sweep_are_20_percent(fig4):
    no_sweep = fig4.replace(config={k: v for k, v in fig4.config.items() if k != "sweep"})
    names, x0, _, box = R._resolve(no_sweep, None, R.RefineSpec(params=("width",)), None)
    assert names == ("width",) and box["width"] == pytest.approx((0.8 * 0.044, 1.2 * 0.044))


def test_trace_figure(refined):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from cagejax.plot import refine_trace
    fig = refine_trace(refined)
    ax = fig.axes[0]
    assert "mm" in ax.get_ylabel() and "step" in ax.get_xlabel()
    assert len(ax.lines[0].get_xdata()) == len(refined.trace)
    plt.close(fig)
    assert refined.to_json()["accepted"] is True
