"""Clearance of a 3D object against one hand's parts, and the certified bounds of cells of SE(3).

For an object pose ``q = (t, R)`` in the hand frame (``T_q p = R p + t``) and one set of hand parts ``H``
(a union of connected primitives :class:`~cagejax.geometry.parts3d.Parts3D`, hand frame):

- ``obj(q) = min_i sdf_H(T_q s_i) − r_i`` over the object's *samples* ``(s_i, r_i)``: either its boundary
  samples (``r_i = 0``; every surface point within ``e`` of a sample) or, for an object that is a union of
  balls swept along a skeleton (sphere, torus, dumbbell), points ``s_i`` of the skeleton with the radius
  ``r_i`` of the ball swept there (every skeleton point within ``e`` of a sample of its own primitive,
  :func:`skeleton_samples`);
- ``out(q) = min_k max_{r ∈ R_k} sdf_O(T_q⁻¹ r)`` over each active part ``k``'s reference points ``R_k``;
- ``in(q)  = min_k min_{r ∈ R_k} sdf_O(T_q⁻¹ r)``;

each for the rigid parts and for rigid ∪ soft: the raw terms ``[6, N]``.

**What the SDFs must satisfy.** ``sdf_H`` (a :class:`Parts3D`) is 1-Lipschitz, exact outside ``H`` and
has the right sign everywhere. ``sdf_O`` has the right sign and never overstates a distance (outside:
``sdf_O <= dist(·, O)``; inside: ``|sdf_O| <= dist(·, ∂O)``); where the shape's SDF is exact outside
(``SDF_KIND != "bound"``) it also equals ``dist(·, O)`` outside. Each part's reference points lie *on*
the part (box corners, points of the sphere's surface, rim points of capsule ends and cylinder caps, the
torus's outer equator: :meth:`Parts3D.reference_points`), and each part is connected (a box, ball,
capsule, cylinder or solid torus).

**Certificate.** A cell is a box of translations (half-widths ``w``) times the rotations within
geodesic angle ``α`` of the centre's. Every point within ``ρ`` (the object's circumradius) of the
object's origin moves at most ``δ = |w| + 2ρ sin(α/2)`` between the centre pose ``q`` and any pose ``q'``
of the cell (:func:`cagejax.poses.motion_bound`); so ``g = T_q' T_q⁻¹`` moves every point of ``O(q)``
by at most ``δ`` (``O(q)`` = the object placed at ``q``, a closed set). For every ``q'`` of the cell:

- *Free.* Let ``obj − e − δ > 0`` and ``out − δ > 0``. (i) Every boundary point ``x`` of ``O(q')`` is
  ``T_q' p`` with ``p`` within ``e`` of a sample ``s``, so ``|x − T_q s| <= e + δ`` and ``sdf_H(x) >=
  obj − e − δ > 0``: ``∂O(q')`` misses ``H``. (For skeleton samples: every point ``x`` of ``O(q')`` is
  within ``r`` of a skeleton point ``T_q' c`` of a primitive of radius ``r``, ``c`` within ``e`` of a
  sample ``s`` of that primitive, so ``sdf_H(x) >= sdf_H(T_q s) − r − e − δ > 0``: all of ``O(q')``
  misses ``H``, which already proves the cell free.) (ii) For each part ``k`` some reference point
  ``r`` has ``sdf_O(T_q⁻¹ r) > δ``, so ``dist(r, O(q)) > δ`` (the SDF never overstates) and, as every
  point of ``O(q')`` is within ``δ`` of one of ``O(q)``, ``r ∉ O(q')``. (iii) The part is connected and
  misses ``∂O(q')``, so it lies in the interior of ``O(q')`` or in its exterior (two disjoint open sets);
  it has the point ``r`` outside, so it lies wholly outside: ``O(q') ∩ H = ∅``. Moreover the distance:
  the nearest point of ``O(q')`` to ``H`` is a boundary point, so ``dist(O(q'), H) >= obj − e − δ``
  (skeletons: directly from (i)). Hence ``lower = min(obj − e, out) − δ``. Step (ii) is why reference
  points must be *on* the part (a point merely near it could be outside while the part is inside) and
  (iii) why a part must be connected. Without the ``out`` term an object could swallow a small part
  whole while none of its boundary samples enters it.
- *Blocked.* ``obj + δ < 0``: a sample moves by at most ``δ``, so ``sdf_H(T_q' s) − r < 0``; for a
  boundary sample the point ``T_q' s ∈ ∂O(q')`` lies in ``H``; for a skeleton sample the ball of radius
  ``r`` about ``T_q' s``, which is part of ``O(q')``, meets ``H`` (outside ``H`` the SDF is the
  distance). ``in + δ < 0``: some reference point ``r`` has depth ``dist(r, ∂O(q)) >= −in > δ``, so the
  ball ``B(r, −in)`` lies in ``O(q)`` and ``g`` puts it, as ``B(g r, −in)`` with ``|g r − r| <= δ``, in
  ``O(q')`` around ``r``: ``r ∈ O(q') ∩ H``. Hence ``upper = min(obj, in) + δ``.
  As a value, for ``O(q')`` apart from ``H`` at distance ``d``: ``d <= obj + δ`` (samples lie on the
  surface or the skeleton balls lie in the object, and ``sdf_H`` is the distance outside), and ``d <=
  dist(r, O(q')) <= dist(r, O(q)) + δ``, which is ``in + δ`` where ``sdf_O`` is exact outside; for a
  ``"bound"`` SDF a positive ``in`` may understate ``dist(r, O(q))`` and is not used for ``upper``
  (``in < 0`` still is: then ``d <= max(δ + in, 0)``).
- *Far cells.* The object lies within ``ρ`` of its origin, so ``dist(O(q'), H) >= dist(box, bbox) − ρ``
  for the cell's translation box and the parts' bounding box: ``lower`` is at least that.

*Per-point motion.* The rotation moves a point ``p`` of the object by at most ``κ|p|``, ``κ = 2 sin(α/2)``
(``|(R' − R) p| = |(R'Rᵀ − I) R p|`` and ``R'Rᵀ`` turns by at most ``α``), and the translation by at
most ``|w|``; so each sample and each reference point may carry its own motion instead of the common
``δ``, which only uses ``|p| <= ρ``. With ``v_i = sdf_H(T_q s_i) − r_i``: *free* — a boundary point
(or skeleton point) ``p`` within ``e`` of ``s_i`` has ``|p| <= min(|s_i| + e, ρ)``, so ``lower = min(min_i
(v_i − κ·min(|s_i| + e, ρ)) − e, out_m) − |w|``; *blocked* and the distance from above — the sample itself
lies on the surface (or its ball in the object), so ``upper = min(min_i (v_i + κ|s_i|), in_m) + |w|``.
For a reference point ``r`` at ``l = Rᵀ(r − t)`` in the object frame, the poses of the cell see it at
``l' = R'ᵀ(r − t')`` with ``|l' − l| <= |w| + κ|l|`` (and, by the argument above, every point of
``O(q')`` is within ``|w| + κρ`` of ``O(q)``): each of the two motions alone proves step (ii) or the
depth argument, so ``m = κ·min(ρ, |l|)`` per point, ``out_m = min_k max_j (sdf_O(l_kj) − m_kj)`` and
``in_m = min_k min_j (sdf_O(l_kj) + m_kj)`` (``dist(·, O)`` is 1-Lipschitz and ``sdf_O`` never
overstates it). For skeleton objects and points near the origin this is several times tighter than
``δ``: a dumbbell's ball is held by its centre, ``|s| = ℓ/2`` against ``ρ = ℓ/2 + R``. The engine's
cells use this form (:func:`cell_bounds`); :func:`bounds` of the raw terms at the centre is the
common-``δ`` form.

So for every pose of the cell: if the object is apart from the parts at distance ``d``, ``lower <= d
<= upper``; if it overlaps them, ``lower <= 0`` (no quantitative claim on a penetration depth; an
``upper < 0`` proves the overlap). The nominal clearance ``c = min(obj, out)`` (clipped to ``[lower,
upper]``) feeds the continuous measures.

**Hand-skeleton form.** Parts that are balls swept along a skeleton (spheres, capsules, tori) and
*rods* (cylinders of radius ``r`` at most half their length) can be seen from the object instead: rows
``(c_j, r_j, r'_j, e_j)`` of points ``c_j`` of the part's skeleton (the rod's axis), every skeleton point
within ``e_j`` of a row of its primitive, with an *outer* radius ``r_j`` (the union of the balls
``B(c, r_j)`` over the skeleton contains the part: for a rod, the capsule of its radius) and an *inner*
radius ``r'_j`` (``B(c_j, r'_j)`` lies in the part: a rod's axis point at ``t`` from the nearer end gets
``min(r, t)``). With ``l_j = Rᵀ(c_j − t)``, ``s_j = sdf_O(l_j)`` and ``m_j = κ·min(|l_j|, ρ)``, for every
pose ``q'`` of the cell:

- *Free / distance from below.* Every point ``x`` of the part is in a ball ``B(c, r_j)`` with ``c`` a
  skeleton point within ``e_j`` of ``c_j``, so ``dist(x, O(q')) >= dist(c_j, O(q')) − e_j − r_j``, and
  ``dist(c_j, O(q')) >= dist(c_j, O(q)) − |w| − m_j`` (the pose's motion of the point ``l_j`` seen from
  the object, as for the reference points) ``>= s_j − |w| − m_j`` (``sdf_O`` never overstates a
  distance; when ``s_j < 0`` the right side is negative). So ``dist(O(q'), part) >= min_j (s_j − r_j −
  e_j − m_j) − |w|``, and a positive value proves the part and ``O(q')`` apart — whole balls are
  bounded, so no ``out`` term is needed for these parts and no part can be swallowed unseen.
- *Blocked / distance from above.* ``dist(c_j, O(q')) <= max(s_j + m_j + |w|, 0)`` where ``sdf_O`` is
  exact outside (``s_j >= 0``), and also when ``s_j < 0``: the ball ``B(l_j, −s_j)`` lies in the object,
  and the cell's poses move it by at most ``|w| + m_j``. The ball ``B(c_j, r'_j)`` lies in the part, so
  the distance is at most ``s_j + m_j + |w| − r'_j``, and a negative value proves an overlap. A
  ``"bound"`` SDF may understate a positive ``s_j``; where the shape proves a factor ``k`` with
  ``dist(·, O) <= k·sdf_O`` outside (:meth:`~cagejax.shapes3d.base.Shape3D.sdf_outside_factor`: the
  ellipsoid's ratio of its largest to its least radius) the row enters with ``k·s_j`` in place of
  ``s_j``, else only the rows with ``s_j < 0`` are used. (The foam cylinders around an egg: their axis
  lies outside it while the egg presses into them, so without ``k`` no row could ever prove the foam
  squeezed.)

*Surface rows.* A box or a wide cylinder ``P`` is seen through points of its *boundary* (``r_j = r'_j =
0``, every boundary point within ``e_j`` of a row) when it is narrower than the object: its diameter
below a lower bound of the object's (two samples that far apart), so ``O(q')`` never lies inside ``P``.
The object is connected, so if it meets ``P`` it meets ``∂P`` (it is not inside ``P`` and not outside
it): some boundary point lies in ``O(q')`` and the row bound above is ``<= 0`` there; if it misses ``P``
the nearest point of ``P`` lies on ``∂P``, where the bound holds. The upper bound holds for any point of
the part. Boxes get a grid on each face, cylinders a grid of angles × heights and a square grid on each
cap pulled onto the disc (:func:`box_surface`, :func:`cylinder_surface`), at the samples' covering error.

These enter the rows ``out`` (nominal ``min_j (s_j − r_j)``), ``out moved`` (``min_j (s_j − r_j − e_j −
m_j)``) and ``in moved`` of :func:`_terms`; the samples then meet only the other parts. A rod's axis
needs ``L/h`` points against ``≈ A/h²`` boundary samples of the object, each against every part: for the
U gripper's rods this cuts the kernel's work per cell by one to two orders of magnitude
(docs/engine3d.md); a small box's surface needs fewer points than the object's when it is smaller. The
cost is looseness where the outer capsule sticks out of a rod's flat end (by at most ``r``) and at its
rim (the inner balls shrink there).

**Samples or skeleton.** A skeleton needs far fewer points for the same error ``e`` (a torus of major
radius ``R`` needs ``≈ πR/e`` points on its centre circle against ``≈ 4π²Rr/e²`` on its surface) and has
no ``out`` blind spot; :func:`geometry` uses it whenever the shape has one.

**Rounding.** The kernels compute in float32 in the hand frame; every bound carries the allowance of
:func:`rounding_allowance_3d`, which scales :func:`cagejax.cspace.clearance.rounding_allowance` (the same
magnitude argument) to the longer chains of the 3D kernel.

**Cost.** Per configuration and part set: ``M`` samples × the parts' primitives SDF evaluations of the
hand and ``8 ×`` parts of the object (:func:`sdf_evaluations_per_config`).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jax import lax

from ..geometry.parts3d import REFERENCE_POINTS, Parts3D
from ..poses import quat_normalize, quat_to_matrix, rotation_factor
from .clearance import ROUNDING_OPS, rounding_allowance

CHUNKS = (256, 2048)  # configurations per jitted evaluation: few compiled shapes per scene structure (each
                      # shape traced and lowered costs 0.3-0.8 s on first use, even with the compilation cache)
N_RAW = 6                # obj, out, in for rigid parts, then for rigid ∪ soft parts
ROUNDING_OPS_3D = 96     # rounded operations on the longest chain of a 3D bound (rounding_allowance_3d)
_BLOCK = 16              # samples per scan step


def rounding_allowance_3d(translation_box, part_boxes, radius: float) -> float:
    """The float32 rounding allowance (m) of every 3D bound: with ``T`` the largest coordinate of the
    translation box ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` (hand frame) the poses lie in, ``B``
    the largest coordinate of the parts' boxes and ``ρ`` the object's circumradius,

        allowance = u · (T + B + ρ) · ROUNDING_OPS_3D,    u = 2⁻²⁴,

    i.e. :func:`~cagejax.cspace.clearance.rounding_allowance` for a planar box of the same ``T`` and no
    angle axis, scaled from its ``ROUNDING_OPS`` operations to ``ROUNDING_OPS_3D``. Every operand is at
    most ``T + B + ρ`` in magnitude, as in 2D; the longest chain is longer: the quaternion rounded and
    normalised (≈ 6 relative errors, doubled in the quadratic rotation matrix, plus ≈ 4 forming it), the
    rotation of a point (a 3-term dot product per coordinate, ≈ √3 × the matrix's error plus 3) and its
    translation, a box primitive's own rotation into its frame (≈ 12), the primitive's distance
    (offset, abs, norm, root: ≈ 6; the torus's two roots ≈ 8; an object's SDF at a reference point about
    as many) and the bound's subtractions (3): about 60, counted as 96 for margin. The tests measure the
    float32 kernel against float64 and find it well inside."""
    box = np.asarray(translation_box, np.float64)
    t = float(np.max(np.abs(box))) if box.size else 0.0
    planar = rounding_allowance(np.array([-t, -t]), np.array([t, t]), part_boxes, radius)
    return planar * ROUNDING_OPS_3D / ROUNDING_OPS


def _frame(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``u[3]`` to an orthonormal frame."""
    a = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = a - (a @ u) * u
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def skeleton_samples(skeleton: Parts3D, spacing: float) -> tuple[np.ndarray, float]:
    """Points of a skeleton (a :class:`Parts3D` of spheres, capsules and tori: balls swept along
    points, segments and circles) as ``samples[M, 4]`` = (point (3), radius of its primitive) and the
    covering error ``e`` (m): every point of every primitive's skeleton is within ``e <= spacing / 2``
    of a sample *of that primitive*.

    Proof. A sphere's skeleton is its centre (one sample, error 0). A segment of length ``L`` gets
    ``n = ceil(L / spacing)`` equal steps, ends included: error ``L / (2n)``. A circle of radius ``R``
    gets ``k = max(3, ceil(2πR / spacing))`` equally spaced points: a point of it is at angle ``<= π/k``
    from one, at chord ``2R sin(π / 2k) <= πR / k <= spacing / 2``."""
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"skeleton spacing = {spacing!r}: must be a positive length in metres")
    act = {k: np.asarray(getattr(skeleton, k + "_active"), bool) for k in ("box", "cylinder")}
    if act["box"].any() or act["cylinder"].any():
        raise ValueError("a skeleton is made of spheres, capsules and tori only")
    rows, err = [], 0.0
    s = np.asarray(skeleton.spheres, np.float64)[np.asarray(skeleton.sphere_active, bool)]
    rows += [s]
    for row in np.asarray(skeleton.capsules, np.float64)[np.asarray(skeleton.capsule_active, bool)]:
        a, b, r = row[0:3], row[3:6], row[6]
        length = float(np.linalg.norm(b - a))
        n = max(1, math.ceil(length / spacing))
        t = np.arange(n + 1)[:, None] / n
        rows.append(np.concatenate([a + t * (b - a), np.full((n + 1, 1), r)], 1))
        err = max(err, length / (2 * n))
    for row in np.asarray(skeleton.tori, np.float64)[np.asarray(skeleton.torus_active, bool)]:
        c, u, big, r = row[0:3], row[3:6] / np.linalg.norm(row[3:6]), row[6], row[7]
        k = max(3, math.ceil(2 * math.pi * big / spacing))
        e1, e2 = _frame(u)
        phi = 2 * np.pi * np.arange(k) / k
        pts = c + big * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
        rows.append(np.concatenate([pts, np.full((k, 1), r)], 1))
        err = max(err, 2 * big * math.sin(math.pi / (2 * k)))
    return np.concatenate(rows, 0).reshape(-1, 4), err


ROD_ASPECT = 0.5         # a hand cylinder joins the hand skeleton when radius <= ROD_ASPECT * length
HAND_SPACING = 0.25      # hand-skeleton spacing as a fraction of the sample spacing (1D: cheap to refine)
HAND_COLUMNS = 6         # a hand row: point (3, hand frame), outer radius, inner radius, covering error (m)
ROW_COST = 2.0           # a hand row costs about this many sample-part evaluations (measured on CPU)


def _nodes(half: float, step: float) -> np.ndarray:
    """Equally spaced points of ``[−half, half]``, ends included, at most ``step`` apart."""
    return np.linspace(-half, half, max(2, math.ceil(2 * half / step) + 1)) if half > 0 else np.zeros(1)


def box_surface(row: np.ndarray, error: float) -> np.ndarray:
    """``[M, 3]`` points of the boundary of the box ``row`` (:class:`Parts3D` box row, hand frame): on
    each face a grid whose cells are at most ``√2·error`` on a side, so every point of the face is within
    ``error`` (half a cell's diagonal) of a node."""
    c, half, rot = row[0:3], row[3:6], quat_to_matrix(np.asarray(row[6:10], np.float64) / np.linalg.norm(row[6:10]))
    axes = [_nodes(h, math.sqrt(2) * error) for h in half]
    pts = []
    for a in range(3):
        for side in (-1.0, 1.0):
            grid = np.meshgrid(*[axes[b] if b != a else np.array([side * half[a]]) for b in range(3)], indexing="ij")
            pts.append(np.stack(grid, -1).reshape(-1, 3))
    return c + np.concatenate(pts) @ rot.T


def cylinder_surface(row: np.ndarray, error: float) -> np.ndarray:
    """``[M, 3]`` points of the boundary of the solid cylinder ``row`` (from, to, radius; hand frame),
    every boundary point within ``error`` of one: on the side ``m = ⌈√2·π r / error⌉`` angles × heights
    at most ``√2·error`` apart (a side point is within ``π r / m`` of its nearest angle's chord and half
    a height step of its height); on each cap a square grid of step ``√2·error`` pulled onto the disc
    (the nearest-point map onto a convex set never lengthens a distance)."""
    a, b, r = row[0:3], row[3:6], float(row[6])
    length = float(np.linalg.norm(b - a))
    u = (b - a) / length
    e1, e2 = _frame(u)
    m = max(8, math.ceil(math.sqrt(2) * math.pi * r / error))
    phi = 2 * np.pi * np.arange(m) / m
    ring = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2                       # [m, 3]
    t = (_nodes(0.5 * length, math.sqrt(2) * error) + 0.5 * length) / length
    side = (a + t[:, None, None] * (b - a) + r * ring[None]).reshape(-1, 3)
    g = _nodes(r, math.sqrt(2) * error)
    x, y = [v.ravel() for v in np.meshgrid(g, g, indexing="ij")]
    scale = np.minimum(1.0, r / np.maximum(np.hypot(x, y), 1e-300))
    disc = (x * scale)[:, None] * e1 + (y * scale)[:, None] * e2
    return np.concatenate([side, a + disc, b + disc])


def hand_rows(parts: Parts3D, spacing: float, surface_error: float = 0.0, object_diameter: float = 0.0,
              object_samples: int = 0, object_width: float = 0.0) -> tuple[np.ndarray, float, Parts3D]:
    """The parts of a hand seen from the object (*hand-skeleton form*, module docstring): ``rows[M, 6]``
    (:data:`HAND_COLUMNS`), the largest covering error of a row (m) and the *rest*: a :class:`Parts3D`
    of the parts left to the object's samples.

    Spheres (centre), capsules (points of the segment) and tori (points of the centre circle) are
    exactly unions of balls of their radius: outer = inner = radius. A *rod*, a cylinder of radius ``r``
    at most ``ROD_ASPECT`` × its length ``L``, is sampled on its axis: the capsule of radius ``r`` (outer
    radius) contains it, and the ball of radius ``min(r, t, L − t)`` about the axis point at ``t`` from
    one end (inner radius) lies in it. Skeleton points at ``spacing`` (:func:`skeleton_samples`).

    With ``surface_error > 0`` the boxes and the other cylinders become *surface rows* (points of their
    boundary, radii 0, within ``surface_error`` of every boundary point: :func:`box_surface`,
    :func:`cylinder_surface`) when the object never fits inside the part and either the part is *thin*
    or its points cost less than the ``object_samples`` evaluations it takes off (``ROW_COST`` each);
    the others stay with the samples. The object never fits inside a part narrower than
    ``object_diameter`` (a lower bound of the object's diameter) nor inside one thinner than
    ``object_width`` (twice the radius of a ball inside the object; a box's thickness is its least
    side, a cylinder's the least of its length and its diameter): such a part is *thin*. The object's
    samples enter a thin part at most half its thickness deep, while its boundary points lie as deep
    inside the object as the object's own inner ball: a way through a palm plate then needs that much
    penetration, and coarse cells already prove it blocked (docs/engine3d.md)."""
    act = {k: np.asarray(getattr(parts, k + "_active"), bool) for k in ("box", "sphere", "capsule", "cylinder",
                                                                         "torus")}
    cyl = np.asarray(parts.cylinders, np.float64)
    length = np.linalg.norm(cyl[:, 3:6] - cyl[:, 0:3], axis=1)
    rod = act["cylinder"] & (cyl[:, 6] <= ROD_ASPECT * length)
    balls = Parts3D.make(spheres=np.asarray(parts.spheres)[act["sphere"]],
                         capsules=np.asarray(parts.capsules)[act["capsule"]], tori=np.asarray(parts.tori)[act["torus"]])
    rows, err = [], 0.0

    def add(points, outer, inner, e):
        rows.append(np.concatenate([points, np.broadcast_to(outer, (len(points), 1)),
                                    np.broadcast_to(inner, (len(points), 1)), np.full((len(points), 1), e)], 1))

    if balls.count:
        pts, e = skeleton_samples(balls, spacing)
        add(pts[:, :3], pts[:, 3:4], pts[:, 3:4], e)
        err = e
    for row in cyl[rod]:
        a, b, r = row[0:3], row[3:6], row[6]
        span = float(np.linalg.norm(b - a))
        n = max(1, math.ceil(span / spacing))
        t = np.arange(n + 1) / n
        add(a + t[:, None] * (b - a), r, np.minimum(r, np.minimum(t, 1 - t) * span)[:, None], span / (2 * n))
        err = max(err, span / (2 * n))
    boxes = np.asarray(parts.boxes, np.float64)[act["box"]]
    wide = cyl[act["cylinder"] & ~rod]
    keep_boxes, keep_wide = np.ones(len(boxes), bool), np.ones(len(wide), bool)
    if surface_error > 0:
        for rows_of, keep, surface, diameter, thickness in (
                (boxes, keep_boxes, box_surface, lambda row: 2 * np.linalg.norm(row[3:6]), lambda row: 2 * np.min(row[3:6])),
                (wide, keep_wide, cylinder_surface, lambda row: math.hypot(np.linalg.norm(row[3:6] - row[0:3]), 2 * row[6]),
                 lambda row: min(np.linalg.norm(row[3:6] - row[0:3]), 2 * row[6]))):
            for i, row in enumerate(rows_of):
                thin = thickness(row) < object_width
                if thin or diameter(row) < object_diameter:
                    pts = surface(row, surface_error)
                    if thin or ROW_COST * len(pts) < object_samples:
                        add(pts, 0.0, 0.0, surface_error)
                        err = max(err, surface_error)
                        keep[i] = False
    rest = Parts3D.make(boxes=boxes[keep_boxes], cylinders=wide[keep_wide])
    rows = np.concatenate(rows, 0) if rows else np.zeros((0, HAND_COLUMNS))
    return rows, float(err), rest


def _padded(samples: np.ndarray) -> np.ndarray:
    """``samples`` (rows) repeated at the end (a repeated sample leaves every minimum unchanged) to a
    multiple of ``_BLOCK`` whose block count is ``2^j`` or ``3·2^(j−1)``: few compiled shapes serve every
    count as the sample spacing is refined (consecutive sizes differ by 3/2 or 4/3, so at most half more
    work)."""
    blocks = max(1, -(-len(samples) // _BLOCK))
    j = max(0, math.ceil(math.log2(blocks)))
    size = 2 ** j if j < 2 or 3 * 2 ** (j - 2) < blocks else 3 * 2 ** (j - 2)
    pad = size * _BLOCK - len(samples)
    return np.concatenate([samples, np.repeat(samples[-1:], pad, 0)], 0).astype(np.float32)


def _rotations(quat):
    """``[C, 3, 3]`` rotation matrices of ``quat[C, 4]`` (normalised here; ``q`` and ``−q`` give bitwise
    the same matrix: every entry is a product of two components)."""
    return quat_to_matrix(quat_normalize(quat))


def _hand_min_over_samples(rigid: Parts3D, soft: Parts3D, samples, rot, pos, kappa, e, radius):
    """Per part set ``P`` (rigid, then soft) the three minima over the samples ``(s_i, r_i)`` of
    ``v_i = sdf_P(T_q s_i) − r_i`` (``[C]`` each): ``min v_i``, ``min v_i − κ·min(|s_i| + e, ρ)`` and
    ``min v_i + κ|s_i|``, ``κ[C]`` the rotation factor ``2 sin(α/2)`` of each cell (0 for a single
    pose: the three agree), ``e`` the covering error, ``ρ`` the circumradius. One ``lax.scan`` over
    blocks of ``_BLOCK`` samples carrying elementwise minima over the configurations (memory
    ``_BLOCK × C × primitives``)."""
    def body(carry, blk):                                            # blk: [K, 4]
        p = blk[:, None, :3]                                            # [K, 1, 3]
        w = jnp.stack([p[..., 0] * rot[None, :, i, 0] + p[..., 1] * rot[None, :, i, 1] + p[..., 2] * rot[None, :, i, 2]
                       + pos[None, :, i] for i in range(3)], -1)        # R s + t, [K, C, 3], hand frame
        r = blk[:, 3:4]
        norm = jnp.sqrt(jnp.sum(blk[:, :3] * blk[:, :3], axis=1))[:, None]
        m_lo = jnp.minimum(norm + e, radius) * kappa[None]               # [K, C]
        m_hi = norm * kappa[None]
        out = []
        for parts, k in ((rigid, 0), (soft, 3)):
            v = parts.sdf(w) - r
            out += [jnp.minimum(carry[k], jnp.min(v, axis=0)), jnp.minimum(carry[k + 1], jnp.min(v - m_lo, axis=0)),
                    jnp.minimum(carry[k + 2], jnp.min(v + m_hi, axis=0))]
        return tuple(out), None

    inf = jnp.full(pos.shape[:1], jnp.inf, pos.dtype)
    mins, _ = lax.scan(body, (inf,) * 6, samples.reshape(-1, _BLOCK, 4))
    return mins


def _object_terms(shape, parts: Parts3D, rot, pos, kappa, radius):
    """``(out, out_moved, in_moved)`` (``[C]`` each) of ``parts``: per active part the max (``out``) /
    min (``in``) over its reference points ``r_j`` of the object's SDF seen from the object, ``l_j =
    Rᵀ (r_j − t)``, then the min over the parts; the *moved* forms take ``m_j = κ·min(ρ, |l_j|)`` off
    each point's value (``out``) or add it (``in``): how far ``l_j`` can move, in the object frame, for
    the rotations of the cell (module docstring)."""
    refs = parts.reference_points()                                  # [P, 8, 3]
    if refs.shape[0] == 0:
        inf = jnp.full(pos.shape[:1], jnp.inf, pos.dtype)
        return inf, inf, inf
    d = refs[:, :, None, :] - pos[None, None]                         # [P, 8, C, 3]
    local = jnp.stack([d[..., 0] * rot[:, 0, i] + d[..., 1] * rot[:, 1, i] + d[..., 2] * rot[:, 2, i]
                       for i in range(3)], -1)                         # Rᵀ d, elementwise
    v = shape.sdf(local)                                               # [P, 8, C]
    m = jnp.minimum(jnp.sqrt(jnp.sum(local * local, axis=-1)), radius) * kappa
    act = parts.active()[:, None]
    out = jnp.where(act, jnp.max(v, axis=1), jnp.inf)
    out_m = jnp.where(act, jnp.max(v - m, axis=1), jnp.inf)
    in_m = jnp.where(act, jnp.min(v + m, axis=1), jnp.inf)
    return jnp.min(out, axis=0), jnp.min(out_m, axis=0), jnp.min(in_m, axis=0)


def _hand_skeleton_terms(shape, rows, rot, pos, kappa, radius, outside_factor):
    """``(out, out_moved, in_moved)`` (``[C]`` each) of the hand rows ``(c_j, r_j, r'_j, e_j)``
    (:func:`hand_rows`): with ``l_j = Rᵀ (c_j − t)``, ``s_j = sdf_O(l_j)`` and ``m_j = κ·min(|l_j|, ρ)``,
    ``out = min_j (s_j − r_j)`` (nominal), ``out_moved = min_j (s_j − r_j − e_j − m_j)`` and
    ``in_moved = min_j (s̄_j + m_j − r'_j)`` with ``s̄_j = s_j`` where ``s_j < 0`` and ``k·s_j``
    elsewhere, ``k = outside_factor`` (1 where the SDF is exact outside; a ``"bound"`` SDF may
    understate a positive distance by that factor, ``inf``: only its negative values are used). Module
    docstring, *hand-skeleton form*."""
    shift = jnp.einsum("cji,cj->ci", rot, pos)                        # Rᵀ t, [C, 3]

    def body(carry, blk):                                            # blk: [K, 6]
        c = blk[:, None, :3]                                            # [K, 1, 3]
        # Rᵀ (c − t) written out elementwise ([K, C] per coordinate; a batched 3 × 3 product is slow on CPU)
        lx, ly, lz = (c[..., 0] * rot[None, :, 0, i] + c[..., 1] * rot[None, :, 1, i] + c[..., 2] * rot[None, :, 2, i]
                      - shift[None, :, i] for i in range(3))
        v = shape.sdf_xyz(lx, ly, lz)                                   # [K, C]
        m = jnp.minimum(jnp.sqrt(lx * lx + ly * ly + lz * lz), radius) * kappa[None]
        outer, inner, err = blk[:, 3:4], blk[:, 4:5], blk[:, 5:6]
        up = _outside_scaled(v, outside_factor) + m - inner
        return (jnp.minimum(carry[0], jnp.min(v - outer, axis=0)),
                jnp.minimum(carry[1], jnp.min(v - outer - err - m, axis=0)),
                jnp.minimum(carry[2], jnp.min(up, axis=0))), None

    inf = jnp.full(pos.shape[:1], jnp.inf, pos.dtype)
    mins, _ = lax.scan(body, (inf,) * 3, rows.reshape(-1, _BLOCK, HAND_COLUMNS))
    return mins


def _outside_scaled(v, k):
    """``v`` where negative, else ``k·v``: an upper bound of the distance outside from an SDF value
    ``v`` that understates it by at most the factor ``k >= 1`` (finite: an unknown factor is passed as
    the largest float32, which turns every positive value into ``inf``; :func:`kernel_factor`). One
    product and one max in the kernel's innermost loop."""
    return jnp.maximum(v, v * k)


def kernel_factor(geom) -> np.float32:
    """``geom.outside_factor`` as the kernels take it: float32, ``inf`` as the largest finite float32
    (``0 · inf`` would be NaN at a point on the surface; ``0 · max`` is 0, the exact distance there)."""
    return np.float32(min(geom.outside_factor, float(np.finfo(np.float32).max)))


def _terms(shape, rigid: Parts3D, soft: Parts3D, samples, hand_rigid, hand_soft, pos, quat, kappa, e, radius,
           outside_factor):
    """``[12, C]``: per part set (rigid, then rigid ∪ soft) the rows ``obj, obj lowered, obj raised,
    out, out moved, in moved`` (:func:`_hand_min_over_samples`, :func:`_object_terms`); ``rigid`` and
    ``soft`` are the parts the samples see, the hand-skeleton rows (:func:`_hand_skeleton_terms`) of
    the others enter ``out``, ``out moved`` and ``in moved``."""
    rot = _rotations(quat)
    mins = _hand_min_over_samples(rigid, soft, samples, rot, pos, kappa, e, radius)
    obj_r, obj_s = mins[:3], mins[3:]
    sets = []
    for parts, rows in ((rigid, hand_rigid), (soft, hand_soft)):
        refs = _object_terms(shape, parts, rot, pos, kappa, radius)
        skel = _hand_skeleton_terms(shape, rows, rot, pos, kappa, radius, outside_factor)
        sets.append(tuple(jnp.minimum(a, b) for a, b in zip(refs, skel)))
    out_r, out_s = sets
    both = [jnp.minimum(a, b) for a, b in zip(obj_r + out_r, obj_s + out_s)]
    return jnp.stack(list(obj_r + out_r) + both)


@jax.jit
def raw_clearance(shape, rigid: Parts3D, soft: Parts3D, samples, hand_rigid, hand_soft, outside_factor, pos, quat):
    """``[6, C]``: obj, out, in for the rigid parts, then for rigid ∪ soft, at the object poses
    ``pos[C, 3]`` (m), ``quat[C, 4]`` (``w x y z``; hand frame). ``samples[M, 4]``: object-frame points
    and radii against the parts ``rigid`` and ``soft``; ``hand_rigid``, ``hand_soft``: hand-skeleton
    rows ``[K, 6]`` of the other parts (:func:`hand_rows`; module docstring; ``M`` and ``K``
    multiples of 16). Pure and traceable; float32 in the engine."""
    zero = jnp.zeros(pos.shape[:1], pos.dtype)
    t = _terms(shape, rigid, soft, samples, hand_rigid, hand_soft, pos, quat, zero, 0.0, jnp.inf, outside_factor)
    return t[jnp.array(_NOMINAL_ROWS)]


_NOMINAL_ROWS = (0, 3, 5, 6, 9, 11)      # obj, out, in (= in moved by 0) of each part set in _terms


@dataclasses.dataclass(frozen=True)
class Geometry3D:
    """Everything the 3D clearance needs for one object against one hand (hand frame)."""
    shape: object
    rigid: Parts3D
    soft: Parts3D
    samples: np.ndarray           # [M, 4] object-frame points and radii, padded (float32)
    sample_count: int             # samples before padding
    sample_error: float           # e: every surface (or skeleton) point within e of a sample (m)
    skeleton: bool                # samples are skeleton points (True) or boundary samples (False)
    radius: float                 # ρ: object circumradius about its origin (m)
    bbox_rigid: np.ndarray        # [2, 3]: bounding box of the rigid parts (hand frame)
    bbox_all: np.ndarray          # … of rigid ∪ soft parts
    outside_factor: float         # k: dist <= k·sdf_O outside (1: exact outside; inf: positive values unused)
    translation_limit: float      # T: largest |coordinate| of a pose the allowance covers (m)
    rounding: float               # float32 rounding allowance added to every bound (m)
    sampled_rigid: Parts3D = None  # the rigid parts the samples see (all of them without a hand skeleton)
    sampled_soft: Parts3D = None   # … of the soft parts
    hand_rigid: np.ndarray = None  # [K, 6] hand rows (hand_rows) of the other rigid parts, padded (float32)
    hand_soft: np.ndarray = None   # … of the other soft parts
    hand_error: float = 0.0        # the largest covering error of a hand row (m)

    @property
    def covering_error(self) -> float:
        """The largest covering error a bound uses (m): the samples' (when some part sees them) and
        the hand skeleton's; 0 when every bound is exact in its sampling."""
        sampled = self.sampled_rigid.count + self.sampled_soft.count > 0
        return max(self.sample_error if sampled else 0.0, self.hand_error)


def _hand_rows(rows: np.ndarray) -> np.ndarray:
    """Hand rows padded to the scan block (none: an empty ``[0, 6]`` array, a scan of no steps)."""
    if not len(rows):
        return np.zeros((0, HAND_COLUMNS), np.float32)
    return _padded(np.asarray(rows, np.float64))


def _diameter_lower_bound(points: np.ndarray) -> float:
    """A lower bound of the diameter of a set holding ``points[M, 3]``: the largest distance between its
    extreme points along the axes and the eight diagonals (each a pair of its points)."""
    dirs = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]] + [[1, i, j] for i in (1, -1) for j in (1, -1)], np.float64)
    proj = points @ dirs.T
    lo, hi = points[np.argmin(proj, 0)], points[np.argmax(proj, 0)]
    return float(np.max(np.linalg.norm(hi - lo, axis=1))) if len(points) else 0.0


def _width_lower_bound(shape) -> float:
    """Twice the radius of a ball inside ``shape`` (m): the ball about its origin of radius ``−sdf(0)``
    (no SDF overstates a depth), 0 where the origin is not inside. A part thinner than this cannot hold
    the object."""
    depth = -float(shape.sdf(jnp.zeros((1, 3), jnp.float32))[0])
    return max(0.0, 2.0 * depth * (1 - 1e-5))          # less the float32 rounding of the depth


def geometry(shape, rigid: Parts3D, soft: Parts3D, spacing: float, translation_box=None,
             use_skeleton: bool | None = None, use_hand_skeleton: bool = False,
             hand_spacing: float = HAND_SPACING) -> Geometry3D:
    """Prepare the clearance of ``shape`` against one hand's ``rigid`` and ``soft`` parts with sample
    spacing ``spacing`` (m; covering error ``spacing / 2``): the skeleton's points when the shape has a
    skeleton (unless ``use_skeleton`` is False), else its boundary samples. ``use_hand_skeleton``: the
    hand's spheres, capsules, tori and rods are seen through their own skeleton at ``hand_spacing`` ×
    the spacing (default :data:`HAND_SPACING`; any positive value is sound, the rows' covering error
    follows it), and (for boundary samples) its boxes and wide cylinders through points of their
    surface where that is cheaper (:func:`hand_rows`, module docstring); the samples only meet the
    other parts.
    ``translation_box`` (``[2, 3]``, hand frame, m): where the poses will lie, for the rounding
    allowance; default the parts' bounding box grown by twice the circumradius (beyond it the far-cell
    rule decides)."""
    rho = float(shape.circumradius())
    skel = shape.skeleton() if use_skeleton in (None, True) else None
    if use_skeleton and skel is None:
        raise ValueError(f"shape {shape.name!r} has no skeleton")
    both = Parts3D.concat(rigid, soft)
    bbox_r, bbox_a = rigid.bounds(), both.bounds()
    if skel is not None:
        samples, err = skeleton_samples(skel, spacing)
    else:
        samples, err = np.asarray(shape.boundary_samples(spacing), np.float64), 0.5 * spacing
        samples = np.concatenate([samples, np.zeros((len(samples), 1))], 1)
    sampled_r, sampled_s, hand_err = rigid, soft, 0.0
    rows_r = rows_s = np.zeros((0, HAND_COLUMNS))
    if use_hand_skeleton:
        # boxes and wide cylinders become surface rows where the object cannot fit inside them and
        # they need fewer points than the object's surface (skeleton objects keep their samples)
        diameter = 0.0 if skel is not None else _diameter_lower_bound(samples[:, :3])
        width = 0.0 if skel is not None else _width_lower_bound(shape)
        args = (hand_spacing * spacing, err if skel is None else 0.0, diameter, len(samples), width)
        rows_r, err_r, sampled_r = hand_rows(rigid, *args)
        rows_s, err_s, sampled_s = hand_rows(soft, *args)
        hand_err = max(err_r, err_s)
        if skel is None and sampled_r.count + sampled_s.count == 0:   # no part sees the samples
            samples = samples[:1]
    if translation_box is None:
        translation_box = np.stack([bbox_a[0] - 2 * rho, bbox_a[1] + 2 * rho])
    limit = float(np.max(np.abs(np.asarray(translation_box, np.float64))))
    rounding = rounding_allowance_3d(translation_box, np.stack([bbox_r, bbox_a]), rho)
    return Geometry3D(shape, rigid, soft, _padded(samples), len(samples), float(err), skel is not None, rho,
                      bbox_r, bbox_a, float(shape.sdf_outside_factor()), limit, rounding,
                      sampled_r, sampled_s, _hand_rows(rows_r), _hand_rows(rows_s), float(hand_err))


def sdf_evaluations_per_config(geom: Geometry3D) -> int:
    """Point-SDF evaluations of one configuration: every (padded) sample against every primitive the
    samples see (inactive ones too: they are evaluated), 8 reference points per such primitive and one
    object SDF per (padded) hand row."""
    parts = geom.sampled_rigid.count + geom.sampled_soft.count
    hand = int(geom.hand_rigid.shape[0]) + int(geom.hand_soft.shape[0])
    return int(geom.samples.shape[0]) * parts + REFERENCE_POINTS * parts + hand


def _bounds(terms, pos, hw, e, bbox_rigid, bbox_all, radius, outside_factor, eps):
    """``[6, C]`` lower, nominal, upper (rigid, then rigid ∪ soft) of the cells centred at ``pos[C, 3]``
    with translation half-widths ``hw[C, 3]`` from their terms ``[12, C]`` (:func:`_terms`; module
    docstring; float32, ``eps`` covers the rounding)."""
    res = []
    tw = jnp.sqrt(jnp.sum(hw * hw, axis=-1))                           # translation half-diagonal
    for k, bbox in ((0, bbox_rigid), (6, bbox_all)):
        obj, obj_lo, obj_hi, out, out_m, in_m = (terms[k + j] for j in range(6))
        lower = jnp.minimum(obj_lo - e, out_m) - tw - eps
        gap = jnp.maximum(jnp.maximum(bbox[0] - (pos + hw), (pos - hw) - bbox[1]), 0.0)
        far = jnp.sqrt(jnp.sum(gap * gap, axis=-1))                     # translation box to parts' box
        lower = jnp.maximum(lower, far - radius - eps)
        # the reference points' 'in' where the SDF is exact outside, else only a negative one
        upper = jnp.minimum(obj_hi, jnp.where((in_m < 0) | (outside_factor <= 1), in_m, jnp.inf)) + tw + eps
        nominal = jnp.clip(jnp.minimum(obj, out), lower, upper)
        res += [lower, nominal, upper]
    return jnp.stack(res)


@jax.jit
def cell_bounds(shape, rigid: Parts3D, soft: Parts3D, samples, hand_rigid, hand_soft, pos, quat, hw, kappa, e, radius,
                bbox_rigid, bbox_all, outside_factor, eps):
    """``[6, C]`` certified bounds of the cells centred at ``pos[C, 3]``, ``quat[C, 4]`` with translation
    half-widths ``hw[C, 3]`` (m) and rotation factors ``kappa[C] = 2 sin(α/2)`` (α the cell's geodesic
    radius): each sample, reference point and hand-skeleton point moved by its own distance from the
    object's origin (module docstring, *per-point motion*)."""
    terms = _terms(shape, rigid, soft, samples, hand_rigid, hand_soft, pos, quat, kappa, e, radius, outside_factor)
    return _bounds(terms, pos, hw, e, bbox_rigid, bbox_all, radius, outside_factor, eps)


def _cell_args(geom: Geometry3D, half_widths, alpha, n: int):
    """Per-cell arguments ``(hw[n, 3], κ[n])`` (float32) from ``half_widths`` (m; ``[3]`` or ``[n, 3]``)
    and rotation radii ``alpha`` (rad; a scalar or ``[n]``), and the scalars of :func:`_bounds`."""
    f32 = np.float32
    hw = np.broadcast_to(np.asarray(half_widths, np.float64), (n, 3))
    kappa = rotation_factor(np.broadcast_to(np.asarray(alpha, np.float64), (n,)))
    # float32 rounding of κ, e and ρ is covered by the allowance's final subtractions
    scalars = dict(e=f32(geom.sample_error), bbox_rigid=geom.bbox_rigid.astype(f32), bbox_all=geom.bbox_all.astype(f32),
                   radius=f32(geom.radius), outside_factor=kernel_factor(geom), eps=f32(geom.rounding))
    return hw.astype(f32), kappa.astype(f32), scalars


def _check_limit(geom: Geometry3D, pos: np.ndarray, half_widths=0.0) -> None:
    reach = float(np.max(np.abs(pos))) + float(np.max(np.abs(half_widths))) if len(pos) else 0.0
    if reach > geom.translation_limit * (1 + 1e-6):
        raise ValueError(f"poses reach {reach:g} m from the hand origin, beyond the {geom.translation_limit:g} m "
                         "the geometry's rounding allowance covers (pass a larger translation_box)")


def kernel_arrays(geom: Geometry3D) -> tuple:
    """The leading arguments of :func:`raw_clearance` and :func:`cell_bounds` for ``geom``: shape, the
    parts the samples see, the samples and the hand-skeleton rows (device arrays)."""
    return (geom.shape, geom.sampled_rigid, geom.sampled_soft, jnp.asarray(geom.samples), jnp.asarray(geom.hand_rigid),
            jnp.asarray(geom.hand_soft))


MIN_PIECE_WORK = 1 << 19  # SDF evaluations of a small chunk's call worth a call of its own (measured on CPU)


def _pieces(n: int, spread: bool = True) -> list[tuple[int, int]]:
    """``(start, size)`` of the kernel calls for ``n`` poses, sizes from ``CHUNKS``. With ``spread`` the
    large chunk while at least two are left, then small ones for the rest, so that the last stretch is
    shared by the threads that run the calls (:func:`evaluate`); without, the large chunk while one is
    left, then small ones (or one large chunk where the small ones would add up to as much: a call's own
    cost outweighs what the threads gain where each pose is cheap). Only the last call is padded, by
    less than a small chunk (a single large chunk of 2,048 for 300 poses wasted 85 % of its work)."""
    small, big = CHUNKS
    out, s = [], 0
    while n - s >= (2 if spread else 1) * big:
        out.append((s, big))
        s += big
    k = -(-(n - s) // small)
    if not spread and k * small >= big:
        return out + [(s, big)]
    return out + [(s + i * small, small) for i in range(k)]


def evaluate(geom: Geometry3D, pos, quat, cells: tuple | None = None) -> np.ndarray:
    """Raw clearance terms ``[6, N]`` at object poses ``pos[N, 3]``, ``quat[N, 4]`` (hand frame), in
    fixed chunks (``CHUNKS``, :func:`_pieces`; the last one padded by repeating a pose). With ``cells = (half_widths,
    α)`` the poses are cell centres of translation half-widths ``half_widths`` (m; ``[3]`` for all the
    cells or ``[N, 3]`` one row per cell) and rotation radius ``α`` (rad, geodesic; a scalar or
    ``[N]``) and the result is their certified bounds instead (:func:`cell_bounds`: each point moved
    by its own distance from the origin, at least as tight as :func:`bounds` of the raw terms). The calls
    run on the host's cores (:func:`cagejax.caging._each`, its ``"kernels"`` pool), each on its own
    poses: the values do not depend on how many threads there are."""
    pos = np.asarray(pos, np.float64).reshape(-1, 3)
    quat = np.asarray(quat, np.float64).reshape(-1, 4)
    n = len(pos)
    _check_limit(geom, pos, 0.0 if cells is None else cells[0])
    per_cell = _cell_args(geom, *cells, n=n) if cells is not None and n else None
    arrays = kernel_arrays(geom)

    def piece(start_size):
        s, chunk = start_size
        rows = [pos[s:s + chunk], quat[s:s + chunk]]
        if per_cell is not None:
            rows += [per_cell[0][s:s + chunk], per_cell[1][s:s + chunk]]
        if len(rows[0]) < chunk:
            fill = chunk - len(rows[0])
            rows = [np.concatenate([v, np.repeat(v[-1:], fill, 0)], 0) for v in rows]
        p, q = jnp.asarray(rows[0].astype(np.float32)), jnp.asarray(rows[1].astype(np.float32))
        if per_cell is None:
            return np.asarray(raw_clearance(*arrays, kernel_factor(geom), p, q))
        return np.asarray(cell_bounds(*arrays, p, q, jnp.asarray(rows[2]), jnp.asarray(rows[3]), **per_cell[2]))

    pieces = _pieces(n, spread=CHUNKS[0] * sdf_evaluations_per_config(geom) >= MIN_PIECE_WORK)
    if not pieces:
        return np.empty((N_RAW, 0), np.float32)
    from ..caging import _each
    # XLA:CPU runs one call of the kernel on one core (the same throughput pinned to a single core),
    # and calls from two threads run at once: the pieces on the host's cores, each independent of the
    # others, so the result is bitwise that of one thread (a new shape is still compiled once: JAX
    # makes the second thread wait for the first one's compilation)
    return np.concatenate(_each(piece, pieces, pool="kernels"), 1)[:, :n]


def bounds(geom: Geometry3D, raw, pos, half_widths, alpha) -> np.ndarray:
    """``[6, N]``: lower, nominal, upper clearance for the rigid parts, then for rigid ∪ soft, of the
    cells centred at ``pos[N, 3]`` with raw terms ``raw[6, N]`` (:func:`evaluate` at the centres),
    translation half-widths ``half_widths`` (m; ``[3]`` or ``[N, 3]``) and rotation radius ``α`` (rad; a
    scalar or ``[N]``; 0 and zero widths: a single pose), every point moved by the motion bound of
    the circumradius ``ρ`` (``2ρ sin(α/2)``; the module docstring's certificate with ``|s| = ρ``).
    Certified, the far-cell rule included; :func:`evaluate` with ``cells`` is at least as tight."""
    pos = np.asarray(pos, np.float64).reshape(-1, 3)
    _check_limit(geom, pos, half_widths)
    hw, kappa, scalars = _cell_args(geom, half_widths, alpha, len(pos))
    raw = np.asarray(raw, np.float64)
    m = kappa.astype(np.float64) * geom.radius
    terms = []
    for obj, out, inn in (raw[0:3], raw[3:6]):     # e_h taken off every out term: the skeleton rows' share
        terms += [obj, obj - m, obj + m, out, out - m - geom.hand_error, inn + m]
    return np.asarray(_bounds(jnp.asarray(np.stack(terms), jnp.float32), jnp.asarray(pos, jnp.float32),
                              jnp.asarray(hw), **scalars))
