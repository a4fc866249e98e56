"""Drawings of 3D scenes (matplotlib 3D): the hand and the object, an escape witness as a sequence of
object poses. Functions return matplotlib axes and never write files; they build their own
``matplotlib.figure.Figure`` when no axes are given (no pyplot state, safe under Agg).

Everything is drawn in millimetres in the hand frame. Each surface is one ``Poly3DCollection`` of
quadrilaterals from a parametric grid: per active hand part (rigid grey, soft orange and
translucent) and per object pose. Surfaces: boxes by their faces, spheres, capsules, cylinders and
tori (and the bodies of revolution among the shapes: cylinders, tubes, cups, dumbbells, bulbs) as
surfaces of revolution of their exact meridians, the ellipsoid as a scaled sphere, the cuboid by its
faces; a shape without a parametric surface is drawn as its boundary samples (one scatter).
"""

from __future__ import annotations

import math

import numpy as np

from .plot import ESCAPE, OBJECT, RIGID, SOFT

MM = 1000.0                 # drawing unit: mm per m
SOFT_ALPHA = 0.35
_KINDS = ("boxes", "spheres", "capsules", "cylinders", "tori")
_FLAG = {"boxes": "box_active", "spheres": "sphere_active", "capsules": "capsule_active",
         "cylinders": "cylinder_active", "tori": "torus_active"}


# --- rotations (host, quaternions w x y z) ---------------------------------------------------------

def quat_matrix(q) -> np.ndarray:
    """Rotation matrix of a quaternion ``[w, x, y, z]`` (normalised here)."""
    q = np.asarray(q, np.float64)
    n = float(np.linalg.norm(q))
    if q.shape != (4,) or not n > 0:
        raise ValueError(f"a quaternion must be 4 numbers, not all zero: {q.tolist()}")
    w, x, y, z = q / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _basis(u) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = a - np.dot(a, u) * u
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


# --- parametric surfaces as quads ------------------------------------------------------------------

def grid_quads(x: np.ndarray) -> np.ndarray:
    """Quadrilaterals ``[Q, 4, 3]`` of a grid of points ``x[I, J, 3]``."""
    return np.stack([x[:-1, :-1], x[1:, :-1], x[1:, 1:], x[:-1, 1:]], -2).reshape(-1, 4, 3)


def revolution_quads(rho, z, origin=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), n: int = 32) -> np.ndarray:
    """The surface swept by the meridian polyline ``(rho[k], z[k])`` (m) revolving about ``axis``
    through ``origin``: quads ``[Q, 4, 3]``, ``n`` steps around."""
    u = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    e1, e2 = _basis(u)
    phi = np.linspace(0.0, 2 * np.pi, n + 1)
    rho, z = np.asarray(rho, np.float64), np.asarray(z, np.float64)
    x = (np.asarray(origin, np.float64) + rho[:, None, None] * (np.cos(phi)[None, :, None] * e1
                                                                + np.sin(phi)[None, :, None] * e2)
         + z[:, None, None] * u)
    return grid_quads(x)


def _arc(rc, zc, r, a0, a1, n):
    """Meridian points of an arc from angle ``a0`` to ``a1``, the quarter angles between included (so
    the drawn surface reaches the arc's extremes)."""
    a = np.linspace(a0, a1, max(2, n))
    quarters = np.pi / 2 * np.arange(-4, 5)
    inside = quarters[(quarters - min(a0, a1) > 1e-9) & (max(a0, a1) - quarters > 1e-9)]
    a = np.unique(np.concatenate([a, inside]))
    a = a if a1 >= a0 else a[::-1]
    return rc + r * np.cos(a), zc + r * np.sin(a)


def _polyline(*pieces):
    rho = np.concatenate([p[0] for p in pieces])
    z = np.concatenate([p[1] for p in pieces])
    return rho, z


def _seg(a, b):
    return np.array([a[0], b[0]], float), np.array([a[1], b[1]], float)


def box_quads(center, half, quat=(1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """The 6 faces ``[6, 4, 3]`` of a box (centre, half sizes, rotation of its frame)."""
    h = np.asarray(half, np.float64)
    faces = []
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        for s in (-1.0, 1.0):
            f = np.zeros((4, 3))
            f[:, i] = s * h[i]
            f[:, j] = np.array([-1, 1, 1, -1]) * h[j]
            f[:, k] = np.array([-1, -1, 1, 1]) * h[k]
            faces.append(f)
    return np.asarray(faces) @ quat_matrix(quat).T + np.asarray(center, np.float64)


def part_quads(kind: str, row, n: int = 24) -> np.ndarray:
    """Surface quads (m, same frame as the row) of one :class:`~cagejax.geometry.parts3d.Parts3D`
    row of ``kind``."""
    r = np.asarray(row, np.float64)
    if kind == "boxes":
        return box_quads(r[0:3], r[3:6], r[6:10])
    if kind == "spheres":
        return revolution_quads(*_arc(0.0, 0.0, r[3], -np.pi / 2, np.pi / 2, n // 2 + 1), r[0:3], n=n)
    if kind in ("capsules", "cylinders"):
        a, b, rad = r[0:3], r[3:6], r[6]
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length if length > 0 else np.array([0.0, 0, 1])
        if kind == "capsules":
            prof = _polyline(_arc(0.0, 0.0, rad, -np.pi / 2, 0.0, n // 4 + 1),
                             _arc(0.0, length, rad, 0.0, np.pi / 2, n // 4 + 1))
        else:
            prof = _polyline(_seg((0.0, 0.0), (rad, 0.0)), _seg((rad, 0.0), (rad, length)),
                             _seg((rad, length), (0.0, length)))
        return revolution_quads(*prof, a, u, n)
    if kind == "tori":
        c, u, big, small = r[0:3], r[3:6] / np.linalg.norm(r[3:6]), r[6], r[7]
        return revolution_quads(*_arc(big, 0.0, small, -np.pi, np.pi, n // 2 + 1), c, u, n)
    raise ValueError(f"unknown part kind {kind!r}")


def active_rows(parts) -> list[tuple[str, np.ndarray]]:
    """``(kind, row)`` of every active part of a :class:`~cagejax.geometry.parts3d.Parts3D`."""
    out = []
    for kind in _KINDS:
        rows = np.asarray(getattr(parts, kind), np.float64)
        act = np.asarray(getattr(parts, _FLAG[kind]), bool)
        out += [(kind, rows[i]) for i in range(len(rows)) if act[i]]
    return out


def shape_quads(shape, n: int = 32) -> np.ndarray | None:
    """Surface quads (m, object frame) of a registered 3D shape from its parameters, or None for a
    shape without a parametric surface here."""
    name = getattr(shape, "name", "")
    v = {f: np.asarray(getattr(shape, f), np.float64) for f in getattr(shape, "__dataclass_fields__", {})}
    m = n // 2 + 1
    if name == "sphere":
        return part_quads("spheres", [0, 0, 0, float(v["radius"])], n)
    if name == "ellipsoid":
        return part_quads("spheres", [0, 0, 0, 1.0], n) * v["radii"]
    if name == "cuboid":
        return box_quads(np.zeros(3), v["half_size"])
    if name == "torus":
        return part_quads("tori", [0, 0, 0, 0, 0, 1, float(v["major_radius"]), float(v["minor_radius"])], n)
    if name == "solid_cylinder":
        r, h = float(v["radius"]), float(v["height"]) / 2
        prof = _polyline(_seg((0, -h), (r, -h)), _seg((r, -h), (r, h)), _seg((r, h), (0, h)))
    elif name == "hollow_cylinder":
        ro, ri, h = float(v["outer_radius"]), float(v["inner_radius"]), float(v["height"]) / 2
        prof = _polyline(_seg((ri, -h), (ro, -h)), _seg((ro, -h), (ro, h)), _seg((ro, h), (ri, h)),
                         _seg((ri, h), (ri, -h)))
    elif name == "cup":
        big, w, h, b = (float(v[k]) for k in ("outer_radius", "wall_thickness", "height", "bottom_thickness"))
        ri, floor = big - w, -h / 2 + b
        prof = _polyline(_seg((0, -h / 2), (big, -h / 2)), _seg((big, -h / 2), (big, h / 2)),
                         _seg((big, h / 2), (ri, h / 2)), _seg((ri, h / 2), (ri, floor)), _seg((ri, floor), (0, floor)))
    elif name == "dumbbell":
        big, r, length = float(v["ball_radius"]), float(v["bar_radius"]), float(v["bar_length"])
        h, a = length / 2, math.acos(r / big)
        s = math.sqrt(big * big - r * r)
        top = _arc(0.0, h, big, np.pi / 2, -a, m)               # from the top pole down to the bar
        bottom = _arc(0.0, -h, big, a, -np.pi / 2, m)
        prof = _polyline(top, _seg((r, h - s), (r, -h + s)), bottom)
    elif name == "bulb":
        big, r, ell = float(v["ball_radius"]), float(v["neck_radius"]), float(v["neck_length"])
        zc, top = -ell / 2, big + ell / 2
        a = math.acos(r / big)
        prof = _polyline(_arc(0.0, zc, big, -np.pi / 2, a, m), _seg((r, zc + math.sqrt(big * big - r * r)), (r, top)),
                         _seg((r, top), (0.0, top)))
    else:
        return None
    return revolution_quads(*prof, n=n)


# --- drawing ---------------------------------------------------------------------------------------

def _axes(ax):
    if ax is None:
        from matplotlib.figure import Figure
        ax = Figure(figsize=(6, 6)).add_subplot(projection="3d")
    return ax


def _add(ax, quads_m, color, alpha, lims, edge=(0.0, 0.0, 0.0, 0.0)):
    from matplotlib.colors import LightSource
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    q = np.asarray(quads_m, np.float64) * MM
    coll = Poly3DCollection(q, facecolors=color, edgecolors=edge, linewidths=0.2, alpha=alpha, shade=True,
                            lightsource=LightSource(azdeg=315, altdeg=45))
    ax.add_collection3d(coll)
    lims.append(q.reshape(-1, 3))
    return coll


def object_points(shape, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> tuple[bool, np.ndarray]:
    """The drawn object at the pose ``(pos [m], quat)`` (hand frame, m): ``(True, quads[Q, 4, 3])`` for
    a shape with a parametric surface, else ``(False, boundary samples[M, 3])``."""
    quads = shape_quads(shape)
    pts = quads if quads is not None else np.asarray(shape.boundary_samples(shape.circumradius() / 20), np.float64)
    return quads is not None, pts @ quat_matrix(quat).T + np.asarray(pos, np.float64)


def _draw_object(ax, shape, pos, quat, color, alpha, lims):
    is_surface, pts = object_points(shape, pos, quat)
    if is_surface:
        return _add(ax, pts, color, alpha, lims, edge=(0, 0, 0, 0.15 * alpha))
    p = pts * MM
    lims.append(p)
    return ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1, color=color, alpha=alpha)


def draw_hand_3d(ax, hand, lims=None) -> int:
    """Draw the hand's active soft parts (orange, translucent) and rigid parts (grey) in the hand
    frame; returns the number of collections added (one per part)."""
    lims = [] if lims is None else lims
    count = 0
    for kind, row in active_rows(hand.rigid_parts()):
        _add(ax, part_quads(kind, row), RIGID, 1.0, lims)
        count += 1
    for kind, row in active_rows(hand.soft_parts()):
        _add(ax, part_quads(kind, row), SOFT, SOFT_ALPHA, lims)
        count += 1
    return count


def _finish(ax, lims, title):
    p = np.concatenate(lims)
    lo, hi = p.min(0), p.max(0)
    c, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3) * 1.02
    ax.set_xlim(c[0] - half, c[0] + half)
    ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_zlim(c[2] - half, c[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    if title:
        ax.set_title(title)
    return ax


def draw_scene_3d(shape, hand, pos, quat, ax=None, title: str | None = None):
    """The hand (rigid grey, soft orange translucent) and the object at ``(pos [m], quat [w, x, y,
    z])`` in the hand frame, in mm with equal aspect. Adds one collection per active hand part and one
    for the object."""
    ax = _axes(ax)
    lims = []
    draw_hand_3d(ax, hand, lims)
    _draw_object(ax, shape, pos, quat, OBJECT, 0.85, lims)
    return _finish(ax, lims, title or f"{shape.name} in {hand.name}")


def _poses(poses) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[L, 7]`` rows or ``(pos, quat)`` pairs as a list of pairs."""
    if isinstance(poses, np.ndarray):
        return [(a[:3], a[3:]) for a in np.asarray(poses, np.float64).reshape(-1, 7)]
    out = []
    for item in poses:
        if len(item) == 7:
            a = np.asarray(item, np.float64)
            out.append((a[:3], a[3:]))
        else:
            p, q = item
            out.append((np.asarray(p, np.float64), np.asarray(q, np.float64)))
    return out


def draw_pose_sequence_3d(shape, hand, poses, ax=None, ghosts: int = 4, title: str | None = None):
    """An escape witness: the hand, the object at the first pose (solid), ``ghosts`` translucent
    copies at poses spread along the sequence (the last included) and a line through the object's
    origins. ``poses``: ``[L, 7]`` (x, y, z in m, then w, x, y, z) or a list of ``(pos, quat)``."""
    ax = _axes(ax)
    seq = _poses(poses)
    if not seq:
        raise ValueError("draw_pose_sequence_3d needs at least one pose")
    lims = []
    draw_hand_3d(ax, hand, lims)
    _draw_object(ax, shape, *seq[0], OBJECT, 0.85, lims)
    if len(seq) > 1 and ghosts > 0:
        for i in sorted({int(k) for k in np.linspace(0, len(seq) - 1, ghosts + 1).round()} - {0}):
            _draw_object(ax, shape, *seq[i], ESCAPE, 0.25, lims)
    path = np.array([p for p, _ in seq]) * MM
    ax.plot(path[:, 0], path[:, 1], path[:, 2], "-", color=ESCAPE, lw=1.5, label="escape path")
    lims.append(path)
    return _finish(ax, lims, title or f"escape of {shape.name} from {hand.name}")


def check_figure_3d(scene, result, title: str | None = None, views=((22.0, -60.0), (0.0, -90.0))):
    """One figure of a single 3D configuration (a :class:`~cagejax.caging3d.Scene3D` and its
    :class:`~cagejax.caging3d.CageResult3D`), the 3D counterpart of :func:`cagejax.plot.check_figure`:
    the hand and the object at ``q_obj`` from each of ``views`` (``(elevation, azimuth)`` in degrees;
    default a perspective and a view along the y axis, where the palm, the fingers and the object's
    height read off directly), in mm in the hand frame. A certain escape's witness
    (``result.witness``, centres of a chain of certainly free cells) is drawn as the object's track with
    ghosts; the escape clearance and the deformation depth are in the title. Returns the
    ``matplotlib.figure.Figure`` (no pyplot state)."""
    from matplotlib.figure import Figure

    pos, quat = np.asarray(scene.pose[:3], np.float64), np.asarray(scene.pose[3:7], np.float64)
    fig = Figure(figsize=(5.2 * len(views), 5.4))
    witness = getattr(result, "witness", None)
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        if witness is not None and len(witness):
            poses = [(pos, quat)] + [(np.asarray(c, np.float64), quat) for c in witness]
            draw_pose_sequence_3d(scene.shape, scene.hand, poses, ax=ax, title="")
        else:
            draw_scene_3d(scene.shape, scene.hand, pos, quat, ax=ax, title="")
        ax.view_init(elev=elev, azim=azim)
        if abs(elev) < 1e-9 and abs(abs(azim) - 90.0) < 1e-9:     # looking along y: its ticks collapse
            ax.set_yticks([])
            ax.set_ylabel("")
        elif abs(elev) < 1e-9 and abs(azim) % 180.0 < 1e-9:      # along x
            ax.set_xticks([])
            ax.set_xlabel("")
        ax.set_title(f"view: elevation {elev:g}°, azimuth {azim:g}°", fontsize=8)

    def mm(v):
        return "—" if v is None else f"{v * 1e3:+.2f} mm"

    fig.suptitle((title or f"{scene.name}: {result.verdict}")
                 + f"\nescape clearance {mm(result.escape_clearance)} (negative: penetration needed to escape), "
                   f"deformation depth {mm(result.deformation_depth)}", fontsize=10)
    fig.tight_layout()
    return fig
