"""Drawings of a check: the workspace (hand and object) and C-space slices. Functions return
matplotlib figures/axes and never write files (the caller decides where pictures go)."""

from __future__ import annotations

import numpy as np

# colour-blind-safe (Okabe–Ito)
RIGID = "#555555"
SOFT = "#E69F00"
OBJECT = "#0072B2"
ICS = "#009E73"
ESCAPE = "#D55E00"


def _axes(ax):
    import matplotlib.pyplot as plt
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    return ax


def draw_parts(ax, parts, pose=(0.0, 0.0, 0.0), color=RIGID, alpha=1.0, zorder=1):
    """Draw the active boxes and discs of :class:`~cagejax.geometry.Parts` placed at ``pose``."""
    from matplotlib.patches import Circle, Polygon

    c, s = np.cos(pose[2]), np.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    for row, act in zip(np.asarray(parts.boxes), np.asarray(parts.box_active)):
        if act:
            cx, cy, hx, hy = row
            corners = np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])
            ax.add_patch(Polygon(corners @ rot.T + pose[:2], closed=True, fc=color, ec="none", alpha=alpha,
                                 zorder=zorder))
    for row, act in zip(np.asarray(parts.discs), np.asarray(parts.disc_active)):
        if act:
            centre = rot @ row[:2] + np.asarray(pose[:2])
            ax.add_patch(Circle(centre, row[2], fc=color, ec="none", alpha=alpha, zorder=zorder))


def _placed_outline(shape, x, y, theta):
    c, s = np.cos(theta), np.sin(theta)
    return shape.outline() @ np.array([[c, s], [-s, c]]) + [x, y]


def draw_scene(scene, ax=None, title: str | None = None, path=None, ghosts: int = 4):
    """The hand (soft parts under rigid parts) with the object at ``q_obj``, in metres. ``path``: world
    object configurations ``[L, 3]`` (or ``[L, 2]``, θ = the object's), e.g. from
    ``CSpace.escape_path(world=True)`` (:meth:`cagejax.caging.CSpace.escape_path`): drawn as the object's
    track with ``ghosts`` outlines."""
    from matplotlib.patches import Polygon

    ax = _axes(ax)
    hp = np.asarray(scene.hand_pose, float)
    draw_parts(ax, scene.hand.soft_parts(), hp, SOFT, 0.9, 1)
    draw_parts(ax, scene.hand.rigid_parts(), hp, RIGID, 1.0, 2)
    c, s = np.cos(hp[2]), np.sin(hp[2])
    x, y = hp[:2] + np.array([[c, -s], [s, c]]) @ np.asarray(scene.pose[:2])
    th = hp[2] + scene.pose[2]
    ax.add_patch(Polygon(_placed_outline(scene.shape, x, y, th), closed=True, fc=OBJECT, ec="black",
                         lw=0.5, alpha=0.6, zorder=3))
    if path is not None and len(path):
        path = np.asarray(path, float)
        thetas = path[:, 2] if path.shape[1] > 2 else np.full(len(path), th)
        for i in np.linspace(0, len(path) - 1, max(ghosts, 2)).round().astype(int)[1:]:
            ax.add_patch(Polygon(_placed_outline(scene.shape, path[i, 0], path[i, 1], thetas[i]), closed=True,
                                 fc="none", ec=ESCAPE, lw=0.8, ls="--", zorder=4))
        ax.plot(path[:, 0], path[:, 1], "-", color=ESCAPE, lw=1.5, zorder=5, label="escape path")
        ax.legend(loc="lower right", fontsize=7, framealpha=0.9)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or scene.name)
    return ax


def cspace_slice(result, theta_index: int | None = None, ax=None, title: str | None = None,
                 escape_path: bool = True):
    """One θ slice of the C-space of a finished check: certainly blocked (grey), the rigid cage
    component of ``q_obj`` (green), the part of it free of the soft parts too (orange), ``q_obj`` and
    (``escape_path``) the escape witness of :meth:`~cagejax.caging.CSpace.escape_path`, projected."""
    from matplotlib.colors import ListedColormap

    cs = result.cspace
    if cs is None:
        raise ValueError("the result keeps no C-space fields: run check(scene, keep_fields=True)")
    ax = _axes(ax)
    g = cs.grid
    lo_r, _, hi_r, lo_s = cs.fields[0], cs.fields[1], cs.fields[2], cs.fields[3]
    if g.ndim == 3:
        if theta_index is None:
            theta_index = int(np.argmax(cs.grid.cells_containing(cs.q_obj).any(axis=(0, 1))))
        sl = (slice(None), slice(None), theta_index)
        theta = g.lower[2] + (theta_index + 0.5) * g.cell_size[2]
    else:
        sl, theta = (slice(None), slice(None)), None
    cls = np.zeros(g.shape[:2], int)                        # 0 free/unknown-outside
    cls[(hi_r[sl] < 0)] = 1                                 # certainly blocked by rigid parts
    cls[cs.component_over[sl]] = 2                          # over-approximated cage component
    cls[cs.component_over[sl] & (lo_s[sl] > 0)] = 3         # … certainly free of soft parts too
    cmap = ListedColormap(["#FFFFFF", "#BBBBBB", ICS, SOFT])
    ext = [g.lower[0], g.upper[0], g.lower[1], g.upper[1]]
    ax.imshow(cls.T, origin="lower", extent=ext, cmap=cmap, vmin=0, vmax=3, interpolation="nearest")
    ax.plot(cs.q_obj[0], cs.q_obj[1], "k+", ms=10, mew=2)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    handles = [Patch(fc="#BBBBBB", label="blocked by rigid parts"), Patch(fc=ICS, label="cage component of q_obj"),
               Patch(fc=SOFT, label="… free of soft parts too"), Patch(fc="white", ec="0.7", label="free or boundary")]
    if escape_path:
        path, value = cs.escape_path()
        if path is not None:
            ax.plot(path[:, 0], path[:, 1], "-", color=ESCAPE, lw=1.5)
            handles.append(Line2D([], [], color=ESCAPE, label=f"escape path (all θ), clearance {value * 1e3:+.2f} mm"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.9)
    ax.set_xlabel("object x in the hand frame (m)")
    ax.set_ylabel("object y in the hand frame (m)")
    t = title or (f"C-space, θ = {np.degrees(theta):.1f}°" if theta is not None else "C-space (θ dropped: symmetric)")
    ax.set_title(t)
    return ax


def _block_any(a, factors):
    """Downsample a boolean array by blocks (any cell of a block), generic over the axes."""
    pads = [(0, -n % f) for n, f in zip(a.shape, factors)]
    a = np.pad(a, pads)
    shape = [x for n, f in zip(a.shape, factors) for x in (n // f, f)]
    return a.reshape(shape).any(axis=tuple(range(1, 2 * a.ndim, 2)))


def cspace_voxels(result, ax=None, title: str | None = None, max_cells: int = 28, escape_path: bool = True):
    """3D view of the (x, y, θ) C-space of a finished check: the rigid cage component of ``q_obj``
    (green), the part of it certainly free of the soft parts (orange), ``q_obj`` and the escape path.
    Voxels are blocks of the finest grid (at most ``max_cells`` per axis), cropped to the component."""
    import matplotlib.pyplot as plt

    cs = result.cspace
    if cs is None:
        raise ValueError("the result keeps no C-space fields: run check(scene, keep_fields=True)")
    g = cs.grid
    if g.ndim != 3:
        raise ValueError("the object is rotationally symmetric: its C-space has no θ axis (use cspace_slice)")
    if ax is None:
        ax = plt.figure(figsize=(6, 5)).add_subplot(projection="3d")
    comp = cs.component_over
    if not comp.any():
        comp = g.cells_containing(cs.q_obj)
    lo = [int(np.nonzero(comp.any(axis=tuple(b for b in range(3) if b != a)))[0][[0, -1]][0]) for a in range(3)]
    hi = [int(np.nonzero(comp.any(axis=tuple(b for b in range(3) if b != a)))[0][-1]) + 1 for a in range(3)]
    lo[2], hi[2] = 0, g.shape[2]                           # always the whole θ period
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    factors = [max(1, -(-(b - a) // max_cells)) for a, b in zip(lo, hi)]
    soft_free = cs.component_over & (cs.fields[3] > 0)
    vc, vs = _block_any(comp[box], factors), _block_any(soft_free[box], factors)
    edges = [g.lower[a] + (lo[a] + np.arange(vc.shape[a] + 1) * factors[a]) * g.cell_size[a] for a in range(3)]
    edges = [np.minimum(e, g.lower[a] + hi[a] * g.cell_size[a]) for a, e in enumerate(edges)]
    X, Y, Z = np.meshgrid(*edges, indexing="ij")
    colours = np.empty(vc.shape, object)
    colours[vc] = ICS + "55"
    colours[vs] = SOFT + "AA"
    ax.voxels(X, Y, np.degrees(Z), vc, facecolors=colours, edgecolor="none")
    q = np.asarray(cs.q_obj, float)
    ax.scatter([q[0]], [q[1]], [np.degrees(q[2])], color="k", marker="+", s=60)
    if escape_path:
        path, value = cs.escape_path()
        if path is not None:
            ax.plot(path[:, 0], path[:, 1], np.degrees(path[:, 2]), "-", color=ESCAPE, lw=1.5,
                    label=f"escape path, clearance {value * 1e3:+.2f} mm")
            ax.legend(loc="upper left", fontsize=7)
    ax.set_xlabel("object x in the hand frame (m)")
    ax.set_ylabel("object y in the hand frame (m)")
    ax.set_zlabel("object θ (°)")
    ax.set_title(title or "C-space: cage component of q_obj")
    return ax


def check_figure(scene, result, title: str | None = None):
    """One figure of a single configuration: the workspace with the escape path, a θ slice of the
    C-space and (objects with a θ axis) the 3D voxel view."""
    import matplotlib.pyplot as plt

    cs = result.cspace
    three = cs is not None and cs.grid.ndim == 3
    n = 1 if cs is None else 3 if three else 2      # no fields: q_obj interferes, nothing to fill
    fig = plt.figure(figsize=(5 * n, 4.6))
    draw_scene(scene, ax=fig.add_subplot(1, n, 1), path=cs.escape_path(world=True)[0] if cs is not None else None,
               title=title or f"{scene.name}: {result.verdict}")
    if cs is not None:
        cspace_slice(result, ax=fig.add_subplot(1, n, 2))
    if three:
        cspace_voxels(result, ax=fig.add_subplot(1, n, 3, projection="3d"))
    fig.tight_layout()
    return fig


# verdict colours (Okabe–Ito), in the order of cagejax.caging.VERDICTS
VERDICT_COLOURS = {"grasp": ICS, "cage_only": "#56B4E9", "not_caged": "#F0E442", "interference": "#555555",
                   "unknown": "#FFFFFF"}


def axis_values(ds, name: str) -> tuple[np.ndarray, str, float]:
    """A swept axis as drawn: ``(values, label, scale)`` with ``values = scale · stored values``.
    Angles (``units: rad``, e.g. a finger hand's joint angles ``theta1``, ``theta2``) are drawn in
    degrees, lengths in metres; an axis without a ``units`` attribute is taken by its name."""
    unit = ds[name].attrs.get("units") or ("rad" if name.endswith("theta") else "m")
    scale = 180.0 / np.pi if unit == "rad" else 1.0
    label = f"{name} (°)" if unit == "rad" else f"{name} ({unit})"
    return scale * np.asarray(ds[name].values, float), label, scale


MARKERS = {"candidate": dict(marker="*", ms=13, mfc="white", mec="black", mew=1.0, ls="none"),
           "refined": dict(marker="D", ms=8, mfc=OBJECT, mec="white", mew=1.0, ls="none"),
           "negative_control": dict(marker="X", ms=9, mfc=ESCAPE, mec="white", mew=0.8, ls="none")}
_ROLE_LABELS = {"candidate": "most robust grasps (1 = best)", "refined": "refined grasp",
                "negative_control": "negative controls"}


def _axis_cells(x: np.ndarray, scale: float) -> tuple[float, bool]:
    """``(half, regular)`` of a drawn axis: half its smallest step, the half-width of the cell each
    point is drawn as (a regular axis is tiled; the gaps of an irregular one, ``theta1: [0.0, 1.4, 1.55,
    1.7]``, stay blank: nothing was computed there), and whether its steps are even (within 1 %). A
    single point: 5 % of its value (a thousandth of its unit at zero); the axis is then scaled to that
    one cell anyway."""
    steps = np.diff(np.sort(x))
    if not len(steps):
        return max(0.05 * abs(float(x[0])), 1e-3 * scale), True
    return 0.5 * float(steps.min()), bool(steps.max() <= 1.01 * steps.min())


def _mark_rows(ax, rows, dims, scales, y_of=None):
    """Markers of candidates.csv rows (``role`` candidate / refined / negative_control) at their
    sweep values; candidates numbered by rank. 1-D (``y_of(row)`` gives the height): on the curve."""
    handles = []
    for role, style in MARKERS.items():
        sel = [r for r in (rows or []) if r.get("role") == role]
        if not sel:
            continue
        xs = [r[dims[0]] * scales[0] for r in sel]
        ys = [y_of(r) for r in sel] if y_of is not None else [r[dims[1]] * scales[1] for r in sel]
        handles += ax.plot(xs, ys, label=_ROLE_LABELS[role], zorder=6, **style)
        if role == "candidate":
            for r, x, y in zip(sel, xs, ys):
                ax.annotate(str(r["rank"]), (x, y), xytext=(5, 5), textcoords="offset points", fontsize=7,
                            zorder=7)
    return handles


def sweep_map(ds, ax=None, title: str | None = None, rows: list[dict] | None = None):
    """Feasible region of a sweep (an xarray Dataset from :meth:`cagejax.store.SweepStore.dataset`),
    2D and 3D scenes alike; angle axes in degrees (:func:`axis_values`).

    One swept parameter: verdict bands along the axis with the escape clearance and the deformation
    depth as curves (mm). Two (e.g. ``width`` × ``pad_thickness``, or a finger hand's ``theta1`` ×
    ``theta2``): a verdict map with contours of the escape clearance (mm) over the points whose verdict
    is certain (``unknown`` points and points not computed are left out). Each point is drawn as a
    cell of the axis's smallest step: on an irregular axis the gaps between points stay blank, and
    the escape clearance is written at each certain point instead of contoured (a contour would
    interpolate across the gaps). More than two: the first two, at the middle of the others.
    ``rows`` (:func:`cagejax.candidates.pick`): the most robust candidates (stars, numbered by rank)
    and the negative controls (crosses) are marked."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from .caging import VERDICTS
    dims = list(ds["verdict"].dims)
    if ax is None:
        ax = plt.subplots(figsize=(7, 3.5) if len(dims) == 1 else (7.5, 4.5))[1]
    sel = {d: ds.sizes[d] // 2 for d in dims[2:]}
    v = ds.isel(sel) if sel else ds
    if sel and rows:                    # only the rows on the drawn slice
        at = {d: float(v[d].values) for d in sel}
        rows = [r for r in rows if all(np.isclose(r[d], x) for d, x in at.items())]
    cmap = ListedColormap([VERDICT_COLOURS[k] for k in VERDICTS])
    handles = [Patch(fc=VERDICT_COLOURS[k], ec="0.6", label=k) for k in VERDICTS]
    if len(dims) == 1:
        x, xlabel, sx = axis_values(v, dims[0])
        codes = v["verdict"].values.astype(int)
        h, _ = _axis_cells(x, sx)
        for i, code in enumerate(codes):
            if code >= 0:               # a point not computed yet stays blank
                ax.axvspan(x[i] - h, x[i] + h, color=VERDICT_COLOURS[VERDICTS[code]], alpha=0.8, lw=0)
        ax.plot(x, 1e3 * v["escape_clearance"].values, "k.-", label="escape clearance (mm)")
        ax.plot(x, 1e3 * v["deformation_depth"].values, ".-", color=SOFT, label="deformation depth (mm)")
        ax.axhline(0, color="0.3", lw=0.5)
        _mark_rows(ax, rows, dims, (sx,), y_of=lambda r: 1e3 * np.nan_to_num(r.get("escape_clearance", 0.0)))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mm")
        ax.legend(handles=handles + ax.get_legend_handles_labels()[0], fontsize=7, loc="best", framealpha=0.9)
    else:
        (x, xlabel, sx), (y, ylabel, sy) = axis_values(v, dims[0]), axis_values(v, dims[1])
        codes = np.ma.masked_less(v["verdict"].values.astype(int).T, 0)
        # cells of the smallest step around each point, masked gaps between them (_axis_cells)
        (hx, x_even), (hy, y_even) = _axis_cells(x, sx), _axis_cells(y, sy)
        xe, ye = np.ravel(np.stack([x - hx, x + hx], 1)), np.ravel(np.stack([y - hy, y + hy], 1))
        cells = np.ma.masked_all((2 * len(y) - 1, 2 * len(x) - 1), int)
        cells[::2, ::2] = codes
        ax.pcolormesh(xe, ye, cells, cmap=cmap, vmin=-0.5, vmax=len(VERDICTS) - 0.5, shading="flat")
        # contours only over the points with a certain verdict: at an unknown point a condition is open
        # (its escape clearance can be a nominal value whose certified interval straddles 0), and a
        # point not computed has none
        certain = (codes.filled(-1) >= 0) & (codes.filled(-1) != VERDICTS.index("unknown"))
        esc = np.where(certain, 1e3 * v["escape_clearance"].values.T, np.nan)
        if not (x_even and y_even):          # written at the points, not interpolated across gaps
            for j, i in zip(*np.nonzero(np.isfinite(esc))):
                ax.annotate(f"{esc[j, i]:.1f}", (x[i], y[j]), xytext=(0, -8), textcoords="offset points",
                            ha="center", va="top", fontsize=7)
            if np.isfinite(esc).any():
                handles.append(Line2D([], [], ls="none", marker="$1.2$", color="k", ms=12,
                                      label="escape clearance (mm) at each point"))
        elif np.isfinite(esc).sum() > 3 and len(x) > 1 and len(y) > 1:
            cs = ax.contour(x, y, np.ma.masked_invalid(esc), colors="k", linewidths=0.7)
            ax.clabel(cs, fontsize=7, fmt=lambda v: f"{v:.2g} mm")    # 2 significant digits: cages of µm read too
            handles.append(Line2D([], [], color="k", lw=0.7, label="escape clearance (mm)"))
        handles += _mark_rows(ax, rows, dims, (sx, sy))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9)
    ax.set_title(title or "feasible region")
    return ax


def feasible_interval(ds, along: str, against: str, ax=None, title: str | None = None):
    """From a two-parameter sweep: the interval of ``along`` (e.g. ``width``) where the verdict is a
    certain ``grasp``, for each value of ``against`` (e.g. ``pad_thickness``) — the softness curve:
    how the feasible widths grow with the pads. Unknown points are drawn as hollow markers."""
    import matplotlib.pyplot as plt

    from .caging import VERDICTS
    ax = ax or plt.subplots(figsize=(6, 4))[1]
    v = ds["verdict"].transpose(against, along, *[d for d in ds["verdict"].dims if d not in (along, against)])
    codes = v.values.reshape(v.shape[0], v.shape[1], -1)[:, :, 0].astype(int)
    xs, ys = ds[along].values, ds[against].values
    lo, hi = np.full(len(ys), np.nan), np.full(len(ys), np.nan)
    for i in range(len(ys)):
        g = xs[codes[i] == VERDICTS.index("grasp")]
        if len(g):
            lo[i], hi[i] = g.min(), g.max()
        u = xs[codes[i] == VERDICTS.index("unknown")]
        ax.plot(np.full(len(u), ys[i] * 1e3), u * 1e3, "o", mfc="none", mec="0.5", ms=4,
                label="unknown" if i == 0 and len(u) else None)
    ax.fill_between(ys * 1e3, lo * 1e3, hi * 1e3, color=ICS, alpha=0.5, label="certified grasp")
    ax.plot(ys * 1e3, lo * 1e3, ".-", color=ICS)
    ax.plot(ys * 1e3, hi * 1e3, ".-", color=ICS)
    ax.set_xlabel(f"{against} (mm)")
    ax.set_ylabel(f"{along} (mm)")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or f"feasible {along} against {against}")
    return ax


def refine_trace(result, ax=None):
    """The objective of a :class:`cagejax.refinement.RefineResult` per optax step (mm) with the round
    boundaries and the certified start and final objectives; returns the matplotlib figure."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3.5))
    else:
        fig = ax.figure
    steps = np.arange(1, len(result.trace) + 1)
    ax.plot(steps, 1e3 * np.asarray(result.trace, float), color=OBJECT, lw=1.5,
            label="objective (fixed witnesses)")
    for i, s in enumerate(result.round_starts):
        ax.axvline(s + 0.5, color="#999999", lw=0.8, ls=":", label="round start" if i == 0 else None)
    if result.start_objective is not None:
        ax.axhline(1e3 * result.start_objective, color="#555555", lw=1, ls="--", label="start (certified)")
    if result.accepted and result.objective is not None:
        ax.axhline(1e3 * result.objective, color=ICS, lw=1, ls="--", label="refined (certified)")
    ax.set_xlabel("optax step")
    ax.set_ylabel("objective J (mm)")
    moved = ", ".join(f"{k} {result.start[k]:.5g} → {result.point[k]:.5g}" for k in result.point)
    ax.set_title(("accepted: " if result.accepted else "rejected: ") + moved + " (m / rad)", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
