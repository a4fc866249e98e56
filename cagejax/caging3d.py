"""The certified caging-based-grasp check in 3D, for objects whose rotations do not matter (the sphere).

A sphere is invariant under every rotation (symmetry ``"all"``), so the set it occupies depends on its
centre only and its C-space is the translation space R³: the check runs on cells of a box of
translations, with rotation radius 0 and the identity rotation in the clearance kernel
(:mod:`cagejax.cspace.clearance3d`, evaluated on the sphere's skeleton: its centre with radius ``r``,
covering error 0). Other 3D shapes need rotation cells; :func:`check3d` refuses them.

Pipeline of :func:`check3d` (hand frame throughout; the certificate of the 2D sparse engine,
:mod:`cagejax.cspace.sparse`, whose cell tree and graph it uses):

1. ``q_obj ∈ Cfree`` by the bounds of the zero-size cell at the object's centre (exact up to the
   float32 rounding allowance for a sphere).
2. Root cells: the box of the parts' bounding box (rigid ∪ soft) grown by the circumradius ρ and a
   margin, ``resolution / 2^coarse_levels`` cells per axis, its outer layer *distant* (farther than ρ
   from every part: certainly free and outside the hand). Every root cell is evaluated.
3. ``K⁺`` (cells with ``upper >= 0`` for the rigid parts) joined by faces to the cells containing
   ``q_obj`` reaching no distant cell ⇒ certainly caged; ``K⁻`` (``lower > 0``) reaching one ⇒
   certainly escapes (the witness is that chain of cells). Soft condition on the rigid ∪ soft bounds:
   certain if every cell of ``K⁺`` has ``upper' < 0``, certainly false if a cell of ``K⁻`` has
   ``lower' > 0``.
4. Otherwise the boundary cells of ``K⁺`` (``lower <= 0 <= upper``, for a condition still open) are
   split into octants (first those the likelier answer needs, as in the 2D engine), twice in a row,
   and 3. is redone; until each condition is certain, or its certified interval is narrower than
   ``tolerance``, or the finest level / the caps are hit (``unknown``, naming the open condition).

Intervals and measures as in 2D: the escape clearance between the bottlenecks of the lower and the
upper field (caged iff negative), the deformation depth between ``-max_{K⁺} upper'`` and
``-max lower'`` over ``K⁻`` and the zero-size cell at ``q_obj`` (soft iff positive);
``capture_measure`` is the volume (m³) of the nominal ``ICS(q_obj)`` (translations only: a sphere has
no rotation to count).

**Poses.** ``Scene3D.pose`` = ``(x, y, z, qw, qx, qy, qz)``: the object's centre (m) and unit
quaternion (MuJoCo order) in the hand frame; ``hand_pose`` the same for the hand in the world. The
check works in the hand frame, so ``hand_pose`` changes nothing it computes; the sphere's quaternion
changes nothing either (``q`` and ``−q`` alike).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .cspace import clearance3d as _cl3
from .cspace.sparse import LOWER_R, LOWER_S, NOMINAL_R, NOMINAL_S, UPPER_R, UPPER_S, PlanarCells, SparseResult, \
    _Graph, _Tree, _local_focus
from .shapes3d.base import Shape3D

def _within(value, bounds):
    """``value`` clipped to the certified interval ``bounds = [lo, hi]`` (None ends are open)."""
    if value is None or bounds is None:
        return value
    lo, hi = bounds
    return float(min(max(value, -math.inf if lo is None else lo), math.inf if hi is None else hi))


SUPPORTED_SHAPES = ("sphere",)       # 3D shapes whose certified check exists: C-space = translations R³
IDENTITY = (1.0, 0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class GridSpec3D:
    """How finely to look in 3D. ``resolution``: target cells along x, y, z over the box around the
    hand; the root cells are ``resolution / 2^coarse_levels`` per axis, and a cell may be halved
    ``coarse_levels + max_refinements + extra_levels`` times along each axis. ``tolerance`` (m): a
    condition whose certified interval around its threshold is narrower stops being refined
    (``unknown``). ``max_cells``: evaluated cells; ``max_seconds``: wall time of the refinement
    (both caps give ``unknown`` with the reason)."""
    resolution: tuple[int, int, int] = (64, 64, 64)
    coarse_levels: int = 2
    max_refinements: int = 2
    extra_levels: int = 4
    tolerance: float = 1e-4
    max_cells: int = 1_000_000
    max_seconds: float = 60.0
    burst: int = 2


@dataclasses.dataclass(frozen=True)
class Scene3D:
    """One 3D hand configuration and object pose (module docstring, *Poses*): ``shape`` a 3D shape
    (a sphere: :data:`SUPPORTED_SHAPES`), ``hand`` a 3D hand (:mod:`cagejax.hands3d`), ``pose`` and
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
    """A 3D shape whose certified check does not exist yet (its rotations matter)."""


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
    verdict, conditions, measures in m, certified ``*_bounds``, ``undecided``, ``witness`` as centres
    ``[L, 3]``, m, hand frame) with ``capture_measure`` a volume (m³) and the requested ``resolution``."""
    resolution: list = dataclasses.field(default_factory=list)

    def to_json(self) -> dict:
        d = super().to_json()
        d["resolution"] = self.resolution
        d["capture_measure_unit"] = "m^3"
        return d


class _Cells:
    """The tree of translation cells, its face-adjacency edges and the kernel calls of one check."""

    def __init__(self, scene: Scene3D):
        spec = scene.grid
        self.spec = spec
        lower, width, shape, bbox = translation_box(scene.shape, scene.hand, spec)
        levels = spec.coarse_levels + spec.max_refinements + spec.extra_levels
        rho = float(scene.shape.circumradius())
        self.space = PlanarCells(tuple(lower), tuple(width), shape, (False,) * 3, (levels,) * 3, rho, 3)
        upper = lower + width * np.asarray(shape)
        self.geom = _cl3.geometry(scene.shape, scene.hand.rigid_parts(), scene.hand.soft_parts(), rho,
                                  translation_box=np.stack([lower, upper]), use_skeleton=True)
        self.tree = _Tree(self.space)
        self.bbox = bbox
        self.src = np.zeros(0, np.int64)
        self.dst = np.zeros(0, np.int64)
        self.cells = 0
        self.sdf = 0
        self.kernel_s = 0.0
        self.add(np.arange(self.tree.n))

    def add(self, ids: np.ndarray) -> None:
        """Bounds of new leaves ``ids``: distant ones from their distance to the parts' box alone, the
        others by the kernel (one call per level); then their face-adjacency edges."""
        t = self.tree
        lo, hi = self.space.translation_box(t.level[ids], t.index[ids])
        gap = np.maximum(np.maximum(self.bbox[0] - hi, lo - self.bbox[1]), 0.0)
        far = np.sqrt(np.sum(gap ** 2, 1)) - self.space.radius - self.geom.rounding - 1e-9
        dist = far > 0
        t.distant[ids] = dist
        t.bounds[ids[dist]] = np.stack([far[dist], np.full(dist.sum(), np.inf), np.full(dist.sum(), np.inf)] * 2, 1)
        rest = ids[~dist]
        t0 = time.perf_counter()
        lv = t.level[rest].astype(np.int64) @ (np.int64(64) ** np.arange(3))
        for code in np.unique(lv):
            sel = rest[lv == code]
            hw = self.space.half_widths(t.level[sel[:1]])[0]
            centres = self.space.centres(t.level[sel], t.index[sel])
            quat = np.broadcast_to(np.asarray(IDENTITY), (len(sel), 4))
            t.bounds[sel] = _cl3.evaluate(self.geom, centres, quat, cells=(hw, 0.0)).T
            self.sdf += len(sel) * _cl3.sdf_evaluations_per_config(self.geom)
        self.cells += len(rest)
        self.kernel_s += time.perf_counter() - t0
        t.evaluated[ids] = True
        s, d = t.neighbours(ids)
        t.queried[ids] = True
        keep = t.leaf(self.src) & t.leaf(self.dst)
        self.src = np.concatenate([self.src[keep], s])
        self.dst = np.concatenate([self.dst[keep], d])

    def refine(self, ids: np.ndarray, soft: bool, deadline: float) -> bool:
        """Split cells ``ids`` into octants (translation axes at least half the widest), evaluate the
        children, and split again those still boundary, ``burst`` passes. False if none could be split."""
        t = self.tree
        for k in range(self.spec.burst):
            if not len(ids):
                break
            n = len(ids)
            choice = self.space.split_choice(t.level[ids], np.zeros(n), np.ones(n, bool))[:, :3]
            act = choice.any(1)
            if not act.any():
                return k > 0
            ids, choice = ids[act], choice[act]
            room = max(self.spec.max_cells - self.cells, 0) >> 3
            if k > 0 and (room < len(ids) or time.perf_counter() > deadline):
                break
            ids, choice = ids[:max(room, 1)], choice[:max(room, 1)]
            new = t.split(ids, choice)
            self.add(new)
            b = t.bounds[new]
            open_ = (b[:, LOWER_R] <= 0) & (b[:, UPPER_R] >= 0)
            if soft:
                open_ |= (b[:, LOWER_S] <= 0) & (b[:, UPPER_S] >= 0)
            ids = new[open_ & ~t.distant[new]]
        return True


def check3d(scene: Scene3D) -> CageResult3D:
    """Certified caging-based-grasp check of a 3D scene whose object is a sphere (module docstring).
    Raises :class:`UnsupportedShape` for any other 3D shape."""
    from .caging import _and3, verdict_of
    if scene.shape.name not in SUPPORTED_SHAPES or scene.shape.symmetry() != "all":
        raise UnsupportedShape(f"certified 3D checks currently support the sphere only (its C-space is pure "
                               f"translation), not {scene.shape.name!r}")
    t_start = time.perf_counter()
    spec = scene.grid
    deadline = t_start + spec.max_seconds
    tol = spec.tolerance
    q = np.asarray(scene.pose[:3], np.float64)
    eng = _Cells(scene)
    timings = {"setup_s": time.perf_counter() - t_start}

    # 1. interference at q_obj: the zero-size cell (the sphere's skeleton is exact: one pass)
    b = _cl3.evaluate(eng.geom, q[None], np.asarray(IDENTITY)[None], cells=(np.zeros(3), 0.0))
    eng.cells += 1
    eng.sdf += _cl3.sdf_evaluations_per_config(eng.geom)
    lo_q, hi_q = float(b[LOWER_R, 0]), float(b[UPPER_R, 0])
    lo_soft_q = float(b[LOWER_S, 0])         # c'(q_obj) >= this: q_obj's own lower bound on max c'
    interference = True if hi_q < 0 else (False if lo_q > 0 else None)
    interference_bounds = [lo_q, hi_q]
    stopped = None
    rounds = 0

    def result(verdict, caged, soft, esc, cap, depth, esc_b, depth_b, undecided, witness=None):
        # a measure read off cell centres is reported within its certified interval
        esc, depth = _within(esc, esc_b), _within(depth, depth_b)
        timings["total_s"] = time.perf_counter() - t_start
        timings["clearance_s"] = eng.kernel_s
        t = eng.tree
        lv = t.level[:t.n][t.child[:t.n] < 0]
        stats = {"cells_evaluated": int(eng.cells), "sdf_evaluations": int(eng.sdf), "rounds": rounds,
                 "leaves": int(len(lv)), "max_level": [int(v) for v in lv.max(0)],
                 "level_cap": list(eng.space.max_level), "root_shape": list(eng.space.root_shape),
                 "finest_cell": [float(w) for w in eng.space.half_widths(lv.max(0)) * 2],
                 "tolerance": tol, "pose_space": "R3 (translations; the sphere's rotations leave it unchanged)"}
        if stopped:
            stats["stopped"] = stopped
        return CageResult3D(verdict, _and3(caged, soft), caged, soft, interference, esc, cap, depth,
                            interference_bounds, esc_b, depth_b, undecided, stats, dict(timings), witness,
                            resolution=list(spec.resolution))

    if interference is True:
        return result("interference", False, None, None, None, None, None, None, [])

    caged = soft = None
    t = eng.tree
    while True:
        rounds += 1
        n = t.n
        leaf = t.child[:n] < 0
        g = _Graph(n, eng.src, eng.dst, leaf)
        b = t.bounds[g.ids].astype(np.float64)
        far = t.distant[g.ids]
        sd = g.local[t.containing(q)]
        sd = sd[sd >= 0]
        kov = g.reached(b[:, UPPER_R] >= 0, sd)
        reach_over = bool((kov & far).any())
        k_under = g.reached(kov & (b[:, LOWER_R] > 0), sd)
        escapes = bool((k_under & far).any())
        if escapes:
            caged, soft = False, False       # distant cells are certainly free of every part
        elif not reach_over and interference is False:
            caged = True
        lo_esc = g.bottleneck(kov, b[:, LOWER_R], sd, far)
        if reach_over:
            hi_esc = g.bottleneck(kov, b[:, UPPER_R], sd, far)
        else:                                 # a closed K⁺ is left only through a cell next to it
            nxt = np.zeros(g.m, bool)
            nxt[g.b[kov[g.a]]] = True
            nxt[g.a[kov[g.b]]] = True
            hi_esc = float(np.max(b[nxt & ~kov, UPPER_R], initial=-np.inf))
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
        cand = inner & (rigid_boundary | (soft_boundary if open_soft else False))
        if reach_over:
            first, second = _local_focus(g, kov, b, sd, far)
            choice_ids = [g.ids[cand & first], g.ids[cand & (first | second)], g.ids[cand]]
        else:
            choice_ids = [g.ids[cand]]
        for ids in choice_ids:
            if eng.refine(ids, open_soft, deadline):
                break
        else:
            stopped = "finest level reached"
            break

    esc = g.bottleneck(np.ones(g.m, bool), b[:, NOMINAL_R], sd, far)
    if not math.isfinite(esc):
        esc = hi_esc if math.isfinite(hi_esc) else None
    cap = depth = None
    k_nom = g.reached(kov & (b[:, NOMINAL_R] >= 0), sd)
    if k_nom.any() and not (k_nom & far).any():
        cells = g.ids[k_nom]
        cap = float(np.sum(eng.space.volume(t.level[cells])))
        depth = float(-np.max(b[k_nom, NOMINAL_S]))
    witness = None
    if escapes:
        path = g.path(k_under, sd, far)
        cells = g.ids[path]
        witness = eng.space.centres(t.level[cells], t.index[cells])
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
