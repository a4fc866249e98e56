"""Refinement with optax: the most robust continuous hand parameters around a certified grasp.

A sweep says which grid cells of hand-parameter space are certain grasps; this module moves the
continuous hand parameters (e.g. ``width``) off the grid to where a smooth robustness objective is
largest, and lets the certified engine (:func:`cagejax.caging.check`) have the last word on every point
it keeps.

**Witnesses.** The certified fields are not differentiable (their kernel takes raw square roots), and
the escape clearance is a min-max over paths. The objective therefore freezes, from one certified check,
three object configurations (hand frame, ``[x, y, θ]`` in m, m, rad) — the *witnesses*:

- ``q_b``: the bottleneck of the escape witness: a cell of an optimal escape path (as
  :meth:`CSpace.escape_path`) with the smallest nominal clearance to the rigid parts, the cell that
  sets ``escape_clearance`` (:func:`bottleneck_cell`);
- ``q_obj``: the object's own pose;
- ``q_d``: the cell of the nominal component of ``q_obj`` with the largest nominal clearance to the
  rigid ∪ soft parts (the cell that sets ``deformation_depth``).

and re-evaluates the clearance at them as a function of the hand parameters with gradient-safe SDFs
(:meth:`Parts.sdf`, the shape's ``sdf_xy``: safe norms, no raw square roots)::

    c_H(q) = min( min_{p ∈ S} sdf_H(T_q p),  min_k max_{r ∈ R_k} sdf_O(T_q⁻¹ r) )      (m)

over the object's boundary samples ``S`` and each hand part's reference points ``R_k`` (all in the
hand frame, as the certified engine computes: ``scene.hand_pose`` plays no part), for ``H`` = the
rigid parts (``c_rigid``) or rigid ∪ soft parts
(``c_soft``) — the nominal clearance of :mod:`cagejax.cspace.clearance`, without the cell bounds.

**Objective** (m; larger is more robust), :func:`objective`. Two margins,

    P = −c_rigid(q_b)      the penetration of the rigid parts the object needs to escape,
    S =  c_rigid(q_obj)    the pose slack: how far the object sits from the rigid parts,

combine into (``combine: softmin``, the default; the smaller weighted margin counts, so the optimum
balances escape robustness against pose slack instead of trading one for the other)::

    J = softmin_τ(w_escape · P, w_pose · S) − w_depth · ( H(m − d) + H(d − t) )
    softmin_τ(a, b) = −τ · log(exp(−a/τ) + exp(−b/τ))      (within τ·log 2 below min(a, b))

or (``combine: sum``) ``J = w_escape · P + w_pose · S − w_depth · (…)``. The penalty keeps the squeeze
``d = −c_soft(q_d)`` within ``[m, t]``: ``m`` = ``min_squeeze``, ``t`` = the hand's pad thickness
(``pad_thickness`` or ``soft_thickness``; that hinge is dropped for a family without either) and ``H``
the smooth hinge ``H(x) = 0`` (x ≤ 0), ``x²/(2τ)`` (0 < x < τ), ``x − τ/2`` (x ≥ τ); ``τ`` =
``smoothing`` (m). ``J`` is piecewise smooth in the hand parameters (mins, maxes and absolute values of
SDFs; the minimum over boundary samples switches sample as the hand moves, a kink every fraction of
the sample spacing) and its gradient is finite everywhere, kinks included (touching, inside a part,
on a box edge or corner).

**Refinement** (:func:`refine`): rounds of certified check → witnesses → ``steps`` optax steps (adam on
``−J`` with a learning-rate schedule) projected onto the bounds and onto the hand's validity
(:meth:`Hand.check`) → certified re-check. A round's end point is kept only if it is a certain
``grasp`` whose objective, recomputed with its own witnesses, is at least the kept point's; otherwise
the step back towards the kept point is halved (``backtracks`` times) before the refinement stops.
Every point returned is certified; if none beat the start, the start comes back with
``accepted=False`` and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .caging import CageResult, Scene, check
from .cspace.topology import bottleneck_fill
from .geometry import sampling, sdf as _sdf
from .spec import ParamError

WEIGHT_NAMES = ("escape", "pose", "depth")
SCHEDULES = ("cosine", "exponential", "constant")
COMBINE = ("softmin", "sum")
_SOFT_THICKNESS = ("pad_thickness", "soft_thickness")   # the hand parameter bounding the squeeze, by family
_ABSENT = 1.0   # m: stands in for a margin without a witness in the soft minimum (it never wins)


# --- specification -----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class RefineSpec:
    """How to refine (the ``refine:`` config key, parsed by :func:`parse_refine`).

    - ``steps``: optax steps per round; ``rounds``: rounds (each ends with a certified re-check);
    - ``learning_rate``: adam's step size in parameter units (m for lengths, rad for angles) at the
      start of the first round (None: the object's circumradius / 150 — 0.19 mm for fig4's cross); ``schedule``: ``cosine`` (decay to ``decay`` × the rate over a round),
      ``exponential`` (the same end value, geometric) or ``constant``; each later round starts at
      ``round_decay`` × the previous round's rate;
    - ``params``: the hand parameters moved (None: the config's sweep axes that are hand parameters);
    - ``bounds``: ``((name, (lo, hi)), ...)`` in parameter units (None / missing names: the sweep range
      of that parameter, else ±20 % around the start);
    - ``weights``: ``(w_escape, w_pose, w_depth)`` of the objective (dimensionless); ``combine``: how
      the two margins combine, ``softmin`` (the smaller one counts: balanced robustness) or ``sum``;
    - ``min_squeeze``: the least deformation depth ``m`` (m) the depth penalty asks for;
      ``smoothing``: the length ``τ`` (m) of the soft minimum and of the penalty's hinges;
    - ``backtracks``: halvings of a rejected round's step before giving up;
    - ``sample_spacing``: object boundary sample spacing of the objective (m; None: circumradius/100);
    - ``candidates``: how many of a sweep's most robust grasps ``cagejax run`` refines from
      (:func:`refine_candidates`: each refined on its own, the most robust certified end point wins).
    """
    steps: int = 30
    rounds: int = 3
    learning_rate: float | None = None
    schedule: str = "cosine"
    decay: float = 0.1
    round_decay: float = 0.5
    params: tuple[str, ...] | None = None
    bounds: tuple[tuple[str, tuple[float, float]], ...] | None = None
    weights: tuple[float, float, float] = (1.0, 1.0, 10.0)
    combine: str = "softmin"
    min_squeeze: float = 0.0015
    smoothing: float = 1e-4
    backtracks: int = 3
    sample_spacing: float | None = None
    candidates: int = 1

    def weight(self, name: str) -> float:
        return self.weights[WEIGHT_NAMES.index(name)]


_KEYS_TEXT = ("steps, rounds, learning_rate, schedule, decay, round_decay, params, bounds, weights, "
              "combine, min_squeeze, smoothing, backtracks, sample_spacing, candidates")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _int(key, v, minimum):
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise ParamError(key, v, f"must be an integer >= {minimum}")
    return v


def _positive(key, v, what="a positive number"):
    if not _is_number(v) or not v > 0:
        raise ParamError(key, v, f"must be {what}")
    return float(v)


def _fraction(key, v):
    if not _is_number(v) or not 0 < v <= 1:
        raise ParamError(key, v, "must be a number in (0, 1]")
    return float(v)


def _bounds(key: str, raw) -> tuple:
    if not isinstance(raw, Mapping):
        raise ParamError(key, raw, "must be a mapping PARAM: [lo, hi] (m or rad)")
    out = []
    for name, lohi in raw.items():
        ok = isinstance(lohi, (list, tuple)) and len(lohi) == 2 and all(_is_number(v) for v in lohi)
        if not ok or not lohi[0] < lohi[1]:
            raise ParamError(f"{key}.{name}", lohi, "must be [lo, hi] with lo < hi (m or rad)")
        out.append((str(name), (float(lohi[0]), float(lohi[1]))))
    return tuple(out)


def parse_refine(raw: dict | None, hand_cls=None) -> RefineSpec:
    """Validate a ``refine:`` mapping (None: the defaults). Errors are :class:`ParamError` with key
    ``refine.<name>``. With ``hand_cls``, the names in ``params`` and ``bounds`` are checked against
    its parameters as well."""
    if raw is None:
        return RefineSpec()
    if not isinstance(raw, Mapping):
        raise ParamError("refine", raw, f"must be a mapping with keys {_KEYS_TEXT}")
    d = RefineSpec()
    kw: dict[str, Any] = {}
    for k, v in raw.items():
        key = f"refine.{k}"
        if k in ("steps", "rounds", "candidates"):
            kw[k] = _int(key, v, 1)
        elif k == "backtracks":
            kw[k] = _int(key, v, 0)
        elif k == "learning_rate":
            kw[k] = None if v is None else _positive(key, v, "a positive step size (m or rad per step), or null")
        elif k in ("smoothing",):
            kw[k] = _positive(key, v, "a positive length in metres")
        elif k == "min_squeeze":
            if not _is_number(v) or v < 0:
                raise ParamError(key, v, "must be a length >= 0 in metres")
            kw[k] = float(v)
        elif k == "sample_spacing":
            kw[k] = None if v is None else _positive(key, v, "a positive length in metres, or null (auto)")
        elif k in ("decay", "round_decay"):
            kw[k] = _fraction(key, v)
        elif k == "combine":
            if v not in COMBINE:
                raise ParamError(key, v, f"must be one of {', '.join(COMBINE)}")
            kw[k] = v
        elif k == "schedule":
            if v not in SCHEDULES:
                raise ParamError(key, v, f"must be one of {', '.join(SCHEDULES)}")
            kw[k] = v
        elif k == "params":
            if v is None:
                kw[k] = None
                continue
            if isinstance(v, str):
                v = [v]
            if not isinstance(v, (list, tuple)) or not v or not all(isinstance(n, str) for n in v):
                raise ParamError(key, v, "must be a non-empty list of hand parameter names")
            kw[k] = tuple(v)
        elif k == "bounds":
            kw[k] = None if v is None else _bounds(key, v)
        elif k == "weights":
            if not isinstance(v, Mapping):
                raise ParamError(key, v, f"must be a mapping with keys {', '.join(WEIGHT_NAMES)}")
            w = dict(zip(WEIGHT_NAMES, d.weights))
            for name, x in v.items():
                if name not in WEIGHT_NAMES:
                    raise ParamError(f"{key}.{name}", x, f"unknown weight; allowed: {', '.join(WEIGHT_NAMES)}")
                if not _is_number(x) or x < 0:
                    raise ParamError(f"{key}.{name}", x, "must be a number >= 0")
                w[name] = float(x)
            kw[k] = tuple(w[n] for n in WEIGHT_NAMES)
        else:
            raise ParamError(key, v, f"unknown key; allowed: {_KEYS_TEXT}")
    spec = RefineSpec(**kw)
    if hand_cls is not None:
        _check_names(spec.params or (), hand_cls, "refine.params")
        _check_names([n for n, _ in spec.bounds or ()], hand_cls, "refine.bounds", per_name=True)
    return spec


def _movable(hand_cls) -> list[str]:
    return [k for k, p in hand_cls.PARAMS.items() if p.kind not in ("count", "points")]


def _check_names(names, hand_cls, key, per_name=False):
    allowed = _movable(hand_cls)
    for n in names:
        if n not in allowed:
            raise ParamError(f"{key}.{n}" if per_name else key, n,
                             f"not a continuous parameter of {hand_cls.name}; allowed: {', '.join(allowed)}")


# --- witnesses and the objective ----------------------------------------------------------------

@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Witnesses:
    """The fixed configurations of the objective, hand frame, rows ``[x, y, θ]`` (m, m, rad):
    ``escape`` = ``q_b``, ``obj`` = ``q_obj``, ``depth`` = ``q_d`` (see the module docstring), and the
    object's boundary ``samples[M, 2]`` (object frame, m). ``has_escape`` / ``has_depth`` (bool
    scalars) switch off a term whose witness the check did not give (no escape path; no nominal
    component)."""
    escape: jnp.ndarray
    obj: jnp.ndarray
    depth: jnp.ndarray
    samples: jnp.ndarray
    has_escape: jnp.ndarray
    has_depth: jnp.ndarray


def _config3(q) -> np.ndarray:
    q = np.asarray(q, np.float64)
    return q if q.shape[-1] == 3 else np.concatenate([q, np.zeros(q.shape[:-1] + (1,))], -1)


def _spacing(scene: Scene, spacing: float | None) -> float:
    return spacing if spacing is not None else scene.shape.circumradius() / 100.0


def bottleneck_cell(cs) -> np.ndarray | None:
    """Grid index of a cell where an optimal escape path of the nominal fill attains its smallest
    nominal clearance to the rigid parts (the escape clearance), or None without an escape.

    Equivalent to the smallest-clearance cell of :meth:`CSpace.escape_path`, 10x cheaper on large
    grids: with the escape clearance ``v``, a cell of clearance exactly ``v`` that the fill from
    ``q_obj`` reaches at ``>= v`` and from which a fill from the outer ring reaches at ``>= v`` lies on
    a path from ``q_obj`` to the ring whose smallest clearance is ``v`` (the first such cell in C order;
    the path's own search is the fallback)."""
    g = cs.grid
    c = cs.nominal_passable()
    outer = g.outer_ring()
    v = float(np.max(np.where(outer, cs.fill, -np.inf)))
    if not np.isfinite(v):
        return None
    back, _, _ = bottleneck_fill(jnp.asarray(c, jnp.float32), jnp.asarray(np.where(outer, c, -np.inf), jnp.float32),
                                 jnp.zeros(g.shape, bool), jnp.float32(np.inf), periodic=g.periodic)
    cand = (c == v) & (cs.fill >= v) & (np.asarray(back) >= v)
    if cand.any():
        return np.argwhere(cand)[0]
    path, _ = cs.escape_path()                     # e.g. a warm-started fill value: search the path
    if path is None:
        return None
    idx = np.floor((np.asarray(path) - np.asarray(g.lower)) / g.cell_size).astype(np.int64)
    idx = np.clip(idx, 0, np.asarray(g.shape) - 1)
    return idx[int(np.argmin(c[tuple(idx.T)]))]


def witnesses(scene: Scene, result: CageResult, sample_spacing: float | None = None) -> Witnesses:
    """The witnesses of a check made with ``keep_fields=True`` (host side). ``sample_spacing``: the
    boundary sample spacing of the objective (m; None: the object's circumradius / 100)."""
    cs = result.cspace
    if cs is None:
        raise ValueError("witnesses need the C-space fields: check(scene, keep_fields=True)")
    g = cs.grid
    q_obj = _config3(cs.q_obj)
    cell = bottleneck_cell(cs)
    q_b, has_b = (q_obj, False) if cell is None else (_config3(g.centres(cell)), True)
    comp = cs.fill >= 0
    if comp.any():
        soft = np.where(comp, cs.row("nominal_soft"), -np.inf)
        i = np.unravel_index(int(np.argmax(soft)), soft.shape)
        q_d, has_d = _config3(g.centres(np.array(i))), True
    else:
        q_d, has_d = q_obj, False
    samples = sampling.pad_to_multiple(scene.shape.boundary_samples(_spacing(scene, sample_spacing)))
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    return Witnesses(f32(q_b), f32(q_obj), f32(q_d), f32(samples), jnp.bool_(has_b), jnp.bool_(has_d))


def _part_terms(shape, parts, samples, pose):
    """``(min_p sdf_parts(T p), min_k max_r sdf_O(T⁻¹ r))`` for the object at hand-frame ``pose``
    (m): the two halves of the clearance, gradient-safe in the parts."""
    world = _sdf.apply_pose(pose, samples)                      # [M, 2]
    obj = jnp.min(parts.sdf(world), initial=jnp.inf)
    refs = _sdf.apply_inverse_pose(pose, parts.reference_points())   # [P, 4, 2], object frame
    d = jnp.max(shape.sdf_xy(refs[..., 0], refs[..., 1]), axis=-1)  # [P]
    out = jnp.min(jnp.where(parts.active(), d, jnp.inf), initial=jnp.inf)
    return obj, out


def clearance(scene: Scene, hand, q, samples, soft: bool = False) -> jnp.ndarray:
    """Gradient-safe nominal clearance ``c(q)`` (m) of the object at hand-frame configuration ``q =
    [x, y, θ]`` to ``hand``'s rigid parts (``soft=False``) or rigid ∪ soft parts (``soft=True``);
    ``samples[M, 2]``: object boundary samples (object frame). Pure and traceable in ``hand``'s
    parameters (see the module docstring for the formula)."""
    return _clearance(scene.shape, hand, q, samples, soft)


def _clearance(shape, hand, q, samples, soft: bool = False) -> jnp.ndarray:
    pose = jnp.asarray(q, jnp.float32)
    obj, out = _part_terms(shape, hand.rigid_parts(), samples, pose)
    if soft:
        obj_s, out_s = _part_terms(shape, hand.soft_parts(), samples, pose)
        obj, out = jnp.minimum(obj, obj_s), jnp.minimum(out, out_s)
    return jnp.minimum(obj, out)


def _hinge(x, tau):
    """Smooth hinge (m): 0 for x ≤ 0, x²/(2τ) below τ, x − τ/2 beyond; C¹, slope in [0, 1]."""
    xp = jnp.maximum(x, 0.0)
    return jnp.where(xp < tau, xp * xp / (2 * tau), xp - tau / 2)


def _with_params(hand, params: Mapping):
    return dataclasses.replace(hand, **{k: jnp.asarray(v, jnp.float32) for k, v in params.items()})


def soft_thickness(hand):
    """The hand's pad thickness bounding the squeeze (m, traced), or None for a family without one."""
    for name in _SOFT_THICKNESS:
        if hasattr(hand, name):
            return getattr(hand, name)
    return None


def terms(scene: Scene, witnesses: Witnesses, params: Mapping) -> dict:
    """The objective's parts (m, traced): ``penetration`` = ``−c_rigid(q_b)``, ``pose_slack`` =
    ``c_rigid(q_obj)``, ``squeeze`` = ``−c_soft(q_d)``, ``depth_penalty`` (the hinges) — with the hand
    parameters ``params`` (name -> value) replacing the scene's."""
    return _terms(scene.shape, _with_params(scene.hand, params), witnesses)


def _terms(shape, hand, w: Witnesses) -> dict:
    pen = jnp.where(w.has_escape, -_clearance(shape, hand, w.escape, w.samples), 0.0)
    slack = _clearance(shape, hand, w.obj, w.samples)
    squeeze = -_clearance(shape, hand, w.depth, w.samples, soft=True)
    return {"penetration": pen, "pose_slack": slack, "squeeze": squeeze}


def objective(scene: Scene, witnesses: Witnesses, params: Mapping, spec: RefineSpec | None = None) -> jnp.ndarray:
    """The robustness objective ``J`` (m, scalar; larger is better) of the module docstring at the hand
    parameters ``params`` (name -> value, m or rad; the others are the scene's), with the witness
    configurations fixed. Pure, jittable and differentiable in ``params`` (finite gradients
    everywhere). ``spec`` supplies the weights, ``combine``, ``min_squeeze`` and ``smoothing``
    (default :class:`RefineSpec`)."""
    return _objective(scene.shape, _with_params(scene.hand, params), witnesses, spec or RefineSpec())


def _objective(shape, hand, witnesses: Witnesses, spec: RefineSpec) -> jnp.ndarray:
    t = _terms(shape, hand, witnesses)
    tau = spec.smoothing
    w_e, w_p, w_d = spec.weights
    if spec.combine == "sum":
        value = w_e * t["penetration"] + w_p * t["pose_slack"]
    else:
        # soft minimum of the weighted margins; a missing escape witness or a zero weight drops a margin
        margins = []
        if w_e > 0:
            margins.append(jnp.where(witnesses.has_escape, w_e * t["penetration"], _ABSENT))
        if w_p > 0:
            margins.append(w_p * t["pose_slack"])
        if margins:
            m = jnp.stack(margins)
            value = -tau * jax.nn.logsumexp(-m / tau)
        else:
            value = jnp.float32(0.0)
    penalty = _hinge(spec.min_squeeze - t["squeeze"], tau)
    pad = soft_thickness(hand)
    if pad is not None:
        penalty = penalty + _hinge(t["squeeze"] - pad, tau)
    penalty = jnp.where(witnesses.has_depth, penalty, 0.0)
    return value - w_d * penalty


# --- refinement ---------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class RefineResult:
    """The outcome of :func:`refine`. ``start`` / ``point``: the moved hand parameters (name -> value,
    m or rad) at the start and at the returned point (the start again unless ``accepted``);
    ``start_objective`` / ``objective``: ``J`` (m) at each, with its own witnesses; ``trace``: ``J``
    after every optax step (m, with that round's witnesses), ``round_starts``: the trace index where
    each round begins; ``iterates``: the point after every step (projected); ``start_result`` /
    ``result``: their certified checks (fields dropped unless asked for); ``accepted``; ``reason``
    (text); ``checks``: certified checks run; ``seconds``: wall time; ``bounds``: name -> (lo, hi).
    From :func:`refine_candidates`: ``candidate``, the index of the start this result refined, and
    ``tried``, one summary per start refined (start, point, objectives, accepted, checks)."""
    start: dict
    point: dict
    start_objective: float | None
    objective: float | None
    trace: list
    round_starts: list
    iterates: list
    start_result: CageResult
    result: CageResult
    accepted: bool
    reason: str
    checks: int
    seconds: float
    bounds: dict
    candidate: int = 0
    tried: tuple = ()

    def summary(self) -> dict:
        """The outcome in a few numbers: start, point (m or rad), objectives (m), accepted, checks."""
        return {"start": self.start, "point": self.point, "start_objective": self.start_objective,
                "objective": self.objective, "accepted": self.accepted, "checks": self.checks}

    def to_json(self) -> dict:
        """A JSON-ready summary (lengths in m)."""
        d = {"start": self.start, "point": self.point, "start_objective": self.start_objective,
             "objective": self.objective, "accepted": self.accepted, "reason": self.reason,
             "checks": self.checks, "seconds": self.seconds, "steps": len(self.trace),
             "start_verdict": self.start_result.verdict, "verdict": self.result.verdict,
             "bounds": {k: list(v) for k, v in self.bounds.items()}}
        if self.tried:
            d.update(candidate=self.candidate, candidates=list(self.tried))
        return d


def _sweep_axes(scene: Scene) -> dict:
    """Hand-parameter sweep axes of the scene's config: name -> (min, max) of the swept values."""
    raw = (scene.config or {}).get("sweep")
    if not raw:
        return {}
    from .sweeps import POSE_AXES, parse_sweep
    spec = parse_sweep(raw, scene.hand)
    return {n: (min(v), max(v)) for n, v in zip(spec.names, spec.values) if n not in POSE_AXES}


def _resolve(scene: Scene, start, spec: RefineSpec, bounds):
    hand_cls = type(scene.hand)
    axes = _sweep_axes(scene)
    names = tuple(spec.params) if spec.params else tuple(axes)
    if not names:
        raise ParamError("refine.params", None, "no hand parameter is swept in the config: name the "
                                                "parameters to move, e.g. [width]")
    _check_names(names, hand_cls, "refine.params")
    start = dict(start or {})
    _check_names(start, hand_cls, "refine.start", per_name=True)
    x0 = {n: float(start[n]) if n in start else scene.hand.value(n) for n in names}
    fixed = {k: float(v) for k, v in start.items() if k not in names}
    given = dict(spec.bounds or ())
    given.update({k: tuple(v) for k, v in (bounds or {}).items()})
    _check_names(given, hand_cls, "refine.bounds", per_name=True)
    box = {}
    for n in names:
        if n in given:
            lo, hi = (float(v) for v in given[n])
        elif n in axes:
            lo, hi = axes[n]
        else:
            r = 0.2 * abs(x0[n]) if x0[n] != 0 else 0.2
            lo, hi = x0[n] - r, x0[n] + r
        if not lo < hi:
            raise ParamError(f"refine.bounds.{n}", [lo, hi], "must be [lo, hi] with lo < hi")
        if not lo <= x0[n] <= hi:
            raise ParamError(f"refine.start.{n}", x0[n], f"must lie within the bounds [{lo:g}, {hi:g}]")
        box[n] = (lo, hi)
    return names, x0, fixed, box


def _scene_at(scene: Scene, point: Mapping) -> Scene:
    """The scene with the hand parameters of ``point`` (validated: ParamError if invalid)."""
    params = dict(scene.hand.params())
    params.update(point)
    return dataclasses.replace(scene, hand=type(scene.hand).from_params(params, prefix="refine: hand.params."))


def _valid(scene: Scene, point: Mapping) -> bool:
    try:
        _scene_at(scene, point)
        return True
    except ParamError:
        return False


def _neg_objective(x, shape, hand, w, names, spec):
    return -_objective(shape, _with_params(hand, dict(zip(names, x))), w, spec)


# compiled once per scene structure, moved names and spec (the hand and shape are traced leaves)
_STATIC = ("names", "spec")
_neg_value = jax.jit(_neg_objective, static_argnames=_STATIC)
_neg_value_and_grad = jax.jit(jax.value_and_grad(_neg_objective), static_argnames=_STATIC)


def project(scene: Scene, names, x, proposal, lo, hi, tries: int = 20) -> np.ndarray:
    """The optimiser's step from ``x`` to ``proposal`` (arrays over ``names``, m or rad), projected
    onto the box ``[lo, hi]`` and then onto the hand's validity: while the hand at the point is
    invalid (:meth:`Hand.check` raises ParamError), the step is halved; after ``tries`` halvings the
    step is dropped (``x`` is returned; ``x`` itself is assumed valid)."""
    x = np.asarray(x, np.float64)
    p = np.clip(np.asarray(proposal, np.float64), lo, hi)
    for _ in range(tries):
        if _valid(scene, dict(zip(names, p.tolist()))):
            return p
        p = np.clip(x + 0.5 * (p - x), lo, hi)
    return x


def _schedule(spec: RefineSpec, rate: float):
    import optax
    if spec.schedule == "cosine":
        return optax.cosine_decay_schedule(rate, spec.steps, alpha=spec.decay)
    if spec.schedule == "exponential":
        return optax.exponential_decay(rate, spec.steps, spec.decay)
    return optax.constant_schedule(rate)


def _strip(result: CageResult, keep: bool) -> CageResult:
    return result if keep else dataclasses.replace(result, cspace=None)


def refine(scene: Scene, start: dict | None = None, spec: RefineSpec | None = None,
           bounds: dict | None = None, keep_fields: bool = False) -> RefineResult:
    """Maximise :func:`objective` over the moved hand parameters from ``start`` (name -> value, m or
    rad, merged onto the scene's hand; default the scene's), within ``bounds`` (name -> (lo, hi);
    default ``spec.bounds``, then the sweep range of each moved parameter, else ±20 % around the start),
    and certify the result (see the module docstring). ``keep_fields``: keep the C-space fields in the
    returned :class:`CageResult` objects (large). Raises :class:`ParamError` (``refine.*``) for bad
    names, bounds or a start outside them."""
    import optax

    t_start = time.perf_counter()
    spec = spec or RefineSpec()
    names, x0, fixed, box = _resolve(scene, start, spec, bounds)
    base = _scene_at(scene, fixed) if fixed else scene
    checks = 0
    trace, round_starts, iterates = [], [], []

    statics = dict(names=names, spec=spec)
    value_and_grad = lambda x, w: _neg_value_and_grad(x, base.shape, base.hand, w, **statics)  # noqa: E731
    value = lambda x, w: _neg_value(x, base.shape, base.hand, w, **statics)  # noqa: E731

    def certify(point):
        nonlocal checks
        s = _scene_at(base, point)
        r = check(s, keep_fields=True)
        checks += 1
        if r.verdict != "grasp":
            return r, None, None
        w = witnesses(s, r, spec.sample_spacing)
        return r, w, -float(value(jnp.asarray([point[n] for n in names], jnp.float32), w))

    def done(point, j, result, accepted, reason):
        return RefineResult(dict(x0), dict(point), j0, j, trace, round_starts, iterates,
                            _strip(r0, keep_fields), _strip(result, keep_fields), accepted, reason, checks,
                            time.perf_counter() - t_start, box)

    if not _valid(base, x0):
        raise ParamError("refine.start", x0, "is not a valid hand")
    r0, w0, j0 = certify(x0)
    if w0 is None:
        return done(x0, None, r0, False, f"the start is not a certain grasp (verdict: {r0.verdict})")

    lo = np.asarray([box[n][0] for n in names], np.float64)
    hi = np.asarray([box[n][1] for n in names], np.float64)
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731

    best, best_j, best_r, best_w = dict(x0), j0, r0, w0
    rate = spec.learning_rate or base.shape.circumradius() / 150.0
    last_reason = "no round improved the certified objective"
    improved = 0                                                  # rounds kept
    for _ in range(spec.rounds):
        round_starts.append(len(trace))
        opt = optax.adam(_schedule(spec, rate))
        x = np.asarray([best[n] for n in names], np.float64)     # the iterate (host, float64)
        state = opt.init(f32(x))
        for _ in range(spec.steps):
            _, g = value_and_grad(f32(x), best_w)
            updates, state = opt.update(g, state, f32(x))
            x = project(base, names, x, x + np.asarray(updates, np.float64), lo, hi)
            iterates.append(dict(zip(names, x.tolist())))
            trace.append(-float(value(f32(x), best_w)))
        rate *= spec.round_decay
        # certify the round's end point, halving the step back towards the kept point if needed
        target = x
        origin = np.asarray([best[n] for n in names], np.float64)
        kept = False
        for k in range(spec.backtracks + 1):
            cand = origin + (target - origin) * 0.5 ** k
            point = dict(zip(names, cand.tolist()))
            if np.allclose(cand, origin, rtol=0, atol=1e-9):
                break
            r, w, j = certify(point)
            if w is None:
                last_reason = f"the refined point {_fmt(point)} is not a certain grasp (verdict: {r.verdict})"
                continue
            if j < best_j:
                last_reason = (f"the refined point {_fmt(point)} is less robust: objective {j:.6g} m < "
                               f"{best_j:.6g} m")
                continue
            best, best_j, best_r, best_w, kept = point, j, r, w, True
            break
        if not kept:
            break
        improved += 1
        last_reason = ""
    if not improved:
        return done(x0, j0, r0, False, last_reason)
    note = f"; then {last_reason}" if last_reason else ""
    return done(best, best_j, best_r, True,
                f"certain grasp, objective {j0:.6g} m -> {best_j:.6g} m in {improved} kept round(s){note}")


def _rank_key(r: RefineResult) -> float:
    """How a refined start ranks: its certified objective at the returned point (m; -inf when the
    start was not a certain grasp)."""
    return -math.inf if r.objective is None else r.objective


def refine_candidates(scene: Scene, starts: list[dict], spec: RefineSpec | None = None,
                      bounds: dict | None = None, keep_fields: bool = False) -> RefineResult:
    """:func:`refine` from each of the first ``spec.candidates`` of ``starts`` (name -> value, most
    robust first, e.g. a sweep's candidates), and the result whose certified objective at its returned
    point is the largest (the earlier start on a tie): every point compared is a certain grasp
    certified by the engine, so the winner is too. The result carries ``candidate`` (its start's index
    in ``starts``), ``tried`` (each start's :meth:`RefineResult.summary`) and the checks and seconds of
    all the refinements together. Raises ValueError without starts."""
    spec = spec or RefineSpec()
    if not starts:
        raise ValueError("refine_candidates needs at least one start")
    results = [refine(scene, start, spec, bounds, keep_fields) for start in starts[:spec.candidates]]
    best = max(range(len(results)), key=lambda i: (_rank_key(results[i]), -i))
    return dataclasses.replace(results[best], candidate=best, tried=tuple(r.summary() for r in results),
                               checks=sum(r.checks for r in results), seconds=sum(r.seconds for r in results))


def _fmt(point: Mapping) -> str:
    return "(" + ", ".join(f"{k}={v:.6g}" for k, v in point.items()) + ")"
