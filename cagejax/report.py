"""The run directory's pictures and ``report.md`` (I/O at the edge: the numbers come from the sweep,
the candidates and the checks; this module only draws and writes them, atomically).

Files written into a run directory ``DIR``:

    feasible_region.png   the sweep's verdict map (plot.sweep_map)
    best_candidate.png    the most robust grasp: workspace with the escape path, a C-space slice and
                          the (x, y, θ) voxel view (plot.check_figure)
    softness.png          a sweep over the soft thickness and one other axis: the feasible interval
    refine.png            the optax refinement's objective per step (plot.refine_trace)
    verification.png      the physics outcomes (cagejax.sim.plots.outcomes)
    report.md             the summary, the pictures and the candidates table
"""

from __future__ import annotations

import math
import os

from .store import atomic_write

UNITS = {"escape_clearance": " (m)", "deformation_depth": " (m)", "region_distance": " (steps)",
         "pose_tolerance_translation": " (m)", "pose_tolerance_rotation": " (rad)",
         **{f"{b}_{end}": " (m)" for b in ("escape_clearance", "deformation_depth") for end in ("lo", "hi")}}


def save_figure(fig, path: str, dpi: int = 100) -> str:
    """Save a figure without ever leaving a half-written file; closes it (a pyplot one); returns
    ``path``."""
    import matplotlib.pyplot as plt
    tmp = os.path.join(os.path.dirname(path) or ".", ".tmp-" + os.path.basename(path))
    fig.savefig(tmp, dpi=dpi, format=os.path.splitext(path)[1][1:] or "png")
    os.replace(tmp, path)
    plt.close(fig)
    return path


def feasible_region(out: str, ds, name: str, rows: list[dict] | None = None) -> str:
    """``feasible_region.png`` of a sweep Dataset, the candidates and negative controls (``rows`` of
    candidates.csv) marked."""
    from .plot import sweep_map
    ax = sweep_map(ds, title=f"{name}: feasible region", rows=rows)
    ax.figure.tight_layout()
    return save_figure(ax.figure, os.path.join(out, "feasible_region.png"))


def configuration(out: str, scene, result, filename: str = "best_candidate.png", title: str | None = None) -> str:
    """The picture of one configuration: 2D, the workspace + escape path, a C-space slice and the
    voxel view (:func:`cagejax.plot.check_figure`); 3D, the hand and the object from two views, with
    the escape witness where there is one (:func:`cagejax.plot3d.check_figure_3d`)."""
    if getattr(scene, "dimension", 2) == 3:
        from .plot3d import check_figure_3d
        fig = check_figure_3d(scene, result, title=title)
    else:
        from .plot import check_figure
        fig = check_figure(scene, result, title=title)
    return save_figure(fig, os.path.join(out, filename))


def _table(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    keys = list(rows[0])
    lines = ["| " + " | ".join(k + UNITS.get(k, "") for k in keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values()) + " |")
    return lines + [""]


def softness_curve(out: str, ds, scene) -> str | None:
    """``softness.png`` when the sweep has the hand's soft-thickness parameter and one other axis:
    the certified feasible interval of the other one against it (plot.feasible_interval)."""
    soft = type(scene.hand).SOFT_THICKNESS
    dims = list(ds["verdict"].dims)
    if soft not in dims or len(dims) != 2:
        return None
    from .plot import feasible_interval
    other = dims[0] if dims[1] == soft else dims[1]
    ax = feasible_interval(ds, other, soft, title=f"{scene.name}\nfeasible {other} against {soft}")
    ax.figure.tight_layout()
    return save_figure(ax.figure, os.path.join(out, "softness.png"))


def rotation_text(rot: float) -> str:
    """A rotation tolerance for people: π reads "any rotation"."""
    return "any rotation" if rot >= math.pi else f"{math.degrees(rot):.1f}° ({rot:.3g} rad)"


def _bands(values: list[float], verdicts: list[str]) -> list[tuple[float, float, str, int]]:
    """Runs of equal verdicts along a 1-D sweep: ``(first value, last value, verdict, points)``."""
    out: list[list] = []
    for x, v in zip(values, verdicts):
        if out and out[-1][2] == v:
            out[-1][1] = x
            out[-1][3] += 1
        else:
            out.append([x, x, v, 1])
    return [tuple(b) for b in out]


def certified_points(name: str, values: list[float], verdicts: list[str] | None) -> list[str]:
    """What a 1-D sweep certifies, in words: the grasp points (their smallest and largest value, and
    how many), the bands of every verdict along the axis (so an ``unknown`` band inside or next to
    the grasp range shows), and that nothing between two sweep points is certified."""
    if not verdicts or len(verdicts) != len(values):
        return []
    g = [x for x, v in zip(values, verdicts) if v == "grasp"]
    if not g:
        return []
    lo, hi = min(g), max(g)
    inside = [(x, v) for x, v in zip(values, verdicts) if lo <= x <= hi and v != "grasp"]
    lines = [f"Certified grasps at {len(g)} of the {len(values)} sweep points, `{name}` from {lo:g} to {hi:g}. "
             f"Only the sweep points are certified, not the values between them"
             + (f"; {len(inside)} points inside that range are not grasps: "
                + ", ".join(f"{x:g} ({v})" for x, v in inside) if inside else "") + ".", "",
             f"Verdicts along `{name}`:", ""]
    for a, b, v, n in _bands(values, verdicts):
        where = f"{a:g}" if n == 1 else f"{a:g} to {b:g}"
        note = " (within the grid's resolution of a threshold: neither proved nor refuted)" if v == "unknown" else ""
        lines.append(f"- {where}: {v}{'' if n == 1 else f' ({n} points)'}{note}")
    return lines + [""]


def _robustness(best, softness, softness_plot: bool) -> list[str]:
    point, res = best
    lines = ["## Robustness", ""]
    if not hasattr(res, "pose_tolerance_translation"):
        lines += ["Pose-error tolerances are not computed by 3D checks yet; the robustness of this grasp is its "
                  "distance to the region's boundary in the sweep (`region_distance`) and its escape clearance.", ""]
    elif res.pose_tolerance_translation is not None:
        lines += ["Pose-error tolerance of this grasp (certified lower bounds: the hand closing on an "
                  "object mis-placed by this much still cages and grasps it):", "",
                  f"- translation: {res.pose_tolerance_translation * 1e3:.2f} mm",
                  f"- rotation: {rotation_text(res.pose_tolerance_rotation)}",
                  f"- combined, in (x, y, ρθ): {res.pose_tolerance_ball * 1e3:.2f} mm", "",
                  "These tolerances certify the final static pose (the object at rest where the hand has "
                  "closed, within these errors), not the closing motion: whether the closing fingers push "
                  "the object along on their way is not certified.", ""]
    if softness is not None:
        if softness.thickness is None:
            lines += [f"Thinnest `{softness.parameter}`: not found ({softness.reason}).", ""]
        else:
            lo, hi = softness.bracket
            lines += [f"Thinnest `{softness.parameter}` that still grasps here: between {lo * 1e3:.2f} and "
                      f"{hi * 1e3:.2f} mm (certified bisection, {len(softness.history)} checks; {softness.reason}).", ""]
    if softness_plot:
        lines += ["![softness](softness.png)", ""]
    return lines


def _refinement(res) -> list[str]:
    moved = ", ".join(f"`{k}` {res.start[k]:.5g} → {res.point[k]:.5g}" for k in res.point)
    j0 = "—" if res.start_objective is None else f"{res.start_objective * 1e3:.3f} mm"
    j1 = "—" if res.objective is None else f"{res.objective * 1e3:.3f} mm"
    return ["## Refinement (optax)", "",
            f"From the most robust sweep point, {len(res.trace)} optax steps in {len(res.round_starts)} rounds "
            f"({res.checks} certified checks, {res.seconds:.1f} s): {moved}; objective {j0} → {j1}. "
            f"{'Accepted' if res.accepted else 'Not accepted, the sweep point is kept'}: {res.reason}.", "",
            "![refinement trace](refine.png)", ""]


def point_text(point: dict, spec, sep: str = "=") -> str:
    """A sweep point for people: ``width=0.07``; an angle axis (unit rad) in degrees with its stored
    value, ``theta1=30° (0.5236 rad)``."""
    units = dict(zip(spec.names, spec.units or ()))
    return ", ".join(f"{n}{sep}{math.degrees(v):.4g}° ({v:.4g} rad)" if units.get(n) == "rad" else f"{n}{sep}{v:g}"
                     for n, v in point.items())


def _axes_text(spec) -> str:
    """The swept axes with their units (angles: rad as stored, degrees as drawn)."""
    units = spec.units or ("",) * len(spec.names)
    return ", ".join(f"{n} ({'rad; drawn in degrees' if u == 'rad' else u})" if u else n
                     for n, u in zip(spec.names, units))


def write(out: str, scene, spec, summary: dict, rows: list[dict], best=None, verification: dict | None = None,
          softness=None, refined=None, notes: list[str] | None = None) -> str:
    """``report.md``: what was swept and found, the feasible-region picture, the candidates, the
    refinement (``refined``: a :class:`cagejax.refinement.RefineResult`), the chosen grasp (``best =
    (point, result)``, re-checked on its own grid) with its robustness (pose tolerances; ``softness``:
    a :class:`cagejax.robustness.SoftThickness`; softness.png if the sweep drew it) and, when given,
    the physics verification (``verification``: the ``verification`` entry of summary.json). ``notes``:
    the steps of the run that were not done and why (a 3D scene: no refinement, no physics yet), in a
    section of their own. 2D and 3D scenes alike."""
    three = getattr(scene, "dimension", 2) == 3
    lines = [f"# {scene.name}", ""]
    if scene.config and scene.config.get("description"):
        lines += [scene.config["description"], ""]
    counts = ", ".join(f"{k} {n}" for k, n in summary["verdict_counts"].items() if n)
    lines += [f"Sweep of {_axes_text(spec)}: {summary['points']} points ({counts}) in "
              f"{summary['seconds']:.1f} s on {summary.get('devices', 1)} device(s)"
              + (" — a 3D scene: every point is a certified check3d of its own (cagejax check at that point)"
                 if three else "") + ".", ""]
    if summary.get("grasp_interval"):
        lines += certified_points(spec.names[0], list(summary["axes"][spec.names[0]]), summary.get("verdicts"))
    lines += ["![feasible region](feasible_region.png)", "", "## Candidates", ""]
    lines += _table(rows) or ["No certified grasp in the sweep.", ""]
    if refined is not None:
        lines += _refinement(refined)
    if best is not None:
        point, res = best
        where = point_text(point, spec, " = ")
        kind = "Refined grasp" if refined is not None and refined.accepted else "Most robust grasp"
        esc = "—" if res.escape_clearance is None else f"{res.escape_clearance * 1e3:+.2f} mm"
        how = ("the least penetration of the rigid parts an escape needs" + ("" if three else "; the orange path"))
        lines += [f"## {kind}", "",
                  f"{where}, re-checked on its own grid: verdict **{res.verdict}**, escape clearance "
                  f"{esc} ({how}), deformation depth "
                  + ("—" if res.deformation_depth is None else f"{res.deformation_depth * 1e3:.2f} mm") + ".", ""]
        lines += _bounds_text(res)
        lines += ["![most robust grasp](best_candidate.png)", ""]
        lines += _robustness(best, softness, os.path.exists(os.path.join(out, "softness.png")))
    if notes:
        lines += ["## Not done in this run", ""] + [f"- {n}" for n in notes] + [""]
    if verification is None:
        if not notes or not any(n.startswith("Physics") for n in notes):
            lines += ["Physics verification was not run.", ""]
    else:
        lines += verification_section(verification)
    path = os.path.join(out, "report.md")
    atomic_write(path, "\n".join(lines))
    return path


def _bounds_text(res) -> list[str]:
    """The certified intervals of a result that carries them (``*_bounds``, m), in words."""
    parts = []
    for key, label in (("escape_clearance_bounds", "escape clearance"),
                       ("deformation_depth_bounds", "deformation depth"),
                       ("interference_clearance_bounds", "clearance of the pose to the rigid parts")):
        b = getattr(res, key, None)
        if b is None:
            continue
        ends = ["−∞" if v is None or v == -math.inf else "+∞" if v == math.inf else f"{v * 1e3:+.3f}" for v in b]
        parts.append(f"{label} in [{ends[0]}, {ends[1]}] mm")
    return ["Certified intervals: " + "; ".join(parts) + ".", ""] if parts else []


def _pct(x) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.0%}"


def verification_section(entry: dict) -> list[str]:
    """The report's lines for the ``verification`` entry of summary.json: the confusion table
    (geometric verdict × physical outcome), the outcome per test type, both agreements and the
    reason of every disagreement (docs/physics.md)."""
    conf = entry["confusion"]
    from .sim.protocol import STATUSES as statuses
    lines = ["## Physics verification", "",
             f"{conf['candidates']} configurations (candidates and negative controls) × every test and "
             f"direction: {entry['environments']} simulations with the `{entry['backend']}` backend"
             f"{' (chosen by `verify.backend: auto`)' if entry.get('backend_requested') == 'auto' else ''} in "
             f"{entry['seconds']:.1f} s. Per simulation: *escaped* = the object's origin left the hand's "
             f"region; *held* = not escaped and, once the load stopped, its pose came back within the hold "
             f"tolerance; *squeezed* = not escaped, not back within the tolerance, but the soft parts still "
             f"press it once the load stopped (a soft contact at least `squeeze_depth` deep, column "
             f"`soft_depth`); *displaced* = none of these (still in the cage, neither back in place nor "
             f"pressed); *unstable* = the simulation blew up. A configuration's outcome is its worst over all "
             f"tests and directions (escaped, then unstable, then displaced, then squeezed).", "",
             "| geometric verdict | " + " | ".join(statuses) + " |", "|---|" + "---|" * len(statuses)]
    for verdict, row in conf["table"].items():
        lines.append(f"| {verdict} | " + " | ".join(str(row.get(s, 0)) for s in statuses) + " |")
    lines += ["", "| test | simulations | " + " | ".join(statuses) + " |", "|---|---|" + "---|" * len(statuses)]
    for test, t in conf["per_test"].items():
        lines.append(f"| {test} | {t['environments']} | " + " | ".join(str(t.get(s, 0)) for s in statuses) + " |")
    squeezed = (f" and {conf['grasp_squeezed']} squeezed (in the cage, still pressed by the soft parts)"
                if "grasp_squeezed" in conf else "")
    lines += ["", f"Agreement, like with like: caged (`grasp` or `cage_only`) ⇔ not escaped: "
              f"**{_pct(conf.get('cage_agreement'))}**; `grasp` ⇔ held or squeezed (caged, and the soft parts "
              f"deformed at every pose of the cage): **{_pct(conf.get('grasp_agreement'))}** "
              f"(of {conf.get('decided', conf['candidates'])} configurations with a decided verdict). "
              f"{conf['grasp_held']} of {conf['grasp_total']} certified grasps held{squeezed}; "
              f"{conf.get('caged_escaped', 0)} of {conf.get('caged_total', 0)} caged configurations escaped; "
              f"{conf.get('not_caged_escaped', 0)} of {conf.get('not_caged_total', 0)} `not_caged` controls "
              f"escaped. Every outcome is in `{entry['csv']}`.", ""]
    dis = conf.get("disagreements") or []
    if dis:
        lines += ["Disagreements (each with the simulations that decide it; *tolerance* is the hold "
                  "tolerance of the scene):", "", "| configuration | verdict | outcome | expected | reason |",
                  "|---|---|---|---|---|"]
        for d in dis:
            name = d.get("label") or f"#{d['candidate']}"
            lines.append(f"| {name} | {d['verdict']} | {d['outcome']} | {d['expected']} | {d['reason']} |")
        lines.append("")
    elif conf.get("decided"):
        lines += ["No disagreement.", ""]
    lines += [f"![physical outcomes]({entry['plot']})", ""]
    return lines
