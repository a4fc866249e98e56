"""The run directory's pictures and ``report.md`` (I/O at the edge: the numbers come from the sweep,
the candidates and the checks; this module only draws and writes them, atomically).

Files written into a run directory ``DIR``:

    feasible_region.png   the sweep's verdict map (plot.sweep_map)
    best_candidate.png    the most robust grasp: workspace with the escape path, a C-space slice and
                          the (x, y, θ) voxel view (plot.check_figure)
    report.md             the summary, the pictures and the candidates table
"""

from __future__ import annotations

import os

from .store import atomic_write

UNITS = {"escape_clearance": " (m)", "deformation_depth": " (m)", "region_distance": " (steps)",
         "pose_tolerance_translation": " (m)", "pose_tolerance_rotation": " (rad)"}


def save_figure(fig, path: str, dpi: int = 100) -> str:
    """Save a figure without ever leaving a half-written file; closes it; returns ``path``."""
    import matplotlib.pyplot as plt
    tmp = os.path.join(os.path.dirname(path) or ".", ".tmp-" + os.path.basename(path))
    fig.savefig(tmp, dpi=dpi)
    os.replace(tmp, path)
    plt.close(fig)
    return path


def feasible_region(out: str, ds, name: str) -> str:
    """``feasible_region.png`` of a sweep Dataset."""
    from .plot import sweep_map
    ax = sweep_map(ds, title=f"{name}: feasible region")
    ax.figure.tight_layout()
    return save_figure(ax.figure, os.path.join(out, "feasible_region.png"))


def configuration(out: str, scene, result, filename: str = "best_candidate.png", title: str | None = None) -> str:
    """The picture of one configuration (workspace + escape path, C-space slice, voxel view)."""
    from .plot import check_figure
    return save_figure(check_figure(scene, result, title=title), os.path.join(out, filename))


def _table(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    keys = list(rows[0])
    lines = ["| " + " | ".join(k + UNITS.get(k, "") for k in keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values()) + " |")
    return lines + [""]


def write(out: str, scene, spec, summary: dict, rows: list[dict], best=None, verification: dict | None = None) -> str:
    """``report.md``: what was swept and found, the feasible-region picture, the candidates, the most
    robust grasp (``best = (point, result)`` re-checked on its own grid) and, when given, the physics
    verification (``verification``: its ``summary.json`` content, with ``plot`` the figure's file name)."""
    lines = [f"# {scene.name}", ""]
    if scene.config and scene.config.get("description"):
        lines += [scene.config["description"], ""]
    counts = ", ".join(f"{k} {n}" for k, n in summary["verdict_counts"].items() if n)
    lines += [f"Sweep of {', '.join(spec.names)}: {summary['points']} points ({counts}) in "
              f"{summary['seconds']:.1f} s on {summary.get('devices', 1)} device(s).", ""]
    if summary.get("grasp_interval"):
        lo, hi = summary["grasp_interval"]
        lines += [f"Certified grasps for {spec.names[0]} in [{lo:g}, {hi:g}].", ""]
    lines += ["![feasible region](feasible_region.png)", "", "## Candidates", ""]
    lines += _table(rows) or ["No certified grasp in the sweep.", ""]
    if best is not None:
        point, res = best
        where = ", ".join(f"{n} = {v:g}" for n, v in point.items())
        depth = res.deformation_depth if res.deformation_depth is not None else float("nan")
        lines += ["## Most robust grasp", "",
                  f"{where}, re-checked on its own grid: verdict **{res.verdict}**, escape clearance "
                  f"{res.escape_clearance * 1e3:+.2f} mm (the least penetration of the rigid parts an escape "
                  f"needs; the orange path), deformation depth {depth * 1e3:.2f} mm.", "",
                  "![most robust grasp](best_candidate.png)", ""]
    if verification is None:
        lines += ["Physics verification was not run.", ""]
    else:
        lines += verification_section(verification)
    path = os.path.join(out, "report.md")
    atomic_write(path, "\n".join(lines))
    return path


def verification_section(summary: dict) -> list[str]:
    """The report's lines for a verification ``summary.json``: the confusion table and agreement."""
    lines = ["## Physics verification", ""]
    conf = summary.get("confusion", {})
    table = conf.get("table", {})
    if table:
        outcomes = sorted({o for row in table.values() for o in row})
        lines += ["| geometric verdict | " + " | ".join(outcomes) + " |", "|---|" + "---|" * len(outcomes)]
        for verdict, row in table.items():
            lines.append(f"| {verdict} | " + " | ".join(str(row.get(o, 0)) for o in outcomes) + " |")
        lines.append("")
    if conf.get("agreement") is not None:
        lines += [f"Agreement of geometry and physics: {conf['agreement']:.0%} "
                  f"({summary.get('backend', '?')} backend, {summary.get('env_steps', 0):.3g} env-steps in "
                  f"{summary.get('seconds', 0):.1f} s).", ""]
    if summary.get("plot"):
        lines += [f"![verification]({summary['plot']})", ""]
    return lines
