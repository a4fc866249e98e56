"""The certified caging-based-grasp check in 3D, on sparse cells of the object's pose space.

**Pose spaces.** Which poses must be told apart depends on the object's symmetry
(:meth:`cagejax.shapes3d.base.Shape3D.symmetry`):

- ``"all"`` (the sphere): only its centre matters; C-space = translations R³ (m³).
- ``("revolution", flip)`` (cylinders, torus, dumbbell, bulb, cup, a spheroid): only the direction
  of its axis matters; C-space = translations × directions S² (``flip``: a body also symmetric about
  its mid-plane, so ``d`` and ``−d`` are the same pose and the directions are S²/±, the projective
  plane). A direction ``d`` is placed by the shortest rotation taking z to ``d``.
- a finite group (cuboid, general ellipsoid): C-space = translations × SO(3), unit quaternions with
  ``q ≡ −q``. A group holding the half turns about the object's x, y and z axes (``i, j, k``: every
  cuboid and general ellipsoid) is reduced to SO(3)/D2: right multiplication by ``i, j, k`` permutes
  and negates the quaternion's components, so face 0 of the quaternion cube is one zone and its sides
  are glued to each other by exact signed permutations of the cells (:func:`_half_turn_folds`). The
  group's other copies ``q·g`` of a pose are explored as distinct points (sound: a path of the quotient
  lifts to SO(3), so caging and escape are the same questions there; the cost is ``|G|/4`` times that
  of one zone, ``|G|`` without the half turns).

Rotation cells are the cube-surface cells of :mod:`cagejax.poses.so3_cells` (directions: the 6 or 3
faces of the cube-sphere; rotations: the 4 faces of the quaternion cube), with exact per-cell
geodesic radii. A cell of the pose space = (translation box at a level per axis) × (rotation cell at
one level); it is a leaf of a tree whose roots are ``resolution / 2^coarse_levels`` translation cells
per axis times the rotation cells at level 0 of base ``rotation_base``.

**Adjacency.** Two leaves are joined iff they share a piece of a facet of positive measure: same
rotation cell and translation boxes sharing a face piece, or same translation box and rotation cells
sharing a facet piece — inside one cube face by integer boxes, across cube faces (and across the
``q ≡ −q`` / ``d ≡ −d`` identification) by the explicit gluing of
:class:`cagejax.poses.so3_cells.CubeSurfaceCells` applied to integer boxes at the finest level, and
with the half turns folded back onto face 0.
Every joined pair's closed pose sets meet (a certainly free chain is a continuous free path), and
the leaves whose closures hold any one pose are joined among themselves through such facets (a
product of translation boxes and rotation cells, each facet-connected around a point), so a
continuous path meets a chain of joined leaves (no edge is missing for the caging proof).

**Certificate** (as the 2D sparse engine, :mod:`cagejax.cspace.sparse`, whose tree and graph it
uses). Each cell's clearance bounds come from :mod:`cagejax.cspace.clearance3d` at its centre pose
with the motion bound ``δ = |translation half-widths| + 2ρ·sin(α/2)`` (``α`` the rotation cell's
radius, ρ the circumradius) and the boundary-sample (or skeleton) covering error.

1. ``q_obj ∈ Cfree`` by the zero-size cell at ``q_obj``, finer samples until decided.
2. A lazy flood of ``K⁺`` (cells with rigid ``upper >= 0``) from the leaves holding ``q_obj``; cells
   next to the flood are evaluated in batches; *distant* cells (translation box farther than ρ from
   the parts' bounding box) are certainly free and outside the hand and stop the flood.
3. ``K⁺`` closed ⇒ caged; the certainly free cells (``lower > 0``) joined to ``q_obj`` (``K⁻``)
   reaching a distant cell ⇒ escapes (witness: that chain of cells). Soft condition on the
   rigid ∪ soft bounds: certain if every cell of ``K⁺`` has ``upper' < 0``, false if a cell of ``K⁻``
   has ``lower' > 0``.
4. Otherwise the boundary cells of ``K⁺`` are refined along the term that dominates their
   uncertainty: the translation half-diagonal (split the widest translation axes), the rotation term
   ``2ρ sin(α/2)`` (split the rotation cell into its 4 or 8 children) or the sample error (halve the
   sample spacing), first those the likelier answer needs (the best candidate escape path, or the
   deep cells of the wall a cage needs on the leak paths and around the cage, then the paths, their
   neighbours and the cage: :func:`_focus`; once caged, only the cells of ``K⁺`` with ``upper' >= 0``),
   ``burst`` times in a row; until each condition is certain, or its
   certified interval is narrower than ``tolerance``, or the finest levels / the caps are hit
   (``unknown`` naming the open condition and ``stats['stopped']``).

Intervals (m) as in 2D: escape clearance between the bottlenecks of the lower and the upper field,
deformation depth between ``-max_{K⁺} upper'`` and ``-max lower'`` over ``K⁻`` and ``q_obj``.

**Measures.** ``capture_measure`` = the measure of the nominal ``ICS(q_obj)``: the sum over its cells
of translation volume × rotation measure, in ``capture_measure_unit``: ``m^3`` (sphere), ``m^3*sr``
(directions: solid angle, exact per cell; with the flip the directions up to sign, 2π sr in all) or
``m^3*SO(3) fraction`` (rotations: the cell's share of the Haar measure of SO(3), 1 in all, by
Gauss–Legendre quadrature per cell).

**Poses.** ``Scene3D.pose`` = ``(x, y, z, qw, qx, qy, qz)``: the object's origin (m) and unit
quaternion (MuJoCo order) in the hand frame; ``hand_pose`` the same for the hand in the world. The
check works in the hand frame, so ``hand_pose`` changes nothing it computes; ``q`` and ``−q`` are the
same pose. ``witness``: ``[L, 3]`` translations for the sphere, ``[L, 7]`` poses
``(x, y, z, qw, qx, qy, qz)`` otherwise (cell centres, hand frame; with the half turns lifted to one
continuous chain of SO(3) from ``q_obj``: :meth:`PoseSpace3D.lift`).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .cspace import clearance3d as _cl3
from .cspace.sparse import LOWER_R, LOWER_S, NOMINAL_R, NOMINAL_S, UPPER_R, UPPER_S, PlanarCells, SparseResult, \
    _EdgesAndRefinement, _Graph, _Tree, _local_focus, flood_from
from .poses import SymmetryZones, quaternion, rotation_factor
from .poses.so3_cells import CubeSurfaceCells, direction_cells, rotation_cells
from .shapes3d import SHAPES_3D
from .shapes3d.base import Shape3D


def _within(value, bounds):
    """``value`` clipped to the certified interval ``bounds = [lo, hi]`` (None ends are open)."""
    if value is None or bounds is None:
        return value
    lo, hi = bounds
    return float(min(max(value, -math.inf if lo is None else lo), math.inf if hi is None else hi))


SUPPORTED_SHAPES = tuple(SHAPES_3D)      # every 3D shape of the library has a certified check
IDENTITY = (1.0, 0.0, 0.0, 0.0)
LEAK_PATHS = 32          # leak paths refined per round while a cage is being proved (_focus)
ZONE_GROWTH = 1.5        # the wall's zone (grid.wall_zone) grows by this factor at every stalled round (_wall_zone)
STALL = 0.99             # a round that leaves the escape clearance's upper bound above STALL x its last value stalls (_focus)
MAX_SAMPLES = 1 << 17     # object samples (and hand rows) per evaluation at the finest spacing step (cost, memory)
CAPTURE_UNITS = {"translations": "m^3", "directions": "m^3*sr", "rotations": "m^3*SO(3) fraction"}


@dataclasses.dataclass(frozen=True)
class GridSpec3D:
    """How finely to look in 3D. ``resolution``: target cells along x, y, z over the box around the
    hand; the root cells are ``resolution / 2^coarse_levels`` per axis, and a cell may be halved
    ``coarse_levels + max_refinements + extra_levels`` times along each translation axis.
    ``rotation_base``: intervals per cube-face coordinate of the root rotation cells (None: 2; about
    30° cells for directions, 71° for rotations); ``rotation_levels``: how many times a rotation cell
    may be split (None: 6 for directions, 5 for rotations). ``sample_spacing`` (m): the boundary
    sample spacing of root cells (None: the mean root cell width), halved up to ``spacing_steps``
    times (fewer where the samples would exceed :data:`MAX_SAMPLES`). ``tolerance`` (m): a
    condition whose certified interval around its threshold is narrower stops being refined
    (``unknown``). ``max_cells``: evaluated cells; ``max_seconds``: wall time of
    the refinement (both caps give ``unknown`` with the reason). ``wall_zone``: None (off), or how
    far beyond the nominal cage, in root cell widths, the wall around a cage is refined first (grown
    by ``ZONE_GROWTH`` at every stalled round; :func:`_wall_zone`, docs/engine3d.md "The wall's
    zone"); with rotation cells only (a sphere's check keeps the 2D engine's order).
    ``hand_spacing``: the spacing of the points on the hand's rods, balls and tori as a fraction of
    the sample spacing (default ``clearance3d.HAND_SPACING``, 1/4; coarser rows cost less per cell and
    are refined with the samples; docs/engine3d.md "Seen from the object")."""
    resolution: tuple[int, int, int] = (64, 64, 64)
    coarse_levels: int = 2
    max_refinements: int = 2
    extra_levels: int = 4
    tolerance: float = 1e-4
    max_cells: int = 4_000_000      # evaluated cells: about 1 GB of tree and edges per million (measured)
    max_seconds: float = 60.0
    burst: int = 2
    rotation_base: int | None = None
    rotation_levels: int | None = None
    sample_spacing: float | None = None
    spacing_steps: int = 6
    wall_zone: float | None = None
    hand_spacing: float = _cl3.HAND_SPACING


@dataclasses.dataclass(frozen=True)
class Scene3D:
    """One 3D hand configuration and object pose (module docstring, *Poses*): ``shape`` a 3D shape
    (:data:`SUPPORTED_SHAPES`), ``hand`` a 3D hand (:mod:`cagejax.hands3d`), ``pose`` and
    ``hand_pose`` 7-tuples ``(x, y, z, qw, qx, qy, qz)`` (m; unit quaternion)."""
    shape: Shape3D
    pose: tuple
    hand: object
    grid: GridSpec3D = GridSpec3D()
    hand_pose: tuple = (0.0, 0.0, 0.0) + IDENTITY
    name: str = "scene"
    expect: str | None = None
    config: dict | None = None

    dimension = 3

    def replace(self, **kw) -> "Scene3D":
        return dataclasses.replace(self, **kw)


class UnsupportedShape(ValueError):
    """A 3D shape whose certified check does not exist (its symmetry is not one the engine knows)."""


def translation_box(shape: Shape3D, hand, spec: GridSpec3D):
    """``(lower[3], root_width[3], root_shape[3], bbox_all[2, 3])``: the box of translations the check
    covers (m, hand frame). Per axis ``a`` with ``n = resolution[a] / 2^coarse_levels`` root cells:
    the parts' bounding box grown by ``ρ + margin`` spans ``n − 2`` of them, one more on each side, so
    the outer layer lies farther than ``ρ + margin`` from every part (distant)."""
    from .geometry.parts3d import Parts3D
    bbox = np.asarray(Parts3D.concat(hand.rigid_parts(), hand.soft_parts()).bounds(), np.float64)
    rho = float(shape.circumradius())
    n = np.array([max(4, r >> spec.coarse_levels) for r in spec.resolution], np.int64)
    extent = bbox[1] - bbox[0]
    margin = 0.01 * float(np.max(extent + 2 * rho))
    width = (extent + 2 * rho + 2 * margin) / (n - 2)
    lower = bbox[0] - rho - margin - width
    return lower, width, tuple(int(v) for v in n), bbox


def box_contains(scene: Scene3D, pos) -> bool:
    lower, width, shape, _ = translation_box(scene.shape, scene.hand, scene.grid)
    p = np.asarray(pos, np.float64)
    return bool(np.all(p >= lower) and np.all(p <= lower + width * np.asarray(shape)))


@dataclasses.dataclass(frozen=True)
class CageResult3D(SparseResult):
    """Result of :func:`check3d`: the sparse engine's result (:class:`cagejax.cspace.sparse.SparseResult`:
    verdict, conditions, measures in m, certified ``*_bounds``, ``undecided``, ``witness``, see the
    module docstring) with ``capture_measure`` in ``capture_measure_unit`` (module docstring,
    *Measures*) and the requested ``resolution``."""
    resolution: list = dataclasses.field(default_factory=list)
    capture_measure_unit: str = "m^3"

    def to_json(self) -> dict:
        d = super().to_json()
        d["resolution"] = self.resolution
        d["capture_measure_unit"] = self.capture_measure_unit
        return d


def pose_space_kind(shape: Shape3D) -> tuple[str, bool]:
    """``(kind, flip)``: ``"translations"`` (symmetry ``"all"``), ``"directions"`` (a body of
    revolution; ``flip`` when also symmetric about its mid-plane) or ``"rotations"`` (a finite
    group)."""
    sym = shape.symmetry()
    if isinstance(sym, str) and sym == "all":
        return "translations", False
    if isinstance(sym, tuple) and len(sym) == 2 and sym[0] == "revolution":
        return "directions", bool(sym[1])
    if isinstance(sym, (tuple, list, np.ndarray)) and len(sym) >= 1 and np.shape(np.asarray(sym, float))[-1] == 4:
        return "rotations", False
    raise UnsupportedShape(f"shape {shape.name!r}: symmetry {sym!r} is none of 'all', ('revolution', flip) or a "
                           "tuple of unit quaternions")


HALF_TURNS = SymmetryZones.of(np.eye(4))   # 1, i, j, k: its zone of the identity is the quaternion cube's face 0


def has_half_turns(group) -> bool:
    """Whether the rotation group ``group[G, 4]`` (unit quaternions) holds the half turns about the
    object's x, y and z axes (``±i, ±j, ±k``): every cuboid and general ellipsoid centred on its origin."""
    g = np.abs(np.asarray(group, np.float64).reshape(-1, 4))
    return all(bool(np.any(g[:, m] > 1 - 1e-9)) for m in (1, 2, 3))


def _half_turn_folds(rot: CubeSurfaceCells) -> dict:
    """``{m: (perm[3], sign[3])}`` for the faces ``m = 1, 2, 3`` of the quaternion cube: right
    multiplication by the half turn ``h = e_m`` (i, j or k) maps face ``m`` onto face 0 as the signed
    permutation ``u'_j = sign_j · u_perm_j`` of the face coordinates (``q·h`` permutes and negates the
    components of ``q``; the face centre ``e_m`` goes to ``e_m² = −1 ≡ 1``). On integer boxes of ``N``
    intervals per coordinate a negated coordinate's ``[lo, hi)`` becomes ``[N − hi, N − lo)`` (the cuts
    are odd in ``u``), so cells go to cells of the same level and radius."""
    e = np.eye(4)
    out = {}
    for m in (1, 2, 3):
        img = -quaternion.multiply(e[rot._others(m)], e[m])            # [3, 4]: the face's axes, moved
        perm = np.argmax(np.abs(img[:, 1:]), axis=0)
        out[m] = (perm, np.rint(img[perm, 1 + np.arange(3)]).astype(np.int64))
    return out


def _quat_from_z(d: np.ndarray) -> np.ndarray:
    """``[N, 4]``: the shortest rotation taking z to the unit directions ``d[N, 3]`` (a half turn about x
    for ``d = −z``), float64."""
    d = np.asarray(d, np.float64).reshape(-1, 3)
    return quaternion.between(np.array([0.0, 0.0, 1.0]), d, tol=1e-9, half_turn_axis=np.array([1.0, 0.0, 0.0]))


def _rotate_z(q) -> np.ndarray:
    """``R(q)·z`` of a unit quaternion ``q[4]`` (the axis of a body of revolution), float64."""
    return quaternion.to_matrix(np.asarray(q, np.float64))[..., :, 2]


_GL = np.polynomial.legendre.leggauss(4)


REFINE_SLICE = 8192   # cells split per slice of a refinement pass: the time cap is looked at between slices,
                      # so a pass overruns grid.max_seconds by at most one slice's evaluation
TABLE_CELLS = 1 << 18   # rotation levels with at most this many cells keep a table of centres and radii


class PoseSpace3D:
    """Translations (a box of root cells, per-axis levels) × rotation cells (``rot``, one level per cell,
    all face coordinates split together), laid out for :class:`cagejax.cspace.sparse._Tree`: axes
    0–2 translation units, axes 3… rotation units at the finest rotation level, cube face ``f``
    occupying ``[f·N, (f + 1)·N)`` on axis 3 (``N`` = intervals per face coordinate at the finest
    level). The tree only stores and splits integer boxes; geometry, adjacency and measures are here."""

    def __init__(self, kind: str, flip: bool, lower, root_width, root_shape, t_levels: int, rho: float,
                 base: int, r_levels: int, half_turns: bool = False):
        self.kind = kind
        self.half_turns = bool(half_turns and kind == "rotations")
        self.radius = float(rho)
        self.lower = np.asarray(lower, np.float64)
        self.root_width = np.asarray(root_width, np.float64)
        self.t_root = tuple(int(v) for v in root_shape)
        self.t_max = int(t_levels)
        if kind == "translations":
            self.rot, self.k, self.r_max, self.N, self.base = None, 0, 0, 1, 1
        else:
            self.rot: CubeSurfaceCells = direction_cells(base, flip) if kind == "directions" else rotation_cells(base)
            self.k = self.rot.dim - 1
            self.r_max = int(r_levels)
            self.base = int(base)
            self.N = self.rot.side(self.r_max)
        # with the half turns about the object's axes (SO(3)/D2) only the quaternion cube's face 0 has cells
        self.faces = 0 if not self.k else (1 if self.half_turns else self.rot.faces)
        self._folds = _half_turn_folds(self.rot) if self.half_turns else None
        r_shape = () if not self.k else (self.faces * self.base,) + (self.base,) * (self.k - 1)
        d = 3 + self.k
        self.tree_space = PlanarCells(tuple(self.lower) + (0.0,) * self.k, tuple(self.root_width) + (1.0,) * self.k,
                                      self.t_root + r_shape, (False,) * d, (self.t_max,) * 3 + (self.r_max,) * self.k,
                                      self.radius, 3)
        self.t_upr = 1 << self.t_max
        self.r_upr = 1 << self.r_max
        self._units_per_root = np.array([self.t_upr] * 3 + [self.r_upr] * self.k, np.int64)
        shape = self.tree_space.root_shape
        self._root_strides = np.array([int(np.prod(shape[a + 1:])) for a in range(len(shape))], np.int64)
        self._tables = {}                    # rotation level -> (centre quaternions, radii) of all its cells

    # -- translations -------------------------------------------------------------------------------
    def half_widths(self, level) -> np.ndarray:
        return 0.5 * self.root_width / np.left_shift(1, np.asarray(level, np.int64)[..., :3])

    def centres(self, level, index) -> np.ndarray:
        return self.lower + (2 * np.asarray(index, np.float64)[..., :3] + 1) * self.half_widths(level)

    def translation_box(self, level, index):
        hw, c = self.half_widths(level), self.centres(level, index)
        return c - hw, c + hw

    # -- rotations ----------------------------------------------------------------------------------
    def _groups(self, level):
        lv = np.asarray(level)[:, 3]
        for r in np.unique(lv):
            yield int(r), np.flatnonzero(lv == r)

    def rot_cells(self, r: int, index) -> np.ndarray:
        """``[n, dim]`` cells of :attr:`rot` at level ``r`` (face, indices) of tree rows ``index``."""
        idx = np.asarray(index, np.int64)[:, 3:]
        side = self.rot.side(r)
        return np.concatenate([idx[:, :1] // side, idx[:, :1] % side, idx[:, 1:]], 1)

    def rotation(self, level, index) -> tuple[np.ndarray, np.ndarray]:
        """Centre quaternions ``[n, 4]`` and exact geodesic radii ``α[n]`` (rad) of the cells' rotations."""
        n = len(level)
        quat = np.tile(np.asarray(IDENTITY), (n, 1))
        alpha = np.zeros(n)
        if not self.k:
            return quat, alpha
        for r, sel in self._groups(level):
            cells = self.rot_cells(r, np.asarray(index)[sel])
            per_face = self.rot.side(r) ** self.k
            if self.faces * per_face <= TABLE_CELLS:     # every cell of the level, computed once per check
                if r not in self._tables:
                    every = self.rot.all_cells(r)[:self.faces * per_face]     # face-major order
                    self._tables[r] = self._rotation_rows(r, every)
                flat = np.ravel_multi_index(tuple(cells.T), (self.faces,) + (self.rot.side(r),) * self.k)
                q_tab, a_tab = self._tables[r]
                quat[sel], alpha[sel] = q_tab[flat], a_tab[flat]
            else:
                quat[sel], alpha[sel] = self._rotation_rows(r, cells)
        return quat, alpha

    def _rotation_rows(self, r: int, cells) -> tuple[np.ndarray, np.ndarray]:
        c = self.rot.centre(r, cells)
        return (_quat_from_z(c) if self.kind == "directions" else c), self.rot.radius(r, cells)

    def rotation_measure(self, level, index) -> np.ndarray:
        """Measure of each cell's rotations: 1 (translations only), the solid angle (sr, exact) or the
        fraction of SO(3)'s Haar measure (4-point Gauss–Legendre per axis of the face box; the density
        on a face of the quaternion cube is ``(1 + |u|²)^−2``, the 4 faces together ``π²``)."""
        n = len(level)
        out = np.ones(n)
        if not self.k:
            return out
        for r, sel in self._groups(level):
            lo, hi = self.rot.box(r, self.rot_cells(r, np.asarray(index)[sel]))
            if self.kind == "directions":
                f = lambda u, v: np.arctan(u * v / np.sqrt(1 + u * u + v * v))  # noqa: E731
                out[sel] = (f(hi[:, 0], hi[:, 1]) - f(lo[:, 0], hi[:, 1]) - f(hi[:, 0], lo[:, 1])
                            + f(lo[:, 0], lo[:, 1]))
            else:
                x, w = _GL
                mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)          # [n, 3]
                pts = mid[:, None, :] + half[:, None, :] * x[None, :, None]   # [n, 4, 3]
                u0, u1, u2 = pts[:, :, None, None, 0], pts[:, None, :, None, 1], pts[:, None, None, :, 2]
                ww = w[:, None, None] * w[None, :, None] * w[None, None, :]
                dens = (1 + u0 ** 2 + u1 ** 2 + u2 ** 2) ** -2
                out[sel] = np.sum(dens * ww, (1, 2, 3)) * np.prod(half, 1) / math.pi ** 2
        return out

    def rotation_of_pose(self, quat) -> np.ndarray | None:
        """The point of :attr:`rot` for the object quaternion ``quat[4]``: its axis direction, or itself
        (with the half turns, its image ``q·h`` on face 0: :meth:`fold_rotation`)."""
        if not self.k:
            return None
        q = np.asarray(quat, np.float64)
        q = q / np.linalg.norm(q)
        if self.kind == "directions":
            return _rotate_z(q)
        return self.fold_rotation(q)[0] if self.half_turns else q

    def fold_rotation(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``(q·h, h)`` for unit quaternions ``q[..., 4]``: the half turn ``h`` of ``1, i, j, k`` (about no
        axis, x, y, z of the object) that puts the largest component of ``q·h`` first (the quaternion
        cube's face 0), ``w ≥ 0``: the canonical member of ``q``'s orbit under the half turns
        (:class:`cagejax.poses.SymmetryZones`). ``q`` and ``q·h`` place such an object identically."""
        return HALF_TURNS.canonical(q), HALF_TURNS.group[HALF_TURNS.zone_index(q)]

    # -- the tree's integer boxes -------------------------------------------------------------------
    def roots(self, lo: np.ndarray) -> np.ndarray:
        """Root cell ids of probe boxes with lower corners ``lo[Q, d]`` (units, integer or float)."""
        lo = np.asarray(lo)
        cell = (lo if lo.dtype.kind == "i" else np.floor(lo).astype(np.int64)) // self._units_per_root
        return cell @ self._root_strides

    def neighbours(self, tree: _Tree, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pairs ``(cell, leaf)``: every leaf sharing a positive-measure facet piece with each cell of
        ``ids`` (module docstring, *Adjacency*), by :meth:`_Tree.across` per facet; across a translation
        facet, or a rotation facet inside a cube face, from the cell of the same levels there."""
        lo, hi, index = tree.lo[ids], tree.hi[ids], tree.index[ids]
        order = tree.key_order(ids)
        total = np.asarray(self.t_root, np.int64) * self.t_upr
        src, dst = [], []

        def facet(rows, a, s):               # side s of axis a, the same-level cell across it in the tree
            pair = tree.across_facet(ids, rows, a, s, index[rows, a] + s, lo, hi, self.roots, order)
            src.append(pair[0])
            dst.append(pair[1])

        for a in range(3):
            for s in (-1, 1):
                q = hi[:, a] if s > 0 else lo[:, a] - 1
                facet(np.flatnonzero((q >= 0) & (q < total[a])), a, s)
        if self.k:
            for r, qlo, qhi, same, _ in self._probes(lo, hi, inside_boxes=False):
                if same is not None:
                    facet(r, *same)
                else:
                    pair = tree.across(ids[r], lambda sel, qlo=qlo, qhi=qhi: (qlo[sel], qhi[sel]), self.roots)
                    src.append(pair[0])
                    dst.append(pair[1])
        return np.concatenate(src), np.concatenate(dst)

    def _probes(self, lo: np.ndarray, hi: np.ndarray, inside_boxes: bool = True):
        """The rotation facets' probe boxes of the cells ``[lo, hi)`` (tree units, all axes):
        ``(rows, probe_lo, probe_hi, same, half_turn)``, :meth:`_rotation_probes` placed in the tree;
        ``half_turn[rows]`` the index (0–3: none, i, j, k) of the half turn a probe was folded by.
        Without ``inside_boxes`` the facets inside a cube face come without boxes (None)."""
        for r, face, rlo, rhi, same, turn in self._rotation_probes(lo[:, 3:], hi[:, 3:], inside_boxes):
            if rlo is None:
                yield r, None, None, same, turn
                continue
            qlo, qhi = lo[r].copy(), hi[r].copy()
            qlo[:, 3:], qhi[:, 3:] = rlo, rhi
            qlo[:, 3] += face * self.N
            qhi[:, 3] += face * self.N
            yield r, qlo, qhi, same, turn

    def _rotation_probes(self, lo: np.ndarray, hi: np.ndarray, inside_boxes: bool = True):
        """One-unit-thick boxes just beyond each facet of the rotation boxes ``[lo, hi)`` (units, axis 3
        offset by the face): ``(rows, face, probe_lo, probe_hi, same, turn)`` with local face coordinates; a
        facet on a cube-face side is carried to the glued face (:class:`CubeSurfaceCells` gluing).
        ``same = (tree axis, ±1)`` when the facet lies inside the cube face (the cell of the same levels
        across it has its tree index moved by ±1 on that axis), None across a cube-face side.
        With the half turns (SO(3)/D2) a probe that enters face ``m ≠ 0`` is folded back onto face 0 by
        the half turn ``h = e_m`` (:func:`_half_turn_folds`); ``turn[rows]`` is ``m`` there, 0 elsewhere."""
        rot, N, K = self.rot, self.N, self.k
        face = lo[:, 0] // N
        llo, lhi = lo.copy(), hi.copy()
        llo[:, 0] -= face * N
        lhi[:, 0] -= face * N
        axis, sigma = rot._axis_sign(face)
        others_f = rot._others(axis)                                         # [n, K]
        for k in range(K):
            for s in (-1, 1):
                inside = (lhi[:, k] < N) if s > 0 else (llo[:, k] > 0)
                r = np.flatnonzero(inside)
                if inside_boxes:
                    qlo, qhi = llo[r].copy(), lhi[r].copy()
                    qlo[:, k] = lhi[r, k] if s > 0 else llo[r, k] - 1
                    qhi[:, k] = qlo[:, k] + 1
                    yield r, face[r], qlo, qhi, (3 + k, s), np.zeros(len(r), np.int64)
                else:
                    yield r, None, None, None, (3 + k, s), np.zeros(len(r), np.int64)
                r = np.flatnonzero(~inside)
                if not len(r):
                    continue
                # from face (f, σ) through u_k = s into face (m, s), m = others(f)[k]; with the
                # identification v ≡ −v a face (m, −1) is (m, +1) with every coordinate negated
                m = others_f[r, k]
                flip = rot.antipodal and s < 0
                new_sign = np.ones_like(m) if rot.antipodal else np.full_like(m, s)
                sig_new = -sigma[r] if flip else sigma[r]
                others_m = rot._others(m)                                    # [len(r), K]
                qlo = np.empty((len(r), K), np.int64)
                qhi = np.empty((len(r), K), np.int64)
                rows = np.arange(len(r))
                for j in range(K):
                    ax = others_m[:, j]
                    is_f = ax == axis[r]
                    pos = np.argmax(others_f[r] == ax[:, None], axis=1)
                    clo, chi = llo[r][rows, pos], lhi[r][rows, pos]
                    if flip:
                        clo, chi = N - chi, N - clo
                    side = np.where(sig_new > 0, N - 1, 0)
                    qlo[:, j] = np.where(is_f, side, clo)
                    qhi[:, j] = np.where(is_f, side + 1, chi)
                new_face = rot._face_id(m, new_sign)
                turn = np.zeros(len(r), np.int64)
                if self._folds is not None:      # back onto face 0: u'_j = sign_j · u_perm_j
                    turn = new_face
                    for mf, (perm, sign) in self._folds.items():
                        sel = np.flatnonzero(new_face == mf)
                        flo, fhi = qlo[sel][:, perm], qhi[sel][:, perm]
                        qlo[sel] = np.where(sign > 0, flo, N - fhi)
                        qhi[sel] = np.where(sign > 0, fhi, N - flo)
                    new_face = np.zeros_like(new_face)
                yield r, new_face, qlo, qhi, None, turn

    def containing(self, tree: _Tree, pos, quat) -> np.ndarray:
        """Leaves whose closed cell holds (up to 1e-6 units in translation and 1e-9 rad in rotation) the
        pose ``(pos, quat)``."""
        unit = self.root_width / self.t_upr
        u = (np.asarray(pos, np.float64) - self.lower) / unit
        eps = 1e-6
        total = np.asarray(self.t_root, np.float64) * self.t_upr
        corners = np.stack(np.meshgrid(*[[-eps, eps]] * 3, indexing="ij"), -1).reshape(-1, 3)
        t = np.clip(u[None] + corners, 0.5 * eps, total - 0.5 * eps)
        if self.k:
            v = self.rotation_of_pose(quat)
            cells = self.rot.cells_meeting_ball(self.r_max, v, 1e-9)
            cells = cells[cells[:, 0] < self.faces]          # v lies on a face that has cells
            inside = self.rot.contains(self.r_max, cells, np.broadcast_to(v, cells.shape))
            cells = cells[inside] if inside.any() else self.rot.locate(self.r_max, v)[None]
            r = np.concatenate([cells[:, :1] * self.N + cells[:, 1:2], cells[:, 2:]], 1).astype(np.float64) + 0.5
            t = np.repeat(t, len(r), 0)
            r = np.tile(r, (len(corners), 1))
            p = np.concatenate([t, r], 1)
        else:
            p = t
        _, leaf = tree.overlapping(p, p + 1e-9, self.roots(p))
        return np.unique(leaf)

    def describe(self) -> str:
        if self.kind == "translations":
            return "R3 (translations; the object's rotations leave it unchanged)"
        if self.kind == "directions":
            what = "S2/+-" if self.rot.antipodal else "S2"
            return f"R3 x {what} (translations x axis directions of a body of revolution)"
        if self.half_turns:
            return "R3 x SO(3)/D2 (translations x rotations up to the object's half turns about x, y, z; q = -q)"
        return "R3 x SO(3) (translations x rotations, q = -q)"

    def lift(self, tree: _Tree, path: np.ndarray, quat) -> np.ndarray:
        """Centre quaternions ``[L, 4]`` of the cells ``path`` (a chain of joined leaves from the cell
        holding the pose ``quat``), made one continuous chain of SO(3) from ``quat``: with the half turns
        each cell ``B`` is placed as ``B·g``, where ``g`` collects the half turns of the folded facets
        the chain crossed (``A`` and ``B`` joined across a facet folded by ``h`` touch as ``A`` and
        ``B·h``, ``h = h⁻¹`` as a rotation), and consecutive quaternions have ``p·q ≥ 0``."""
        q, _ = self.rotation(tree.level[path], tree.index[path])
        if self.half_turns:
            g = self.fold_rotation(np.asarray(quat, np.float64) / np.linalg.norm(quat))[1]
            gs = [g]
            for a, b in zip(path[:-1], path[1:]):
                lo_a, hi_a = tree.lo[a:a + 1, 3:], tree.hi[a:a + 1, 3:]
                lo_b, hi_b = tree.lo[b, 3:], tree.hi[b, 3:]
                turn = 0
                if not np.all((lo_a < hi_b) & (lo_b < hi_a)):    # joined through a rotation facet
                    for _, qlo, qhi, _, tn in self._probes(tree.lo[a:a + 1], tree.hi[a:a + 1]):
                        if len(qlo) and np.all((qlo[0, 3:] < hi_b) & (lo_b < qhi[0, 3:])):
                            turn = int(tn[0])
                            if not turn:
                                break
                g = quaternion.multiply(np.eye(4)[turn], g)
                gs.append(g)
            q = quaternion.multiply(q, np.array(gs))
        for i in range(1, len(q)):
            if np.dot(q[i], q[i - 1]) < 0:
                q[i] = -q[i]
        return q


class _Engine(_EdgesAndRefinement):
    """State of one 3D check: the pose space, the tree of cells, the edge set, the per-step geometries."""

    def __init__(self, scene: Scene3D):
        spec = scene.grid
        self.spec = spec
        shape = scene.shape
        kind, flip = pose_space_kind(shape)
        half_turns = kind == "rotations" and has_half_turns(shape.symmetry())
        lower, width, root, bbox = translation_box(shape, scene.hand, spec)
        t_levels = spec.coarse_levels + spec.max_refinements + spec.extra_levels
        rho = float(shape.circumradius())
        base = spec.rotation_base or 2
        r_levels = spec.rotation_levels if spec.rotation_levels is not None else (6 if kind == "directions" else 5)
        self.space = PoseSpace3D(kind, flip, lower, width, root, t_levels, rho, base, r_levels, half_turns)
        self.tree = _Tree(self.space.tree_space)
        upper = lower + width * np.asarray(root)
        self.box = np.stack([lower, upper])
        self.rigid, self.soft = scene.hand.rigid_parts(), scene.hand.soft_parts()
        self.shape = shape
        self.h0 = float(spec.sample_spacing or np.mean(width))
        self.skeleton_only = kind == "translations" and shape.skeleton() is not None
        self.geoms = {}
        self.geom0 = self.geom(0)
        # the finest spacing step: at most spacing_steps, and no more samples, nor hand rows, than
        # MAX_SAMPLES (boundary samples grow about 4x per halving, skeleton points 2x; the hand rows as
        # from step 0 to step 1: 2x for skeletons, up to 4x with surface rows)
        grow = 2 if self.geom0.skeleton else 4
        self.step_cap = 0
        if self.geom0.covering_error > 0 and spec.spacing_steps > 0:
            rows = [g.hand_rigid.shape[0] + g.hand_soft.shape[0] for g in (self.geom0, self.geom(1))]
            grow_rows = min(4.0, max(2.0, rows[1] / rows[0])) if rows[0] else 2.0
            while self.step_cap < spec.spacing_steps and max(
                    self.geom0.sample_count * grow ** (self.step_cap + 1),
                    rows[0] * grow_rows ** (self.step_cap + 1)) <= MAX_SAMPLES:
                self.step_cap += 1
        self.bbox = np.asarray(self.geom0.bbox_all, np.float64)
        self._init_edges()
        self.cells = 0
        self.sdf = 0
        self.kernel_s = 0.0
        self.deadline = math.inf
        self._mark_distant(np.arange(self.tree.n))

    def geom(self, step: int):
        if step not in self.geoms:
            h = self.h0 / (1 << step)
            self.geoms[step] = _cl3.geometry(self.shape, self.rigid, self.soft, h if not self.skeleton_only else
                                             max(self.h0, self.space.radius), translation_box=self.box,
                                             use_hand_skeleton=self.shape.skeleton() is None,
                                             hand_spacing=self.spec.hand_spacing)
        return self.geoms[step]

    def sample_error(self, steps: np.ndarray) -> np.ndarray:
        return np.array([self.geom(int(s)).covering_error for s in range(int(np.max(steps, initial=0)) + 1)])[steps]

    def _mark_distant(self, ids) -> None:
        """Cells whose translation box is farther than ρ from the parts' bounding box: certainly free of
        every part and outside the hand; bounds from that distance alone."""
        t = self.tree
        lo, hi = self.space.translation_box(t.level[ids], t.index[ids])
        gap = np.maximum(np.maximum(self.bbox[0] - hi, lo - self.bbox[1]), 0.0)
        far = np.sqrt(np.sum(gap ** 2, 1)) - self.space.radius - self.geom0.rounding - 1e-9
        d = far > 0
        t.distant[ids] = d
        sel = ids[d]
        t.bounds[sel] = np.stack([far[d], np.full(d.sum(), np.inf), np.full(d.sum(), np.inf)] * 2, 1)
        t.evaluated[sel] = True

    def evaluate(self, ids: np.ndarray) -> None:
        """Certified bounds of cells ``ids`` (not distant) at their own sample spacing: one kernel call
        per spacing step, each cell with its own half-widths and rotation radius."""
        if not len(ids):
            return
        t = self.tree
        t0 = time.perf_counter()
        steps = t.step[ids]
        for st in np.unique(steps):
            sel = ids[steps == st]
            geom = self.geom(int(st))
            lv, ix = t.level[sel], t.index[sel]
            pos, hw = self.space.centres(lv, ix), self.space.half_widths(lv)
            quat, alpha = self.space.rotation(lv, ix)
            t.bounds[sel] = _cl3.evaluate(geom, pos, quat, cells=(hw, alpha)).T
            self.sdf += len(sel) * _cl3.sdf_evaluations_per_config(geom)
        t.evaluated[ids] = True
        self.cells += len(ids)
        self.kernel_s += time.perf_counter() - t0

    def split_choice(self, ids: np.ndarray) -> np.ndarray:
        """``[N, d + 1]`` booleans: which axes of each cell to split (translation axes, the rotation axes
        together) and last whether to halve its sample spacing. The terms of its uncertainty are the
        translation half-diagonal, ``2ρ sin(α/2)`` and the sample error: with rotation cells the
        largest refinable one alone (a cell gets at most 8 children), for translations only every
        term at least half the largest; among the translation axes those at least half as wide as
        the widest."""
        t, sp = self.tree, self.space
        lv = t.level[ids].astype(np.int64)
        hw = sp.half_widths(lv)
        below = lv[:, :3] < sp.t_max
        hw_eff = np.where(below, hw, 0.0)
        trans = np.sqrt(np.sum(hw ** 2, 1))
        _, alpha = sp.rotation(lv, t.index[ids])
        rot = sp.radius * rotation_factor(alpha)
        err = self.sample_error(t.step[ids])
        capped = (t.step[ids] >= self.step_cap) | (err <= 0)
        can_r = (lv[:, 3] < sp.r_max) if sp.k else np.zeros(len(ids), bool)
        terms = np.stack([np.where(below.any(1), trans, -np.inf), np.where(can_r, rot, -np.inf),
                          np.where(capped, -np.inf, err)], 1)
        top = np.max(terms, 1)
        if sp.k:                 # one group at a time: at most 8 children, never 2^(3 + k)
            pick = (np.arange(3)[None] == np.argmax(terms, 1)[:, None]) & np.isfinite(terms) & (top[:, None] > 0)
        else:
            pick = (terms >= 0.5 * top[:, None]) & np.isfinite(terms) & (top[:, None] > 0)
        out = np.zeros((len(ids), 3 + sp.k + 1), bool)
        out[:, :3] = pick[:, :1] & below & (hw_eff >= 0.5 * np.max(hw_eff, 1, keepdims=True))
        out[:, 3:3 + sp.k] = pick[:, 1:2]
        out[:, -1] = pick[:, 2]
        return out

    def refine(self, ids: np.ndarray, soft: bool) -> bool:
        """Refine cells ``ids`` along :meth:`split_choice`, evaluate the new cells, and repeat on those
        still boundary, ``burst`` passes in all. False if none of ``ids`` could be refined."""
        t = self.tree
        d = 3 + self.space.k
        if not len(ids):
            return False
        for k in range(self.spec.burst):
            if not len(ids):
                break
            choice = self.split_choice(ids)
            act = choice.any(1)
            if not act.any():
                return k > 0
            ids, choice = ids[act], choice[act]
            room = max(self.spec.max_cells - self.cells, 0) >> d
            if k > 0 and (room < len(ids) or time.perf_counter() > self.deadline):
                break
            ids, choice = ids[:max(room, 1)], choice[:max(room, 1)]
            # the leaves next to a split cell list their neighbours again (their edges to it go; a cell
            # the deadline then leaves unsplit only costs its neighbours a second listing)
            parents = np.zeros(t.n, bool)
            parents[ids[choice[:, :d].any(1)]] = True
            t.queried[self.dst[parents[self.src]]] = False
            t.queried[self.src[parents[self.dst]]] = False
            still_open = []
            for s in range(0, len(ids), REFINE_SLICE):   # the deadline is looked at between slices
                if s and time.perf_counter() > self.deadline:
                    break
                sid, sch = ids[s:s + REFINE_SLICE], choice[s:s + REFINE_SLICE]
                finer, splits = sch[:, d], sch[:, :d].any(1)
                t.step[sid[finer]] += 1
                new = t.split(sid[splits], sch[splits, :d])
                still_open.append(self._evaluate_refined(new, sid[finer & ~splits], soft))
            ids = np.concatenate(still_open)
        return True

    def _neighbours(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.space.neighbours(self.tree, ids)

    def flood(self, seeds: np.ndarray, deadline: float):
        """Lazy flood of ``K⁺`` from ``seeds``: ``(k_over, reached, complete)`` masks over cell ids —
        ``reached`` = ``K⁺`` and the leaves next to it — and whether it ran to its end (a cap stopped
        it otherwise: then ``K⁺`` is incomplete and proves nothing)."""
        return flood_from(self, seeds, deadline)


def _focus(g: _Graph, kov, b, seeds, far, stalled: bool = False, upper_tau: float | None = None, zone=None,
           lower_tau: float | None = None) -> list:
    """Where refining helps first while ``K⁺`` leaks out with rotation cells, likelier first (local
    masks; translations only use the 2D engine's focus). Two paths from
    ``q_obj`` to the distant set (fewest hops): the *escape* path through the cells whose nominal
    clearance is at least the nominal bottleneck (certifying it proves an escape) and the *leak* path
    through the cells whose upper bound is at least the upper bottleneck (the best way out the
    over-approximation still has: cutting it lowers the certified upper bound of the escape
    clearance, which proves a cage once negative; up to ``LEAK_PATHS`` of them, each avoiding the
    previous ones' cells, as a symmetric hand leaks in many equal places). When the nominal
    bottleneck is positive the escape path comes first, together with the *witness* path through
    the cells whose lower bound is at least the lower bottleneck ``lower_tau`` (the best certified
    chain so far: raising its worst cells above zero proves the escape; the fewest-hop escape path
    alone wanders from one coarse corridor to the next); otherwise the *wall* (docs/engine3d.md): the
    cells with a negative nominal clearance on the leak paths and among the *near* cells (those of
    ``K⁺`` no farther from ``q_obj`` in hops than its nearest distant cell), those on the leak paths
    and the deep ones (nominal below −1/8 of the cell's interval width) first: a closed wall of
    blocked cells can run where the penetration is deepest, and a cell whose centre is free is never
    blocked. Then both paths, then the paths with their neighbours and the near cells.

    ``zone`` (:func:`_wall_zone`): where given, the wall's near cells and leak cells are only those in
    it (the paths and the lists after the wall's are not restricted).

    ``stalled`` (the previous round lowered the upper bound ``U`` of the escape clearance by less
    than 1 %): first the *channel* at ``U/2``, the near cells with upper bound at least ``U/2`` and
    nominal clearance below it. A wall refined deepest first can leave the coarse cells of a wide
    leak for many rounds (fig. 15's cup: ``U`` stayed at 17.6 mm for three rounds); only cells of
    the channel can bring ``U`` below ``U/2``, the coarse ones first. ``upper_tau``: ``U`` where the
    caller has it (the upper bottleneck of ``b``), not computed again; ``lower_tau`` likewise."""
    def along(value, paths=1, tau=None):
        tau = g.bottleneck(kov, value, seeds, far) if tau is None else tau
        mask = np.zeros(g.m, bool)
        for path in g.paths(kov & (value >= tau), seeds, far, paths if math.isfinite(tau) else 0):
            mask[path] = True                 # each path avoids the inner cells of those before
        return tau, mask

    nominal = b[:, NOMINAL_R]
    tau, escape = along(nominal)
    upper_tau, leak = along(b[:, UPPER_R], LEAK_PATHS, upper_tau)
    leak &= nominal < 0                       # a cell whose centre is free is never cut: refine the others
    both = escape | leak
    tube = both.copy()
    tube[g.b[both[g.a]]] = True
    tube[g.a[both[g.b]]] = True
    hops = g.hops(kov, seeds)
    near = hops <= np.min(hops[far & kov], initial=np.inf)
    if tau > 0:                               # and the witness path: the best certified chain so far
        _, witness = along(b[:, LOWER_R], tau=lower_tau)
        return [escape | witness, both | witness, tube, tube | near]
    # the nominal field says caged: the whole wall around the cage is needed, not a few paths through it
    if zone is not None:
        near &= zone
        leak &= zone
    wall = (leak | near) & (nominal < 0)
    with np.errstate(invalid="ignore"):      # distant cells: infinite widths (never in the wall)
        depth = nominal / np.maximum(b[:, UPPER_R] - b[:, LOWER_R], 1e-12)     # < 0 in the wall: deeper if lower
    deep = wall & ((depth < -1 / 8) | leak)
    if stalled:                               # the channel at U/2 (docstring)
        half = 0.5 * upper_tau
        return [near & (b[:, UPPER_R] >= half) & (nominal < half), deep, wall, both, tube, tube | near]
    return [deep, wall, both, tube, tube | near]


def _nominal_cage(g: _Graph, kov, b, seeds) -> np.ndarray:
    """Local mask of the *nominal cage*: the cells of ``q_obj`` (``seeds``; free at ``q_obj`` itself,
    whatever their centre's value: a coarse cell's centre can sit in a thin part) and the cells of
    ``K⁺`` joined to them through cells with a non-negative nominal clearance."""
    free = kov & (b[:, NOMINAL_R] >= 0)
    free[seeds] = True
    return g.reached(free, seeds)


def _wall_zone(g: _Graph, kov, b, seeds, far, tree: _Tree, space: PoseSpace3D, scale: float) -> np.ndarray | None:
    """Local mask of the *zone* where the wall around a cage is looked for first (:func:`_focus`): the
    cells whose translation box comes within ``scale`` root cell widths (the widest axis's, m) of the
    bounding box of the *nominal cage* (:func:`_nominal_cage`). None where that cage reaches the
    distant set.

    Why: a leaking ``K⁺`` is flooded far out (on the cup in the U gripper most of its cells lay 20-80
    mm from ``q_obj``, where the thin walls and rods leave coarse cells undecided), and the *near* cells
    and leak paths ran through all of it; a closed wall of blocked cells needs only the C-obstacle just
    around the cage. The order of refinement is all it changes: every verdict stays certified, and the
    lists after the wall's still hold the rest."""
    k_nom = _nominal_cage(g, kov, b, seeds)
    if (k_nom & far).any():
        return None
    margin = scale * float(np.max(space.root_width))
    lo, hi = space.translation_box(tree.level[g.ids], tree.index[g.ids])
    return np.all(hi >= lo[k_nom].min(0) - margin, 1) & np.all(lo <= hi[k_nom].max(0) + margin, 1)


def check3d(scene: Scene3D) -> CageResult3D:
    """Certified caging-based-grasp check of a 3D scene (module docstring). Raises
    :class:`UnsupportedShape` for a shape whose symmetry the engine does not know."""
    from .caging import _and3, verdict_of
    t_start = time.perf_counter()
    spec = scene.grid
    deadline = t_start + spec.max_seconds
    tol = spec.tolerance
    eng = _Engine(scene)
    eng.deadline = deadline
    sp = eng.space
    q_pos = np.asarray(scene.pose[:3], np.float64)
    q_rot = np.asarray(scene.pose[3:7], np.float64)
    q_rot = q_rot / np.linalg.norm(q_rot)
    timings = {"setup_s": time.perf_counter() - t_start}
    stopped = None

    # 1. interference at q_obj: the zero-size cell, finer samples while open
    step = 0
    while True:
        geom = eng.geom(step)
        b = _cl3.evaluate(geom, q_pos[None], q_rot[None], cells=(np.zeros(3), 0.0))
        eng.cells += 1
        eng.sdf += _cl3.sdf_evaluations_per_config(geom)
        lo_q, hi_q = float(b[LOWER_R, 0]), float(b[UPPER_R, 0])
        interference = True if hi_q < 0 else (False if lo_q > 0 else None)
        if interference is not None or hi_q - lo_q < tol or geom.covering_error <= 0 or step >= eng.step_cap:
            break
        step = min(step + 2, eng.step_cap)
    lo_soft_q = float(b[LOWER_S, 0])         # c'(q_obj) >= this: q_obj's own lower bound on max c'
    interference_bounds = [lo_q, hi_q]
    timings["interference_s"] = time.perf_counter() - t_start
    rounds = 0

    def result(verdict, caged, soft, esc, cap, depth, esc_b, depth_b, undecided, witness=None):
        esc, depth = _within(esc, esc_b), _within(depth, depth_b)
        timings["total_s"] = time.perf_counter() - t_start
        timings["clearance_s"] = eng.kernel_s
        t = eng.tree
        leaves = np.flatnonzero(t.child[:t.n] < 0)
        lv = t.level[leaves]
        stats = {"cells_evaluated": int(eng.cells), "sdf_evaluations": int(eng.sdf), "rounds": rounds,
                 "leaves": int(len(leaves)), "max_level": [int(v) for v in lv.max(0)],
                 "level_cap": [sp.t_max] * 3 + ([sp.r_max] if sp.k else []),
                 "root_shape": list(sp.t_root), "finest_cell": [float(w) for w in sp.half_widths(lv.max(0)) * 2],
                 "tolerance": tol, "pose_space": sp.describe(), "capture_measure_unit": CAPTURE_UNITS[sp.kind],
                 "sample_spacing_finest": float(eng.geom(int(t.step[:t.n].max())).sample_error * 2)}
        if sp.k:
            fine = leaves[lv[:, 3] == lv[:, 3].max()][:1]
            _, a = sp.rotation(t.level[fine], t.index[fine])
            stats.update(rotation_cells=f"{sp.faces} cube face{'s' * (sp.faces > 1)}, base {sp.base}, up to {sp.r_max} levels",
                         rotation_roots=int(sp.faces * sp.base ** sp.k), finest_rotation_radius_deg=float(np.degrees(a[0])))
        if stopped:
            stats["stopped"] = stopped
        return CageResult3D(verdict, _and3(caged, soft), caged, soft, interference, esc, cap, depth,
                            interference_bounds, esc_b, depth_b, undecided, stats, dict(timings), witness,
                            resolution=list(spec.resolution), capture_measure_unit=CAPTURE_UNITS[sp.kind])

    if interference is True:
        return result("interference", False, None, None, None, None, None, None, [])

    caged = soft = None
    t = eng.tree
    prev_hi = math.inf
    zone_scale = spec.wall_zone
    while True:
        rounds += 1
        round_start = time.perf_counter()
        seeds_all = sp.containing(t, q_pos, q_rot)
        k_over, reached, complete = eng.flood(seeds_all, deadline)
        g = _Graph(t.n, eng.src, eng.dst, reached)
        b = t.bounds[g.ids].astype(np.float64)
        far = t.distant[g.ids]
        kov = k_over[g.ids]
        sd = g.local[seeds_all]
        sd = sd[sd >= 0]
        reach_over = bool((kov & far).any()) or not complete
        k_under = g.reached(kov & (b[:, LOWER_R] > 0), sd)
        escapes = bool((k_under & far).any())
        if escapes:
            caged, soft = False, False       # distant cells are certainly free of every part
        elif not reach_over and interference is False:
            caged = True
        if not complete:
            hi_esc = math.inf
        elif reach_over:
            hi_esc = g.bottleneck(kov, b[:, UPPER_R], sd, far)
        else:                                # a closed K⁺ is left only through a leaf next to it
            hi_esc = float(np.max(b[~kov, UPPER_R], initial=-np.inf))
        lo_esc = g.bottleneck(kov, b[:, LOWER_R], sd, far)
        esc_bounds = [lo_esc, hi_esc]
        inner = kov & ~far
        hi_m = float(np.max(b[inner, UPPER_S], initial=-np.inf)) if not reach_over else math.inf
        lo_m = float(np.max(b[k_under, LOWER_S], initial=-np.inf))
        if interference is False:            # q_obj itself lies in its component of Cfree
            lo_m = max(lo_m, lo_soft_q)
        depth_bounds = [-hi_m, -lo_m]
        if soft is None and caged is not False:
            if hi_m < 0:
                soft = True
            elif lo_m > 0:
                soft = False
        open_caged = caged is None and esc_bounds[1] - esc_bounds[0] >= tol \
            and not (interference is None and not reach_over)
        open_soft = soft is None and caged is not False and depth_bounds[1] - depth_bounds[0] >= tol
        if not (open_caged or open_soft):
            break
        if time.perf_counter() > deadline:
            stopped = f"time cap of {spec.max_seconds:g} s reached"
            break
        if eng.cells > spec.max_cells:
            stopped = f"cell cap of {spec.max_cells:,} evaluated cells reached"
            break
        rigid_boundary = (b[:, LOWER_R] <= 0) & (b[:, UPPER_R] >= 0)
        soft_boundary = (b[:, LOWER_S] <= 0) & (b[:, UPPER_S] >= 0)
        if caged is True:                    # only the soft condition is open: every cell of K⁺ needs upper' < 0
            cand = inner & (b[:, UPPER_S] >= 0)
        else:
            cand = inner & (rigid_boundary | (soft_boundary if open_soft else False))
        if reach_over and complete:
            if sp.k:
                stalled = hi_esc > STALL * prev_hi
                prev_hi = hi_esc
                zone = None
                if zone_scale is not None:
                    zone_scale *= ZONE_GROWTH if stalled else 1.0
                    zone = _wall_zone(g, kov, b, sd, far, t, sp, zone_scale)
                choice_ids = [g.ids[cand & m] for m in _focus(g, kov, b, sd, far, stalled, hi_esc, zone, lo_esc)] + [g.ids[cand]]
            else:                            # translations only: the 2D engine's focus
                first, second = _local_focus(g, kov, b, sd, far)
                choice_ids = [g.ids[cand & first], g.ids[cand & (first | second)], g.ids[cand]]
        else:
            choice_ids = [g.ids[cand]]
        # the refinement stops early enough for the next round's flood and graph work (about this
        # round's) to end by the time cap, so a check overruns its cap by little
        eng.deadline = deadline - (time.perf_counter() - round_start)
        for ids in choice_ids:
            if eng.refine(ids, open_soft):
                break
        else:
            stopped = "finest level and sample spacing reached"
            break

    esc = g.bottleneck(np.ones(g.m, bool), b[:, NOMINAL_R], sd, far)
    if not math.isfinite(esc):
        esc = hi_esc if math.isfinite(hi_esc) else None
    cap = depth = None
    k_nom = _nominal_cage(g, kov, b, sd)
    if k_nom.any() and not (k_nom & far).any():
        cells = g.ids[k_nom]
        lv, ix = t.level[cells], t.index[cells]
        vol = np.prod(2 * sp.half_widths(lv), 1) * sp.rotation_measure(lv, ix)
        cap = float(np.sum(vol))
        depth = float(-np.max(b[k_nom, NOMINAL_S]))
    witness = None
    if escapes:
        path = g.path(k_under, sd, far)
        cells = g.ids[path]
        lv, ix = t.level[cells], t.index[cells]
        witness = sp.centres(lv, ix)
        if sp.k:
            witness = np.concatenate([witness, sp.lift(t, cells, q_rot)], 1)
    verdict = verdict_of(interference, caged, soft)
    undecided = []
    if verdict == "unknown":
        if interference is None:
            undecided.append("interference")
        if caged is None:
            undecided.append("caged")
        if soft is None and caged is not False:
            undecided.append("soft_deformation")
    return result(verdict, caged, soft, esc, cap, depth, esc_bounds, depth_bounds, undecided, witness)
