"""How much slack a grasp has: the thinnest soft parts that still grasp (this module) and the pose
tolerances (:func:`cagejax.caging.pose_tolerance`, reported by every check).

``minimum_soft_thickness`` answers the paper's open question "how to select appropriate softness" for
a given rigid configuration with certified checks only: thicker soft parts never lose the soft
condition (they only grow ``A'``), so a bisection on the family's soft-thickness parameter
(``Hand.SOFT_THICKNESS``) keeps a bracket ``[lo, hi]`` in which the soft condition is certainly false at
``lo`` and certainly true at ``hi``. It stops when the bracket is narrower than ``tol``; a check that
answers ``unknown`` (the threshold is within the grid's resolution of it) opens an unknown zone that
the search closes in on from both ends, so the bracket ends as tight as the grid allows.
"""

from __future__ import annotations

import dataclasses

from .caging import Scene, check
from .spec import ParamError


@dataclasses.dataclass(frozen=True)
class SoftThickness:
    """Result of :func:`minimum_soft_thickness` (lengths in m)."""
    parameter: str                      # the hand parameter searched, e.g. "pad_thickness"
    thickness: float | None             # the thinnest value certified to grasp (= bracket[1]), None if none
    bracket: tuple[float, float] | None  # soft condition certainly false (or untested 0) .. certainly true
    reason: str                         # why the search stopped
    history: tuple[tuple[float, str], ...]   # (thickness, verdict) of every check, in order

    def to_json(self) -> dict:
        return {"parameter": self.parameter, "thickness": self.thickness,
                "bracket": list(self.bracket) if self.bracket else None, "reason": self.reason,
                "history": [list(h) for h in self.history]}


def _with(scene: Scene, name: str, value: float) -> Scene:
    params = dict(scene.hand.params(), **{name: value})
    return dataclasses.replace(scene, hand=type(scene.hand).from_params(params, prefix="hand.params."))


def minimum_soft_thickness(scene: Scene, tol: float = 1e-4, upper: float | None = None,
                           max_checks: int = 24, max_refinements: int | None = 0,
                           max_seconds: float = 3.0) -> SoftThickness:
    """The smallest soft thickness (m) for which ``scene``'s rigid configuration is a certain grasp,
    by bisection on certified checks; see the module docstring. ``upper``: the largest thickness to
    try (default: doubling from the scene's value while the hand stays valid). The scene must be
    caged by its rigid parts (the thickness does not change that). ``max_refinements`` replaces the
    grid's (default 0: checks at the scene's resolution only, so an unknown answer is cheap; None
    keeps the scene's). Each check stops refining once the soft condition's certified interval is
    narrower than ``tol / 2`` (a bracket narrower than ``tol`` needs no finer answer) or after
    ``max_seconds`` (then ``unknown``, which the bisection closes in on)."""
    name = type(scene.hand).SOFT_THICKNESS
    if name is None:
        raise ValueError(f"hand family {type(scene.hand).name!r} has no soft-thickness parameter")
    grid = dataclasses.replace(scene.grid, tolerance=max(scene.grid.tolerance, 0.5 * tol),
                               max_seconds=min(scene.grid.max_seconds, max_seconds))
    if max_refinements is not None:
        grid = dataclasses.replace(grid, max_refinements=max_refinements)
    scene = dataclasses.replace(scene, grid=grid)
    history = []

    def soft(value):
        res = check(_with(scene, name, value), keep_fields=False)
        history.append((float(value), res.verdict))
        return res

    def done(thickness, bracket, reason):
        return SoftThickness(name, thickness, bracket, reason, tuple(history))

    first = soft(0.0)
    if first.caged is not True:
        return done(None, None, f"not certainly caged by the rigid parts (verdict {first.verdict} without soft parts)")
    if first.soft_deformation is True:
        return done(0.0, (0.0, 0.0), "the other soft parts already grasp with this one removed")
    lo, hi = 0.0, None
    value = upper if upper is not None else max(scene.hand.value(name), tol)
    while hi is None and len(history) < max_checks:
        try:
            res = soft(value)
        except ParamError:
            return done(None, None, f"no valid {name} up to {value:g} m grasps")
        if res.soft_deformation is True:
            hi = value
        elif res.soft_deformation is False:
            lo = value
            if upper is not None:
                return done(None, None, f"the soft condition fails up to {name} = upper = {upper:g} m")
            value *= 2
        else:
            return done(None, (lo, value), f"unknown at {name} = {value:g} m: refine the grid")
    if hi is None:
        return done(None, None, f"no certain grasp within {max_checks} checks")
    # bisection; after an "unknown" answer, close in on the unknown zone [u_lo, u_hi] from both ends
    u_lo = u_hi = None
    reason = f"bracket narrower than {tol:g} m"
    while True:
        if u_lo is None:
            if hi - lo <= tol:
                break
            probes = [0.5 * (lo + hi)]
        else:
            probes = [x for x in (0.5 * (lo + u_lo) if u_lo - lo > tol else None,
                                  0.5 * (u_hi + hi) if hi - u_hi > tol else None) if x is not None]
            if not probes:
                reason = (f"unknown for {name} in [{u_lo:g}, {u_hi:g}] m: the threshold is within the grid's "
                          "resolution there (a finer grid narrows the bracket)")
                break
        if len(history) + len(probes) > max_checks:
            reason = f"stopped after {len(history)} checks (max_checks)"
            break
        for x in probes:
            s = soft(x).soft_deformation
            if s is True:
                hi = min(hi, x)
            elif s is False:
                lo = max(lo, x)
            else:
                u_lo, u_hi = (x, x) if u_lo is None else (min(u_lo, x), max(u_hi, x))
        if u_lo is not None and not (lo < u_lo and u_hi < hi):
            u_lo = u_hi = None                  # a certain answer overtook the unknown zone
    return done(hi, (lo, hi), reason)
