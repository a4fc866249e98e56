"""A sparse, lazily evaluated, anisotropically refined certified engine for the caging check.

The dense engine evaluates whole grids and halves every axis at once. This one keeps a tree of
*cells*: a cell is a level per axis (an integer tuple) and an integer index per axis; a cell is split
only along the axes that matter for it, and only cells the answer depends on are ever evaluated.

Pipeline of :func:`check_sparse` (one scene, hand frame, same certificate as the dense engine):

1. ``q_obj ∈ Cfree`` by a point certificate: the clearance bounds of the zero-size cell at ``q_obj``,
   with finer boundary samples until decided or the interval ``[lower, upper]`` is narrower than
   ``tolerance``.
2. A lazy flood from the cells containing ``q_obj`` over ``K⁺`` (cells not certainly blocked by the
   rigid parts, ``upper >= 0``, count as passable): the leaves next to the flood that were never
   evaluated are evaluated in one batch per round of the flood, then the flood goes on. The root
   cells themselves (the target grid coarsened ``coarse_levels`` times: few) are evaluated in one
   batch before the first flood, which otherwise reaches most of them one thin shell per round. *Distant*
   cells (their translation box farther than the object's circumradius ρ from the bounding box of
   every hand part) are certainly free and certainly outside the hand: they are not evaluated, and the
   flood stops there.
3. ``K⁺`` reaching no distant cell ⇒ certainly caged. The certainly free cells joined to ``q_obj``
   (``K⁻``) reaching one ⇒ certainly escapes (that chain of cells is the witness). The soft condition
   on the same cells: certain if every cell of ``K⁺`` is certainly blocked by rigid ∪ soft parts,
   certainly false if a cell of ``K⁻`` is certainly free of them.
4. Otherwise the boundary cells of ``K⁺`` are refined: each along the terms that dominate its
   uncertainty ``δ + h/2`` (the translation half-diagonal → split x and/or y; the rotation term
   ``2ρ·sin(α/2)`` → split θ; the sample spacing ``h/2`` → re-evaluate with finer boundary samples),
   and the flood is redone on the new leaves (evaluating only cells it reaches). While ``K⁺`` leaks
   out, the cells refined first are those the likelier answer needs (:func:`_local_focus`: a tube
   around the best candidate escape, or the cells of the cage and its mouths), all of ``K⁺``'s
   boundary only when those are exhausted; each chosen cell is refined ``burst`` times in a row
   (its children still boundary, and theirs) before the flood is redone. Repeat until each
   condition is certain, or its certified interval (below) is narrower than ``tolerance``, or the
   finest level / the caps are hit (then ``unknown``, saying which condition and why).

**Certified intervals** (m). Interference: the clearance at ``q_obj``. Escape: the bottleneck
(max over paths to the distant set of the least clearance along the path) of the lower-bound field
over ``K⁺`` bounds the true escape clearance from below (each cell path is a continuous path), the
bottleneck of the upper-bound field bounds it from above (a continuous path passes through a chain of
face-adjacent closed cells, each holding one of its points); caged iff it is negative. Deformation
depth ``-max c'`` over the component of ``q_obj``: between ``-max_{K⁺} upper'`` and
``-max_{K⁻} lower'``; the soft condition holds iff it is positive.

Everything that knows the pose space (how many axes, which are translations, which wrap, how far a
rotation moves a point) lives in :class:`PlanarCells`; the tree, the flood and the refinement only
use its interface, so another pose space can replace it.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, dijkstra, minimum_spanning_tree

from ..poses import rotation_factor
from . import clearance as _cl

LOWER_R, NOMINAL_R, UPPER_R, LOWER_S, NOMINAL_S, UPPER_S = range(6)   # rows of the bounds
SPACING_STEPS = 1   # halvings of the boundary sample spacing allowed beyond one per level of refinement
BURST = 1           # refinements of a chosen cell in a row before the flood is redone
PENETRATION_PASSES = 16  # passes of the search for the escape clearance of a closed cage
ROOT_BATCH_FRACTION = 8  # the root cells are evaluated in one batch if at most max_cells / this many


# --------------------------------------------------------------------------------------------------
# the pose space: axes, levels, motion bound


@dataclasses.dataclass(frozen=True)
class PlanarCells:
    """Cells of SE(2) restricted to a box: translations ``x, y`` (m) and, unless the object has
    continuous rotational symmetry, ``θ`` (rad) over one symmetry period, periodic.

    ``lower``: the box's lower corner ``[d]``; ``root_width``: the width of a root cell per axis;
    ``root_shape``: root cells per axis; ``max_level``: the finest level per axis (a cell at level
    ``l`` along an axis is ``root_width / 2^l`` wide there); ``radius``: ρ, the object's circumradius
    about its origin (m). Cell boxes are also expressed in integer *units* of the finest level
    (``2^max_level`` units per root cell), which the tree uses for exact face tests."""
    lower: tuple[float, ...]
    root_width: tuple[float, ...]
    root_shape: tuple[int, ...]
    periodic: tuple[bool, ...]
    max_level: tuple[int, ...]
    radius: float
    translation_axes: int = 2

    @classmethod
    def from_grid(cls, grid, radius: float, max_level: int) -> "PlanarCells":
        """Root cells = the cells of ``grid`` (a :class:`cagejax.cspace.grid.Grid`)."""
        return cls(tuple(float(v) for v in grid.lower), tuple(float(v) for v in grid.cell_size),
                   tuple(int(n) for n in grid.shape), tuple(bool(p) for p in grid.periodic),
                   (int(max_level),) * grid.ndim, float(radius), grid.translation_axes)

    @property
    def ndim(self) -> int:
        return len(self.root_shape)

    def units_per_root(self) -> np.ndarray:
        return np.array([1 << m for m in self.max_level], np.int64)

    def total_units(self) -> np.ndarray:
        return np.asarray(self.root_shape, np.int64) * self.units_per_root()

    def unit_size(self) -> np.ndarray:
        """Size of one unit per axis (m or rad)."""
        return np.asarray(self.root_width) / self.units_per_root()

    def cell_units(self, level: np.ndarray) -> np.ndarray:
        """Width of cells at ``level[..., d]`` in units."""
        return np.left_shift(1, np.asarray(self.max_level) - level).astype(np.int64)

    def half_widths(self, level: np.ndarray) -> np.ndarray:
        return 0.5 * np.asarray(self.root_width) / np.left_shift(1, np.asarray(level, np.int64))

    def centres(self, level: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Cell centres ``[N, d]`` (m, m, rad)."""
        hw = self.half_widths(level)
        return np.asarray(self.lower) + (2 * np.asarray(index, np.float64) + 1) * hw

    def motion_terms(self, level: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(translation, rotation)`` terms of the motion bound of cells at ``level[N, d]`` (m): the
        translation half-diagonal, and ``2ρ·sin(α/2)`` for a θ half-width α (the chord a point at
        radius ρ sweeps turning by α; ``2ρ`` once α reaches π). ``δ`` = their sum."""
        hw = self.half_widths(level)
        t = self.translation_axes
        trans = np.sqrt(np.sum(hw[..., :t] ** 2, -1))
        if self.ndim == t:
            return trans, np.zeros_like(trans)
        return trans, self.radius * rotation_factor(np.sum(hw[..., t:], -1))

    def volume(self, level: np.ndarray) -> np.ndarray:
        """Cell volumes (m² or m²·rad)."""
        return np.prod(2 * self.half_widths(level), -1)

    def translation_box(self, level, index) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners ``[N, t]`` of the cells' translation boxes (m)."""
        hw = self.half_widths(level)[..., :self.translation_axes]
        c = self.centres(level, index)[..., :self.translation_axes]
        return c - hw, c + hw

    def split_choice(self, level: np.ndarray, half_spacing: np.ndarray, spacing_capped: np.ndarray) -> np.ndarray:
        """Which terms to refine for cells at ``level[N, d]`` with boundary-sample term
        ``half_spacing[N]`` (= h/2, m): ``[N, d + 1]`` booleans, one per axis (split it) and last the
        sample spacing (halve it). A term is refined when it is at least half the largest refinable
        term; x and y are split as a pair, each only when its half-width is at least half the other's.
        Axes at ``max_level`` and spacings at their finest are not refinable; a row of False =
        nothing left to refine."""
        level = np.asarray(level)
        n, d = level.shape
        t = self.translation_axes
        trans, rot = self.motion_terms(level)
        can = level < np.asarray(self.max_level)
        can_t = np.all(can[:, :t], 1)
        terms = np.stack([np.where(can_t, trans, -np.inf),
                          np.where(np.all(can[:, t:], 1) if d > t else False, rot, -np.inf),
                          np.where(spacing_capped, -np.inf, half_spacing)], 1)
        top = np.max(terms, 1)
        pick = (terms >= 0.5 * top[:, None]) & np.isfinite(terms) & (top[:, None] > 0)
        out = np.zeros((n, d + 1), bool)
        hw = self.half_widths(level)[:, :t]
        wide = hw >= 0.5 * np.max(hw, 1, keepdims=True)
        out[:, :t] = pick[:, :1] & wide
        if d > t:
            out[:, t:d] = pick[:, 1:2]
        out[:, d] = pick[:, 2]
        return out


# --------------------------------------------------------------------------------------------------
# the tree of cells


def _restricted(order: np.ndarray, rows: np.ndarray, n: int) -> np.ndarray:
    """The argsort of ``x[rows]`` from an argsort ``order`` of ``x[:n]`` (``rows`` ascending)."""
    if len(rows) == n:
        return order
    pos = np.full(n, -1, np.int64)
    pos[rows] = np.arange(len(rows))
    p = pos[order]
    return p[p >= 0]


class _Tree:
    """Growable arrays of cells (host side). Root cells are ids ``0 … R-1`` in C order of the root
    grid; children of a split cell are contiguous ids. Leaves are cells without children."""

    def __init__(self, space: PlanarCells):
        self.space = space
        d = space.ndim
        roots = int(np.prod(space.root_shape))
        cap = max(1024, 2 * roots)
        self.n = roots
        self.level = np.zeros((cap, d), np.int16)
        self.index = np.zeros((cap, d), np.int64)
        self.index[:roots] = np.stack(np.unravel_index(np.arange(roots), space.root_shape), -1)
        self.lo = np.zeros((cap, d), np.int64)       # box in units of the finest level: [lo, hi)
        self.hi = np.zeros((cap, d), np.int64)
        self.lo[:roots] = self.index[:roots] * space.units_per_root()
        self.hi[:roots] = self.lo[:roots] + space.units_per_root()
        self.child = np.full(cap, -1, np.int64)
        self.parent = np.full(cap, -1, np.int64)     # -1 for the roots
        self.nchild = np.zeros(cap, np.int64)
        self.bounds = np.full((cap, 6), np.nan, np.float32)
        self.step = np.zeros(cap, np.int16)          # sample-spacing step of the cell: h = h0 / 2^step
        self.evaluated = np.zeros(cap, bool)
        self.distant = np.zeros(cap, bool)
        self.queried = np.zeros(cap, bool)           # face neighbours listed in the edge set
        # the integer key of a cell (level, index) (find_keys): per axis its heap code
        # R·(2^level − 1) + index (R root cells along the axis; the levels' ranges of codes are disjoint,
        # all below 2·total units), the axes' codes packed by bit shifts exactly when they fit in 63 bits;
        # else mixed by odd 64-bit multipliers into one hash (find then checks the cell it finds: a
        # collision only costs a tree search)
        self._roots_per_axis = np.asarray(space.root_shape, np.int64)
        widths = [int(2 * space.total_units()[a] - 1).bit_length() for a in range(d)]
        self._exact = sum(widths) <= 63
        self._shift = np.cumsum([0] + widths[:-1]).astype(np.int64)
        if not self._exact:
            self._mix = (np.random.default_rng(0x5EED).integers(1, 2 ** 62, d, dtype=np.int64) * 2 + 1).astype(np.uint64)
        self.key = np.zeros(cap, np.int64)          # each cell's key, made with the cell
        self.key[:roots] = self._key(self.level[:roots], self.index[:roots])
        self._keys_n, self._keys, self._key_ids = 0, np.zeros(0, np.int64), np.zeros(0, np.int64)

    def _grow(self, need: int) -> None:
        cap = len(self.child)
        if need <= cap:
            return
        new = max(need, 2 * cap)
        for name, fill in (("level", 0), ("index", 0), ("lo", 0), ("hi", 0), ("child", -1), ("parent", -1), ("nchild", 0), ("bounds", np.nan),
                           ("step", 0), ("evaluated", False), ("distant", False), ("queried", False), ("key", 0)):
            a = getattr(self, name)
            b = np.full((new,) + a.shape[1:], fill, a.dtype)
            b[:cap] = a
            setattr(self, name, b)

    def leaf(self, ids) -> np.ndarray:
        return self.child[ids] < 0

    def box_units(self, ids) -> tuple[np.ndarray, np.ndarray]:
        return self.lo[ids], self.hi[ids]

    def split(self, ids: np.ndarray, axes: np.ndarray) -> np.ndarray:
        """Split cells ``ids`` along ``axes[N, d]`` (booleans, at least one per row); returns the new
        leaves. Children inherit the parent's sample-spacing step."""
        out = []
        d = self.space.ndim
        codes = axes.astype(np.int64) @ (1 << np.arange(d))
        for code in np.unique(codes):
            sel = ids[codes == code]
            mask = np.array([(code >> a) & 1 for a in range(d)], np.int64)
            k = 1 << int(mask.sum())
            offs = np.zeros((k, d), np.int64)
            split_axes = np.nonzero(mask)[0]
            for j in range(k):
                for b, a in enumerate(split_axes):
                    offs[j, a] = (j >> b) & 1
            m = len(sel)
            start = self.n
            self._grow(start + m * k)
            new = start + np.arange(m * k)
            par = np.repeat(sel, k)
            self.level[new] = self.level[par] + mask
            self.index[new] = (self.index[par] << mask) + np.tile(offs, (m, 1))
            self.step[new] = self.step[par]
            w = self.space.cell_units(self.level[new])
            self.lo[new] = self.index[new] * w
            self.hi[new] = self.lo[new] + w
            self.key[new] = self._key(self.level[new], self.index[new])
            self.child[sel] = start + np.arange(m) * k
            self.parent[new] = par
            self.nchild[sel] = k
            self.n += m * k
            out.append(new)
        return np.concatenate(out) if out else np.zeros(0, np.int64)

    def overlapping(self, qlo: np.ndarray, qhi: np.ndarray, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leaves overlapping query boxes ``[qlo, qhi)`` (units, ``[Q, d]``, float or int), each lying
        within the root cell ``root[Q]``: pairs ``(query, leaf)``. Each step of the descent visits only
        the children that overlap (per split axis the lower half, the upper half or both), so the work
        follows the number of overlaps, not the ``2^d`` children per level. Shared by every pose space
        laid out on this tree (the 3D engine's too)."""
        q = np.arange(len(root))
        node = np.asarray(root, np.int64)
        found_q, found_c = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        while len(q):
            c0 = self.child[node]
            isleaf = c0 < 0
            if isleaf.any():
                found_q.append(q[isleaf])
                found_c.append(node[isleaf])
                inner = ~isleaf
                q, node, c0 = q[inner], node[inner], c0[inner]
                if not len(q):
                    break
            split = self.level[c0] > self.level[node]                    # [Q, d]: the split axes
            bitpos = np.cumsum(split, 1) - split                         # their bits in the child code
            mid = (self.lo[node] + self.hi[node]) // 2
            low, up = qlo[q] < mid, qhi[q] > mid                         # the query reaches the lower/upper half
            code = np.sum((split & ~low).astype(np.int64) << bitpos, 1)  # the upper half alone
            both = split & low & up
            nboth = both.sum(1)
            if nboth.any():
                # a row reaching both halves along k axes becomes 2^k rows, adjacent, copy j taking the
                # upper half along its i-th such axis (ascending) where bit k-1-i of j is set
                rep = np.int64(1) << nboth
                row = np.repeat(np.arange(len(q)), rep)
                j = np.arange(len(row)) - np.repeat(np.cumsum(rep) - rep, rep)
                later = (nboth[:, None] - np.cumsum(both, 1))[row]        # both-axes above each axis
                take = both[row] & ((j[:, None] >> later) & 1).astype(bool)
                code = code[row] + np.sum(take.astype(np.int64) << bitpos[row], 1)
                q, c0 = q[row], c0[row]
            node = c0 + code
        return np.concatenate(found_q), np.concatenate(found_c)


    def _key(self, level, index) -> np.ndarray:
        code = (self._roots_per_axis << np.asarray(level, np.int64)) - self._roots_per_axis + np.asarray(index, np.int64)
        if self._exact:
            return np.sum(code << self._shift, -1)
        with np.errstate(over="ignore"):
            return np.sum(code.astype(np.uint64) * self._mix, -1, dtype=np.uint64).view(np.int64)

    def find(self, level, index) -> np.ndarray:
        """Ids of the cells ``(level[N, d], index[N, d])`` (-1 where the tree has none); each index must lie
        in its level's range ``[0, R·2^level)`` along its axis (the key's heap codes assume it)."""
        found = self.find_keys(self._key(level, index))
        if not self._exact:                  # hashed keys: keep only true matches
            ok = found >= 0
            ok[ok] = np.all((self.level[found[ok]] == level[ok]) & (self.index[found[ok]] == index[ok]), 1)
            found = np.where(ok, found, -1)
        return found

    def find_keys(self, keys: np.ndarray, order: np.ndarray | None = None) -> np.ndarray:
        """Ids of the cells with keys ``keys`` (:meth:`_key`; -1 where the tree has no such cell; with
        hashed keys, :meth:`find` checks the match). The sorted keys of all cells are kept and merged
        with those of the cells made since the last call (cells are never removed). ``order``: an
        argsort of ``keys`` if the caller has one (sorted needles make ``searchsorted`` 4-5x faster on
        large trees; any permutation gives the same result)."""
        if self._keys_n < self.n:
            new = np.arange(self._keys_n, self.n)
            k = self.key[new]
            o = np.argsort(k)
            at = np.searchsorted(self._keys, k[o])
            self._keys = np.insert(self._keys, at, k[o])
            self._key_ids = np.insert(self._key_ids, at, new[o])
            self._keys_n = self.n
        if order is None:
            order = np.argsort(keys)
        at = np.empty(len(keys), np.int64)
        at[order] = np.searchsorted(self._keys, keys[order])
        np.minimum(at, max(len(self._keys) - 1, 0), out=at)
        return np.where(self._keys[at] == keys, self._key_ids[at], -1)

    def key_order(self, ids: np.ndarray) -> np.ndarray:
        """An argsort of the keys of cells ``ids``: with exact keys, the cells of the same levels next
        to them along one axis have keys in the same order (each key moved by the same amount), so
        :meth:`across` passes it on to :meth:`find_keys` instead of sorting each facet's needles."""
        return np.argsort(self.key[ids])

    def find_beside(self, ids: np.ndarray, axis: int, j: np.ndarray, order: np.ndarray | None = None) -> np.ndarray:
        """Ids of the cells of the same levels as cells ``ids`` with index ``j`` on ``axis`` instead of
        theirs, the others unchanged (-1 where the tree has none; ``j`` within the level's range). With
        exact keys each is the cell's own key moved by ``(j - index) << shift``: the heap code of the
        axis moves with its index."""
        if self._exact:
            keys = self.key[ids] + ((np.asarray(j, np.int64) - self.index[ids, axis]) << self._shift[axis])
            return self.find_keys(keys, order)
        index = self.index[ids].copy()
        index[:, axis] = j
        return self.find(self.level[ids], index)

    def across(self, ids: np.ndarray, box, roots, beside: tuple | None = None,
               order: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pairs ``(cell, leaf)``: the leaves overlapping the one-unit probe boxes just beyond a facet of
        each cell of ``ids``; ``box(sel)`` makes the boxes ``(qlo, qhi)`` of the cells ``ids[sel]`` and
        ``roots(qlo)`` the root cells holding them. With ``beside = (axis, j)`` the cell of the same
        levels across the facet (index ``j`` on ``axis``, :meth:`find_beside`; ``order`` an argsort of
        the cells' keys, :meth:`key_order`) is looked up first: when the tree has it and it is a leaf,
        it is the only leaf there and no box is made; when it is split, the search starts from it;
        else from the smallest ancestor of the cell that holds the probe (:meth:`_holding`)."""
        src, dst = [], []
        sel = np.arange(len(ids))
        if beside is not None:
            same = self.find_beside(ids, *beside, order)
            direct = same >= 0
            direct[direct] = self.child[same[direct]] < 0
            src.append(ids[direct])
            dst.append(same[direct])
            sel = np.flatnonzero(~direct)
        if len(sel):
            qlo, qhi = box(sel)
            if beside is None:
                start = roots(qlo)
            else:
                start = same[sel]
                none = np.flatnonzero(start < 0)
                start[none] = self._holding(ids[sel[none]], qlo[none], qhi[none], roots(qlo[none]))
            qi, leaf = self.overlapping(qlo, qhi, start)
            src.append(ids[sel][qi])
            dst.append(leaf)
        return (np.concatenate(src), np.concatenate(dst)) if src else (np.zeros(0, np.int64),) * 2

    def across_facet(self, ids: np.ndarray, rows: np.ndarray, a: int, s: int, j: np.ndarray, lo: np.ndarray,
                     hi: np.ndarray, roots, order: np.ndarray, period: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`across` the facet at side ``s`` (±1) of axis ``a`` of the cells ``ids[rows]`` (``rows``
        ascending), whose cell of the same levels there has index ``j`` on ``a``: ``lo``, ``hi`` are the
        boxes of all of ``ids`` and ``order`` the argsort of their keys (:meth:`key_order`); ``period``:
        the axis's length in units where it wraps. The probe boxes are made only for the cells the key
        lookup leaves open."""
        def box(sel):
            r = rows[sel]
            qlo, qhi = lo[r].copy(), hi[r].copy()
            qlo[:, a] = hi[r, a] if s > 0 else lo[r, a] - 1
            if period is not None:
                qlo[:, a] %= period
            qhi[:, a] = qlo[:, a] + 1
            return qlo, qhi
        return self.across(ids[rows], box, roots, (a, j), _restricted(order, rows, len(ids)))

    def _holding(self, ids: np.ndarray, qlo: np.ndarray, qhi: np.ndarray, root: np.ndarray) -> np.ndarray:
        """For each cell of ``ids``, its smallest ancestor whose box holds the probe box ``[qlo, qhi)``, or
        ``root`` (the root cell holding the probe) where no ancestor does (the probe lies in another root).
        Every leaf the probe overlaps descends from a cell holding it, so a search may start there: a
        probe just beyond a facet mostly lies in the cell's parent or grandparent, a few levels down
        instead of the whole depth of the tree."""
        node = self.parent[ids]
        out = np.asarray(root, np.int64).copy()
        todo = np.flatnonzero(node >= 0)
        while len(todo):
            nd = node[todo]
            held = np.all((self.lo[nd] <= qlo[todo]) & (qhi[todo] <= self.hi[nd]), 1)
            out[todo[held]] = nd[held]
            todo = todo[~held]
            node[todo] = self.parent[node[todo]]
            todo = todo[node[todo] >= 0]
        return out

    def neighbours(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Face-adjacency pairs ``(cell, leaf)``: every leaf sharing a face (a positive-measure piece of
        one) with each cell of ``ids`` (periodic axes wrap; none beyond the box's other faces), found
        across each face by :meth:`across` from the cell of the same levels next to it."""
        sp = self.space
        ids = np.asarray(ids, np.int64)
        total = sp.total_units()
        per_root = sp.units_per_root()
        level = self.level[ids].astype(np.int64)
        index = self.index[ids]
        lo, hi = self.box_units(ids)
        order = self.key_order(ids)

        def roots(qlo):
            return np.ravel_multi_index(tuple((qlo // per_root).T), sp.root_shape)

        src, dst = [], []
        for a in range(sp.ndim):
            count = np.int64(sp.root_shape[a]) << level[:, a]       # cells along axis a at each cell's level
            for s in (-1, 1):
                j = index[:, a] + s
                if sp.periodic[a]:
                    j = j % count
                    rows = np.arange(len(ids))
                else:
                    rows = np.flatnonzero((j >= 0) & (j < count))
                    j = j[rows]
                if not len(rows):
                    continue
                pair = self.across_facet(ids, rows, a, s, j, lo, hi, roots, order,
                                         total[a] if sp.periodic[a] else None)
                src.append(pair[0])
                dst.append(pair[1])
        return (np.concatenate(src), np.concatenate(dst)) if src else (np.zeros(0, np.int64),) * 2

    def containing(self, point: np.ndarray) -> np.ndarray:
        """Leaves whose closed box contains ``point[d]`` (1 to ``2^d`` of them)."""
        sp = self.space
        total = sp.total_units().astype(np.float64)
        u = (np.asarray(point, np.float64) - np.asarray(sp.lower)) / sp.unit_size()
        eps = 1e-6
        corners = np.stack(np.meshgrid(*[[-eps, eps]] * sp.ndim, indexing="ij"), -1).reshape(-1, sp.ndim)
        p = u[None] + corners
        for a in range(sp.ndim):
            if sp.periodic[a]:
                p[:, a] = np.mod(p[:, a], total[a])
            else:
                p[:, a] = np.clip(p[:, a], 0.5 * eps, total[a] - 0.5 * eps)
        root = np.ravel_multi_index(tuple(np.floor(p / sp.units_per_root()).astype(np.int64).T), sp.root_shape)
        _, leaf = self.overlapping(p, p + 1e-9, root)
        return np.unique(leaf)


# --------------------------------------------------------------------------------------------------
# graph helpers


def _weak(g) -> tuple[int, np.ndarray]:
    """Connected components of the undirected graph whose edges ``g`` (a sparse matrix) holds in either
    direction, once or twice: the weak components of ``g`` read as directed (the same components as an
    undirected search, without the symmetrised copy that one makes first)."""
    return connected_components(g, directed=True, connection="weak")


def _components(n: int, src: np.ndarray, dst: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Component labels (``[n]``, -1 outside ``nodes``) of the graph on the boolean mask ``nodes``
    with undirected edges ``src``–``dst`` (edges leaving ``nodes`` dropped)."""
    keep = nodes[src] & nodes[dst]
    idx = np.flatnonzero(nodes)
    local = np.full(n, -1, np.int64)
    local[idx] = np.arange(len(idx))
    a, b = local[src[keep]], local[dst[keep]]
    g = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(len(idx), len(idx))).tocsr()
    _, lab = _weak(g)
    out = np.full(n, -1, np.int64)
    out[idx] = lab
    return out


def _reached(n, src, dst, nodes, seeds) -> np.ndarray:
    """Mask of the nodes joined to a seed (itself in ``nodes``) through ``nodes``."""
    seeds = seeds[nodes[seeds]]
    out = np.zeros(n, bool)
    if not len(seeds):
        return out
    lab = _components(n, src, dst, nodes)
    return np.isin(lab, lab[seeds]) & (lab >= 0)


WIDEST_DIRECT = 20_000   # edges: below this many, :func:`_widest` takes the spanning tree at once


def _widest(value, a, b, is_seed, is_goal) -> float:
    """Max over paths from a seed to a goal of the least ``value`` (finite or +inf) of the nodes on
    the path, -inf if none, on the undirected graph of edges ``a``–``b`` (node masks ``is_seed``,
    ``is_goal``). Exact. While the graph is large, its finite values are halved at their median τ:
    if a component of the nodes with values >= τ holds a seed and a goal, the answer is >= τ and lies
    in those components (the rest is dropped); else it is < τ, a path's nodes >= τ do not limit it,
    and each component of them becomes one node of value +inf. Then a maximum spanning tree of the
    graph weighted by ``min(value)`` of each edge's ends, with a source joined to the seeds and a sink
    joined to the goals, holds a widest path; its value is the least node value on the tree path."""
    while len(a) > WIDEST_DIRECT:
        fin = np.isfinite(value)
        nf = int(fin.sum())
        if nf < 2:
            break
        tau = np.partition(value[fin], nf // 2)[nf // 2]
        up = value >= tau
        e = up[a] & up[b]
        k = len(value)
        ncomp, lab = _weak(coo_matrix((np.ones(int(e.sum()), np.int32), (a[e], b[e])), shape=(k, k)).tocsr())
        has_seed = np.zeros(ncomp, bool)
        has_seed[lab[is_seed & up]] = True
        has_goal = np.zeros(ncomp, bool)
        has_goal[lab[is_goal & up]] = True
        joined = has_seed & has_goal
        if joined.any():                 # answer >= tau: keep the components joining a seed to a goal
            node = joined[lab] & up
            if node.all():
                break                    # nothing to drop: no progress
            new = np.cumsum(node) - 1
            e &= node[a] & node[b]
            a, b = new[a[e]], new[b[e]]
            value, is_seed, is_goal = value[node], is_seed[node], is_goal[node]
        else:                            # answer < tau: each component of the nodes >= tau is one node
            present = np.zeros(ncomp, bool)
            present[lab[up]] = True
            c = int(present.sum())
            down = np.flatnonzero(~up)
            new = np.empty(k, np.int64)
            new[up] = (np.cumsum(present) - 1)[lab[up]]
            new[down] = c + np.arange(len(down))
            a, b = new[a], new[b]
            keep = a != b
            a, b = a[keep], b[keep]
            value = np.concatenate([np.full(c, np.inf), value[down]])
            s2 = np.zeros(c + len(down), bool)
            g2 = np.zeros(c + len(down), bool)
            s2[new[is_seed]] = True
            g2[new[is_goal]] = True
            is_seed, is_goal = s2, g2
    m = len(value)
    seeds, goals = np.flatnonzero(is_seed), np.flatnonzero(is_goal)
    if not len(seeds) or not len(goals):
        return -math.inf
    # each edge once (contracted graphs repeat some): its weight follows from its ends' values
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    one = coo_matrix((np.ones(len(lo), np.int32), (lo, hi)), shape=(m, m)).tocsr()
    one.sum_duplicates()
    a = np.repeat(np.arange(m), np.diff(one.indptr))
    b = one.indices.astype(np.int64)
    fin = value[np.isfinite(value)]
    top = float(fin.max()) + 1.0 if len(fin) else 1.0
    v = np.minimum(value, top)
    src_node, sink = m, m + 1
    rows = np.concatenate([a, np.full(len(seeds), src_node), np.full(len(goals), sink)])
    cols = np.concatenate([b, seeds, goals])
    w = np.concatenate([np.minimum(v[a], v[b]), v[seeds], v[goals]])
    cost = (top - w) + 1.0                  # > 0, decreasing in w: least cost = widest tree
    tree = minimum_spanning_tree(coo_matrix((cost, (rows, cols)), shape=(m + 2, m + 2)).tocsr())
    _, pred = breadth_first_order(tree, src_node, directed=False, return_predecessors=True)
    if pred[sink] < 0:
        return -math.inf
    nodes = []
    cur = int(pred[sink])
    while cur != src_node:
        nodes.append(cur)
        cur = int(pred[cur])
    return float(np.min(value[np.array(nodes)]))


class _Graph:
    """The face-adjacency graph on the cells of a mask (local indices ``0 … m-1``, each edge once):
    connectivity, bottlenecks, hop distances and shortest paths, all through ``scipy.sparse.csgraph``."""

    def __init__(self, n: int, src: np.ndarray, dst: np.ndarray, nodes: np.ndarray):
        self.ids = np.flatnonzero(nodes)
        self.m = len(self.ids)
        local = np.full(n, -1, np.int64)
        local[self.ids] = np.arange(self.m)
        keep = nodes[src] & nodes[dst]
        a, b = local[src[keep]], local[dst[keep]]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        one = lo != hi
        upper = coo_matrix((np.ones(int(one.sum()), np.int8), (lo[one], hi[one])), shape=(self.m, self.m)).tocsr()
        upper.sum_duplicates()                  # each edge once (C-speed, no hashing of keys)
        self.a = np.repeat(np.arange(self.m), np.diff(upper.indptr))
        self.b = upper.indices.astype(np.int64)
        self.local = local

    def _csr(self, mask):
        """The upper-triangular adjacency matrix of the edges inside ``mask``, built as CSR directly:
        ``a`` is sorted and ``b`` sorted within each ``a`` (from the canonical matrix of ``__init__``),
        so no COO conversion nor index sort is needed."""
        keep = mask[self.a] & mask[self.b]
        a, b = self.a[keep], self.b[keep]
        indptr = np.zeros(self.m + 1, np.int32 if self.m < 2 ** 31 - 1 else np.int64)
        np.cumsum(np.bincount(a, minlength=self.m), out=indptr[1:])
        g = csr_matrix((np.ones(len(b), np.int8), b.astype(indptr.dtype), indptr), shape=(self.m, self.m))
        g.has_sorted_indices = True
        g.has_canonical_format = True
        return g

    def reached(self, mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
        """Local mask of the cells of ``mask`` joined to a seed (local ids) inside ``mask``."""
        seeds = seeds[mask[seeds]]
        out = np.zeros(self.m, bool)
        if not len(seeds):
            return out
        _, lab = _weak(self._csr(mask))
        return np.isin(lab, lab[seeds]) & mask

    def bottleneck(self, mask, value, seeds, goals) -> float:
        """Max over paths inside ``mask`` from a seed to a goal of the least ``value`` on the path
        (-inf if none). Exact: :func:`_widest` on the cells of ``mask``."""
        mask = mask & ~np.isnan(value) & (value > -np.inf)
        seeds = seeds[mask[seeds]]
        goals = goals & mask
        if not len(seeds) or not goals.any():
            return -math.inf
        idx = np.flatnonzero(mask)
        local = np.full(self.m, -1, np.int64)
        local[idx] = np.arange(len(idx))
        keep = mask[self.a] & mask[self.b]
        is_seed = np.zeros(len(idx), bool)
        is_seed[local[seeds]] = True
        return _widest(np.asarray(value, np.float64)[idx], local[self.a[keep]], local[self.b[keep]], is_seed, goals[idx])

    def _symmetric(self, mask):
        """The adjacency matrix of the edges inside ``mask``, both directions, unit weights (float): a
        search reads it as a directed graph and makes no transposed copy first."""
        up = self._csr(mask).astype(np.float64)
        return (up + up.T).tocsr()              # a merge of sorted rows, no sort

    def hops(self, mask, seeds) -> np.ndarray:
        """Hop distance inside ``mask`` from the nearest seed (inf where not reached)."""
        seeds = seeds[mask[seeds]]
        if not len(seeds):
            return np.full(self.m, np.inf)
        return dijkstra(self._symmetric(mask), directed=True, indices=seeds, min_only=True)

    def path(self, mask, seeds, goals) -> np.ndarray | None:
        """A fewest-hop path inside ``mask`` from a seed to a goal: local ids, seed first; None if none."""
        found = self.paths(mask, seeds, goals, 1)
        return found[0] if found else None

    def paths(self, mask, seeds, goals, count: int) -> list:
        """Up to ``count`` fewest-hop paths inside ``mask`` from a seed to a goal (local ids, seed first),
        each avoiding the inner cells of those before it. One matrix (:meth:`_symmetric`) serves them
        all: a used cell's edges get infinite weight instead of a new matrix per path."""
        out = []
        if count <= 0:
            return out
        g = self._symmetric(mask)
        row = None                              # the row of each stored edge, once a second path is wanted
        room = mask.copy()
        while len(out) < count:
            start = seeds[room[seeds]]
            if not len(start):
                break
            dist, pred, _ = dijkstra(g, directed=True, indices=start, min_only=True, return_predecessors=True)
            ends = np.flatnonzero(goals & np.isfinite(dist))
            if not len(ends):
                break
            cur = int(ends[np.argmin(dist[ends])])
            path = [cur]
            while pred[cur] >= 0:
                cur = int(pred[cur])
                path.append(cur)
            out.append(np.array(path[::-1], np.int64))
            if len(out) == count:
                break
            if row is None:
                row = np.repeat(np.arange(self.m), np.diff(g.indptr))
            used = np.zeros(self.m, bool)
            used[out[-1][1:-1]] = True
            room &= ~used
            g.data[used[row] | used[g.indices]] = np.inf
        return out


# --------------------------------------------------------------------------------------------------
# the engine


@dataclasses.dataclass(frozen=True)
class SparseResult:
    """The certified answer of the sparse engine (for one scene). Lengths in m; ``capture_measure`` in
    the unit of the pose space (2D: m²·rad over a full turn of θ). ``*_bounds``: certified ``[lo, hi]``
    of the quantity deciding each condition (±inf, None in JSON, where unbounded on that side):
    interference — the clearance at ``q_obj`` (interferes iff negative); escape — the escape clearance
    (caged iff negative); deformation — the deformation depth ``-max c'`` over the component of
    ``q_obj`` (soft condition iff positive). ``undecided``: the conditions left open (each within
    ``grid.tolerance`` of its threshold, or stopped by a cap: ``stats['stopped']`` says which).
    ``escape_clearance``: the nominal bottleneck over the evaluated cells; when no evaluated path
    leaves a certain cage, the certified upper bound instead (an escape needs at least that much
    penetration). ``witness``: for a certain escape, the centres ``[L, d]`` of a chain of
    face-adjacent, certainly free cells from ``q_obj`` to a distant cell (hand frame)."""
    verdict: str
    grasp: bool | None
    caged: bool | None
    soft_deformation: bool | None
    interference: bool | None
    escape_clearance: float | None
    capture_measure: float | None
    deformation_depth: float | None
    interference_clearance_bounds: list | None
    escape_clearance_bounds: list | None
    deformation_depth_bounds: list | None
    undecided: list
    stats: dict
    timings: dict
    witness: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)

    def to_json(self) -> dict:
        fin = lambda v: None if v is None or not math.isfinite(v) else float(v)  # noqa: E731
        d = {k: getattr(self, k) for k in ("verdict", "grasp", "caged", "soft_deformation", "interference",
                                           "escape_clearance", "capture_measure", "deformation_depth",
                                           "undecided", "timings")}
        for k in ("interference_clearance_bounds", "escape_clearance_bounds", "deformation_depth_bounds"):
            v = getattr(self, k)
            d[k] = None if v is None else [fin(x) for x in v]
        d.update(self.stats)
        return d


@dataclasses.dataclass
class Outcome:
    """What :func:`run` leaves for the caller besides the answer: the tree and the final masks over
    its cell ids (``over`` = ``K⁺``, ``under`` = ``K⁻``, ``nominal`` = the nominal ``ICS(q_obj)``), to
    rasterize (:func:`rasterize`) and to derive pose tolerances from."""
    result: SparseResult
    tree: "_Tree"
    masks: dict


class _EdgesAndRefinement:
    """What the 2D and 3D engines share around their tree: the face-adjacency edge set of the leaves
    (``src``–``dst`` pairs of cell ids; each leaf lists its neighbours once, by the engine's
    ``_neighbours``, and again after a neighbour splits, its old edges then replaced; the edges of split
    cells pruned) and the evaluation of the cells a refinement pass made. The engine supplies ``tree``,
    ``_neighbours(ids)``, ``_mark_distant(ids)`` and ``evaluate(ids)``."""

    def _init_edges(self) -> None:
        self.src = np.zeros(0, np.int64)
        self.dst = np.zeros(0, np.int64)
        self._pruned_at = -1                 # tree size at the last prune_edges

    def add_edges(self, ids: np.ndarray) -> None:
        ids = ids[~self.tree.queried[ids]]
        if not len(ids):
            return
        s, d = self._neighbours(ids)
        self.tree.queried[ids] = True
        again = np.zeros(self.tree.n, bool)        # cells listed before: their old edges are replaced
        again[ids] = True
        keep = ~again[self.src]
        self.src = np.concatenate([self.src[keep], s])
        self.dst = np.concatenate([self.dst[keep], d])

    def prune_edges(self) -> None:
        """Drop the edges of cells split since the last call (only a split makes a leaf a parent, and
        every split adds cells: nothing to do while the tree has not grown)."""
        t = self.tree
        if self._pruned_at == t.n:
            return
        keep = t.leaf(self.src) & t.leaf(self.dst)
        self.src, self.dst = self.src[keep], self.dst[keep]
        self._pruned_at = t.n

    def _evaluate_refined(self, new: np.ndarray, redo: np.ndarray, soft: bool) -> np.ndarray:
        """Evaluate the children ``new`` of split cells and the cells ``redo`` whose sample spacing was
        halved; the ids of those still on the boundary of the rigid condition (or, with ``soft``, of the
        soft one)."""
        t = self.tree
        t.evaluated[redo] = False
        self._mark_distant(new)
        touched = np.concatenate([new[~t.distant[new]], redo])
        self.evaluate(touched)
        b = t.bounds[touched]
        open_ = (b[:, LOWER_R] <= 0) & (b[:, UPPER_R] >= 0)
        if soft:
            open_ |= (b[:, LOWER_S] <= 0) & (b[:, UPPER_S] >= 0)
        return touched[open_]


class _Engine(_EdgesAndRefinement):
    """State of one sparse check: the tree, the edge set, the per-step geometries. ``prep``: the
    prepared geometry of one or more hands (:func:`cagejax.caging.prepare_many`), ``hand``: which of
    them this check is of; ``spec``: the scene's :class:`cagejax.caging.GridSpec` (root cells, level
    cap, caps and tolerance)."""

    def __init__(self, prep, hand: int, spec):
        from ..caging import _samples            # late: caging imports this package
        self._samples = _samples
        self.spec = spec
        self.hand = int(hand)
        self.spacing_steps = max(int(spec.max_refinements), 0) + SPACING_STEPS
        self.geom0 = prep.geom
        root = prep.target.coarsened(spec.coarse_levels)
        cap = spec.coarse_levels + max(spec.max_refinements, 0)
        self.space = PlanarCells.from_grid(root, prep.geom.radius, cap)
        self.tree = _Tree(self.space)
        q = np.asarray(prep.q, np.float64)
        self.q = q[self.hand] if q.ndim == 2 else q
        self.period = prep.period
        self.geoms = {0: prep.geom}
        self._init_edges()
        self.cells = 0
        self.sdf = 0
        self.deadline = math.inf          # wall-clock time (perf_counter) after which refinement stops
        self.kernel_s = 0.0
        self.far_box = np.asarray(prep.geom.bbox_all[self.hand], np.float64)
        self.far_margin = float(getattr(prep.geom, "rounding", 1e-7)) + 1e-9
        self._mark_distant(np.arange(self.tree.n))

    def geom(self, step: int):
        if step not in self.geoms:
            g0 = self.geom0
            h = g0.spacing / (1 << step)
            self.geoms[step] = dataclasses.replace(g0, spacing=h, samples=self._samples(g0.shape, h))
        return self.geoms[step]

    def _mark_distant(self, ids) -> None:
        """Cells whose translation box is farther than ρ from every part's bounding box: certainly free
        of every part (and outside the hand); bounds from that distance alone."""
        t = self.tree
        lo, hi = self.space.translation_box(t.level[ids], t.index[ids])
        gap = np.maximum(np.maximum(self.far_box[0] - hi, lo - self.far_box[1]), 0.0)
        far = np.sqrt(np.sum(gap ** 2, 1)) - self.space.radius - self.far_margin
        d = far > 0
        t.distant[ids] = d
        sel = ids[d]
        t.bounds[sel] = np.stack([far[d], np.full(d.sum(), np.inf), np.full(d.sum(), np.inf)] * 2, 1)
        t.evaluated[sel] = True

    def evaluate(self, ids: np.ndarray) -> None:
        """Certified bounds of cells ``ids`` (not distant) at their own level and sample spacing, one
        kernel call per (level, spacing) group; each call pads to the kernel's fixed chunk sizes."""
        if not len(ids):
            return
        t = self.tree
        t0 = time.perf_counter()
        d = self.space.ndim
        fields = np.concatenate([t.level[ids].astype(np.int64), t.step[ids, None].astype(np.int64)], 1)
        code = fields @ (np.int64(64) ** np.arange(d + 1))     # levels and step are < 64
        order = np.argsort(code, kind="stable")
        starts = np.flatnonzero(np.r_[True, code[order][1:] != code[order][:-1]])
        for g, start in enumerate(starts):
            stop = starts[g + 1] if g + 1 < len(starts) else len(order)
            sel = ids[order[start:stop]]
            row = fields[order[start]]
            level = row[:-1][None]
            trans, rot = self.space.motion_terms(level)
            geom = self.geom(int(row[-1]))
            centres = self.space.centres(t.level[sel], t.index[sel])
            which = np.full(len(sel), self.hand, np.int32)
            b = _cl.evaluate(geom, centres, which, cells=(self.space.half_widths(level)[0], float(trans[0] + rot[0])))
            t.bounds[sel] = b.T
            self.sdf += len(sel) * _cl.sdf_evaluations_per_config(geom)
        t.evaluated[ids] = True
        self.cells += len(ids)
        self.kernel_s += time.perf_counter() - t0

    def refine(self, ids: np.ndarray, soft: bool) -> bool:
        """Refine cells ``ids``, each along the terms that dominate its uncertainty
        (:meth:`PlanarCells.split_choice`), evaluate the new cells, and repeat on those still
        boundary (rigid, or also rigid ∪ soft with ``soft``), ``BURST`` passes in all. False
        if none of ``ids`` could be refined (none given, or all at the finest level and spacing).
        The cells next to a split cell list their neighbours again (their edges to it are gone, and
        the edges to its children that are certainly blocked would otherwise never be listed)."""
        t = self.tree
        d = self.space.ndim
        if not len(ids):
            return False
        steps = self.spacing_steps
        spacing = self.geom0.spacing / (1 << np.arange(steps + 1))
        for k in range(BURST):
            if not len(ids):
                break
            choice = self.space.split_choice(t.level[ids], 0.5 * spacing[t.step[ids]], t.step[ids] >= steps)
            act = choice.any(1)
            if not act.any():
                return k > 0
            ids, choice = ids[act], choice[act]
            # within the cell cap: at most 2^d new cells per refined cell
            room = max(self.spec.max_cells - self.cells, 0) >> d
            if k > 0 and (room < len(ids) or time.perf_counter() > self.deadline):
                break
            ids, choice = ids[:max(room, 1)], choice[:max(room, 1)]
            finer = choice[:, d]
            t.step[ids[finer]] += 1
            splits = choice[:, :d].any(1)
            parents = ids[splits]
            new = t.split(parents, choice[splits, :d])
            split = np.zeros(t.n, bool)
            split[parents] = True
            t.queried[self.src[split[self.dst]]] = False
            redo = ids[finer & ~splits]
            t.queried[redo] = False
            ids = self._evaluate_refined(new, redo, soft)
        return True

    def _neighbours(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.tree.neighbours(ids)

    def penetration(self, seeds: np.ndarray, deadline: float) -> tuple[float, float]:
        """The escape clearance of a closed cage (negative: the least penetration of the rigid parts an
        escape needs) over the nominal values of the cells, by a widest-path search through the
        blocked cells around the cage, evaluated as it reaches them (at their current level). The
        first pass lists the neighbours of every evaluated cell and evaluates the new ones; then, with
        ``v`` the nominal bottleneck from ``q_obj`` to a distant cell over the evaluated cells and the
        edges listed so far, the cells joined to ``q_obj`` through nominal values above ``v`` could
        raise it: their neighbours are listed and the unevaluated ones evaluated (every evaluated
        cell's again while ``v`` is -inf: no path yet), and the search goes on until that adds
        nothing — then ``v`` is the widest path over all the leaves — for at most
        ``PENETRATION_PASSES`` passes (the graph of every evaluated cell is rebuilt after a pass that
        added something; the last ``v`` is then a lower estimate, the reported value stays within its
        certified interval) or until a cap stops it. A pass that listed every evaluated cell and found
        no new one ends the search: every later region would be part of cells already listed. Returns
        ``(v, lower)``: ``lower`` = the same bottleneck of the lower bounds, a certified lower bound
        of the escape clearance (every chain of face-adjacent cells holds a continuous path)."""
        t = self.tree
        region = None                        # None: every evaluated cell
        g = None
        for k in range(PENETRATION_PASSES):
            n = t.n
            ev = (t.child[:n] < 0) & t.evaluated[:n]
            everywhere = region is None
            if everywhere:                   # no way out yet: list the neighbours of every evaluated cell
                region = ev
            ask = np.flatnonzero(region & ~t.queried[:n] & ~t.distant[:n])
            self.add_edges(ask)
            nxt = self.dst[region[self.src]]
            fresh = np.unique(nxt[~t.evaluated[nxt]])
            stop = k == PENETRATION_PASSES - 1 or time.perf_counter() > deadline or self.cells > self.spec.max_cells
            if len(fresh) and not stop:
                self.evaluate(fresh)         # evaluating splits nothing: the edges stay those of leaves
                ev[fresh] = True
            else:
                fresh = fresh[:0]
            if g is None or len(ask) or len(fresh):      # else the graph is the same as the last pass's
                g = _Graph(n, self.src, self.dst, ev)
                b = t.bounds[g.ids].astype(np.float64)
                far = t.distant[g.ids]
                sd = g.local[seeds]
                sd = sd[sd >= 0]
                everything = np.ones(g.m, bool)
                v = g.bottleneck(everything, b[:, NOMINAL_R], sd, far)
            # done when nothing changed, or when every evaluated cell was listed and none of their
            # neighbours was new (a later pass's region, a part of them, would add nothing)
            if stop or not (len(ask) or len(fresh)) or (everywhere and not len(fresh)):
                break
            region = None
            if math.isfinite(v):
                region = np.zeros(t.n, bool)
                region[g.ids[g.reached(b[:, NOMINAL_R] > v, sd)]] = True
        return v, g.bottleneck(everything, b[:, LOWER_R], sd, far)

    def flood(self, deadline: float):
        """Lazy flood of ``K⁺`` from the leaves containing ``q_obj``: returns ``(seeds, k_over,
        reached, complete)``: masks over cell ids — ``reached`` = ``K⁺`` and the leaves next to it —
        and whether the flood ran to its end (False when a cap stopped it: then ``K⁺`` is incomplete
        and proves nothing)."""
        seeds = self.tree.containing(self.q)
        return (seeds,) + flood_from(self, seeds, deadline)


def flood_from(eng, seeds: np.ndarray, deadline: float):
    """The lazy flood of ``K⁺`` from cell ids ``seeds`` over an engine's tree (this module's
    ``_Engine`` or the 3D one: anything with ``tree``, ``src``/``dst``, ``add_edges``,
    ``prune_edges``, ``evaluate``, ``cells`` and ``spec.max_cells``): the leaves next to the flood
    that were never evaluated are evaluated in one batch per round, until none are left or a cap
    (``deadline``, the cell cap) stops it. Returns ``(k_over, reached, complete)`` masks over cell ids
    (``reached`` = ``K⁺`` and the leaves next to it) and whether it ran to its end."""
    t = eng.tree
    eng.evaluate(seeds[~t.evaluated[seeds]])
    k_inner = None
    while True:
        n = t.n
        leaf = t.child[:n] < 0
        passable = leaf & t.evaluated[:n] & (t.bounds[:n, UPPER_R] >= 0)
        eng.add_edges(np.flatnonzero(passable & ~t.distant[:n]))
        eng.prune_edges()
        # flood through passable cells; distant cells are reached but not expanded
        inner = passable & ~t.distant[:n]
        if k_inner is None:
            k_inner = _reached(n, eng.src, eng.dst, inner, seeds)
        else:
            k_inner = _grown(k_inner, eng.src, eng.dst, inner, seeds)
        mark = np.zeros(n, bool)
        mark[eng.dst[k_inner[eng.src]]] = True
        nb = np.flatnonzero(mark)
        fresh = nb[~t.evaluated[nb]]
        if not len(fresh):
            complete = True
            break
        if time.perf_counter() > deadline or eng.cells > eng.spec.max_cells:
            complete = False
            break
        eng.evaluate(fresh)
    reached = k_inner.copy()
    reached[nb] = True
    reached[seeds] = True
    return k_inner | (reached & passable), reached, complete


def _grown(k_old: np.ndarray, src, dst, nodes, seeds) -> np.ndarray:
    """:func:`_reached` of ``seeds`` through ``nodes`` where the graph has only gained nodes and edges
    since ``k_old`` was the reached set (no cell split, as between two evaluations of one flood): ``k_old``
    and what joins it through the edges not inside it. A path from ``k_old`` to a new cell leaves it
    by such an edge, so only those are searched, not the whole graph again."""
    k = np.zeros(len(nodes), bool)
    k[:len(k_old)] = k_old
    e = nodes[src] & nodes[dst] & ~(k[src] & k[dst])
    s, d = src[e], dst[e]
    start = np.concatenate([s[k[s]], d[k[d]], seeds])
    return k | _reached(len(nodes), s, d, nodes, np.unique(start))


def _interval_width(b) -> float:
    return b[1] - b[0]


def _local_focus(g: _Graph, kov, b, seeds, far) -> tuple[np.ndarray, np.ndarray]:
    """Where refining helps first while ``K⁺`` leaks out: two local masks, the likelier first.

    - the *tube* around the best candidate escape (a fewest-hop path through the cells whose nominal
      clearance is at least the nominal bottleneck, and the path's face neighbours): refining it
      certifies an escape with few cells;
    - the *near* cells: those of ``K⁺`` no farther from ``q_obj``, in face hops through ``K⁺``, than
      its nearest distant cell (the cage and its mouths, not the hand's outer surfaces): refining
      them closes a cage.

    The tube comes first when the nominal bottleneck is positive (the nominal field says the object
    escapes), the near cells otherwise."""
    hops = g.hops(kov, seeds)
    near = hops <= np.min(hops[far & kov], initial=np.inf)
    tau = g.bottleneck(kov, b[:, NOMINAL_R], seeds, far)
    path = g.path(kov & (b[:, NOMINAL_R] >= tau), seeds, far) if math.isfinite(tau) else None
    tube = np.zeros(g.m, bool)
    if path is not None:
        tube[path] = True
        tube[g.b[tube[g.a]]] = True
        tube[g.a[tube[g.b]]] = True
    return (tube, near) if tau > 0 else (near, tube)


def run(prep, hand: int, spec) -> Outcome:
    """Certified caging-based-grasp check of hand ``hand`` of ``prep`` (:func:`cagejax.caging.prepare_many`)
    on sparse cells (see the module docstring). ``spec``: the scene's :class:`cagejax.caging.GridSpec`:
    the root cells are its target resolution coarsened ``coarse_levels`` times, the finest level
    ``coarse_levels + max_refinements`` halvings of a root cell per axis; ``tolerance``, ``max_cells``
    (evaluated cells) and ``max_seconds`` stop refinement."""
    from ..caging import _and3, verdict_of
    t_start = time.perf_counter()
    deadline = t_start + spec.max_seconds
    eng = _Engine(prep, hand, spec)
    eng.deadline = deadline
    tol = spec.tolerance
    timings = {}
    stopped = None

    # 1. interference at q_obj: zero-size cell, finer boundary samples while open
    step = 0
    q = eng.q[None]
    while True:
        b = _cl.evaluate(eng.geom(step), q, np.full(1, eng.hand, np.int32), cells=(np.zeros(q.shape[1]), 0.0))
        eng.cells += 1
        eng.sdf += _cl.sdf_evaluations_per_config(eng.geom(step))
        lo_q, hi_q = float(b[LOWER_R, 0]), float(b[UPPER_R, 0])
        lo_soft_q = float(b[LOWER_S, 0])     # c'(q_obj) >= this: a lower bound of max c' over its component
        interference = True if hi_q < 0 else (False if lo_q > 0 else None)
        if interference is not None or hi_q - lo_q < tol or step + 2 > eng.spacing_steps + 2:
            break                            # the point test may go two halvings finer than the cells
        step += 2
    interference_bounds = [lo_q, hi_q]
    timings["interference_s"] = time.perf_counter() - t_start

    def result(verdict, caged, soft, esc, cap, depth, esc_b, depth_b, undecided, rounds, witness=None):
        timings["total_s"] = time.perf_counter() - t_start
        timings["clearance_s"] = eng.kernel_s
        timings["topology_s"] = timings["total_s"] - eng.kernel_s
        t = eng.tree
        leaves = np.flatnonzero(t.child[:t.n] < 0)
        lv = t.level[leaves]
        finest = lv.max(0) if len(lv) else np.zeros(eng.space.ndim, np.int64)
        beyond = finest - spec.coarse_levels
        stats = {"cells_evaluated": int(eng.cells), "sdf_evaluations": int(eng.sdf), "rounds": rounds,
                 "leaves": int(len(leaves)), "max_level": [int(v) for v in finest],
                 "level_cap": list(eng.space.max_level), "root_shape": list(eng.space.root_shape),
                 "refinements": int(max(beyond.max(), 0)),
                 # the uniform grid of the finest cells reached, over the same box: what a dense engine
                 # would evaluate to reach the same resolution
                 "dense_cells": int(np.prod(np.asarray(eng.space.root_shape, np.float64) * 2.0 ** finest)),
                 "cell_size": [float(w) for w in np.asarray(eng.space.root_width) / 2 ** spec.coarse_levels],
                 "theta_period": eng.period, "sample_spacing": float(eng.geom0.spacing),
                 "sample_spacing_finest": float(eng.geom(int(t.step[:t.n].max())).spacing), "tolerance": tol}
        if stopped:
            stats["stopped"] = stopped
        return SparseResult(verdict, _and3(caged, soft), caged, soft, interference, esc, cap, depth,
                            interference_bounds, esc_b, depth_b, undecided, stats, dict(timings), witness)

    if interference is True:
        return Outcome(result("interference", False, None, None, None, None, None, None, [], 0), eng.tree, {})

    caged = soft = None
    rounds = 0
    t = eng.tree
    # the root cells in one batch, when few: the flood would otherwise evaluate them shell by shell
    # around q_obj, one small kernel call per shell (it reaches most of them in the paper's scenes);
    # evaluated cells the flood does not reach change nothing it decides
    roots = np.arange(int(np.prod(eng.space.root_shape)))
    if len(roots) <= spec.max_cells // ROOT_BATCH_FRACTION:
        eng.evaluate(roots[~t.evaluated[roots]])
    while True:
        rounds += 1
        seeds, k_over, reached, complete = eng.flood(deadline)
        g = _Graph(t.n, eng.src, eng.dst, reached)          # K⁺ and the leaves next to it
        b = t.bounds[g.ids].astype(np.float64)
        far = t.distant[g.ids]
        kov = k_over[g.ids]
        sd = g.local[seeds]
        sd = sd[sd >= 0]
        reach_over = bool((kov & far).any()) or not complete
        k_under = g.reached(kov & (b[:, LOWER_R] > 0), sd)
        escapes = bool((k_under & far).any())
        if escapes:
            caged, soft = False, False       # distant cells are certainly free of every part
        elif not reach_over and interference is False:
            caged = True
        # certified escape-clearance interval: bottlenecks of the lower / upper fields; a closed K⁺
        # is left only through one of the leaves next to it
        if not complete:
            hi_esc = math.inf
        elif reach_over:
            hi_esc = g.bottleneck(kov, b[:, UPPER_R], sd, far)
        else:
            hi_esc = float(np.max(b[~kov, UPPER_R], initial=-np.inf))
        lo_esc = g.bottleneck(kov, b[:, LOWER_R], sd, far)
        esc_bounds = [lo_esc, hi_esc]
        # deformation-depth interval over the component of q_obj
        inner = kov & ~far
        hi_m = float(np.max(b[inner, UPPER_S], initial=-np.inf)) if not reach_over else math.inf
        lo_m = max(float(np.max(b[k_under, LOWER_S], initial=-np.inf)), lo_soft_q if interference is False else -np.inf)
        depth_bounds = [-hi_m, -lo_m]
        if soft is None and caged is not False:
            if hi_m < 0:
                soft = True
            elif lo_m > 0:
                soft = False
        open_caged = caged is None and _interval_width(esc_bounds) >= tol \
            and not (interference is None and not reach_over)
        open_soft = soft is None and caged is not False and _interval_width(depth_bounds) >= tol
        if not (open_caged or open_soft):
            break
        if time.perf_counter() > deadline:
            stopped = f"time cap of grid.max_seconds = {spec.max_seconds:g} s reached"
            break
        if eng.cells > spec.max_cells:
            stopped = f"cell cap of grid.max_cells = {spec.max_cells:,} evaluated cells reached"
            break
        # 4. refine the boundary cells of K⁺ that keep a condition open
        rigid_boundary = (b[:, LOWER_R] <= 0) & (b[:, UPPER_R] >= 0)
        soft_boundary = (b[:, LOWER_S] <= 0) & (b[:, UPPER_S] >= 0)
        cand = inner & (rigid_boundary | (soft_boundary if open_soft else False))
        if reach_over and complete:
            first, second = _local_focus(g, kov, b, sd, far)
            choice_ids = [g.ids[cand & first], g.ids[cand & (first | second)], g.ids[cand]]
        else:
            choice_ids = [g.ids[cand]]
        for ids in choice_ids:           # the focused set first; all of K⁺'s boundary if it is stuck
            if eng.refine(ids, open_soft):
                break
        else:
            stopped = "finest level and sample spacing reached"
            break

    # measures from the nominal field on the final cells
    everything = np.ones(g.m, bool)
    esc = g.bottleneck(everything, b[:, NOMINAL_R], sd, far)
    if not math.isfinite(esc) and caged is True:
        # a closed cage: how deep the object must go into the rigid parts to escape
        esc, lo_pen = eng.penetration(seeds, deadline)
        esc_bounds = [max(esc_bounds[0], lo_pen), esc_bounds[1]]
    if esc is not None and not math.isfinite(esc):
        esc = hi_esc if math.isfinite(hi_esc) else None
    if esc is not None:
        esc = float(min(max(esc, esc_bounds[0]), esc_bounds[1]))   # a nominal value, within its certified interval
    cap = depth = None
    k_nom = g.reached(kov & (b[:, NOMINAL_R] >= 0), sd)
    if k_nom.any() and not (k_nom & far).any():
        scale = 2 * math.pi / eng.period if eng.period else 2 * math.pi
        cells = g.ids[k_nom]
        cap = float(np.sum(eng.space.volume(t.level[cells])) * scale)
        depth = float(min(max(-np.max(b[k_nom, NOMINAL_S]), depth_bounds[0]), depth_bounds[1]))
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
    masks = {"over": g.ids[kov], "under": g.ids[k_under], "nominal": g.ids[k_nom]}
    return Outcome(result(verdict, caged, soft, esc, cap, depth, esc_bounds, depth_bounds, undecided, rounds, witness),
                   eng.tree, masks)


def rasterize(tree: _Tree, shape: tuple[int, ...], level: int, masks: dict) -> tuple[np.ndarray, dict]:
    """The tree's leaves painted onto the uniform grid of ``shape`` cells whose cells are the cells of
    ``level`` (the same on every axis: the target resolution): ``fields[6, *shape]`` and the masks
    (``masks``: cell ids of the tree) as boolean arrays of ``shape``. A grid cell covered by several
    finer leaves takes the least of their lower bounds and the largest of their nominal and upper
    bounds (so its lower / upper bound still holds over it), is in ``over`` if any of them is and in
    ``under`` / ``nominal`` only if all of them are; a leaf coarser than a grid cell gives it its own
    values. Cells whose leaves were never evaluated are NaN; distant cells (``upper = inf``) get their
    lower bound as nominal value.

    A leaf no finer than the grid along every axis covers whole grid cells, each of them alone: those
    are written directly; only the grid cells split among finer leaves are reduced over their leaves."""
    n = tree.n
    leaves = np.flatnonzero(tree.child[:n] < 0)
    d = len(shape)
    size = int(np.prod(shape))
    b = tree.bounds[leaves]
    b = np.where(~tree.evaluated[leaves, None], np.nan, b)
    for r in (NOMINAL_R, NOMINAL_S):
        b[:, r] = np.where(np.isinf(b[:, r]), b[:, r - 1], b[:, r])
    is_in = {}
    for k, ids in masks.items():
        is_in[k] = np.zeros(n, bool)
        is_in[k][ids] = True
        is_in[k] = is_in[k][leaves]
    # the grid cells of each leaf: a box of span[a] cells from start[a], by groups of one level
    lv = tree.level[leaves].astype(np.int64)
    code = lv @ (np.int64(64) ** np.arange(d))
    order = np.argsort(code, kind="stable")
    bounds_at = np.flatnonzero(np.r_[True, code[order][1:] != code[order][:-1], True])
    strides = np.array([int(np.prod(shape[a + 1:], dtype=np.int64)) for a in range(d)], np.int64)
    owner = np.full(size, len(leaves), np.int64)      # the leaf covering each grid cell alone; else none
    part_cells, part_leaves = [], []
    for g in range(len(bounds_at) - 1):
        sel = order[bounds_at[g]:bounds_at[g + 1]]
        shift = level - lv[sel[0]]
        idx = tree.index[leaves[sel]]
        start = np.where(shift >= 0, idx << np.maximum(shift, 0), idx >> np.maximum(-shift, 0))
        span = 1 << np.maximum(shift, 0)
        offs = np.stack(np.meshgrid(*[np.arange(k) for k in span], indexing="ij"), -1).reshape(-1, d)
        cells = (start @ strides)[:, None] + (offs @ strides)[None]          # [leaves, cells of each]
        if np.all(shift >= 0):       # whole grid cells, each covered by this leaf alone
            owner[cells] = sel[:, None]
        else:
            part_cells.append(cells.ravel())
            part_leaves.append(np.repeat(sel, cells.shape[1]))
    fields = np.take(np.concatenate([b, np.full((1, 6), np.nan, np.float32)]).T.copy(), owner, axis=1)
    out = {k: np.r_[is_in[k], False][owner] for k in masks}
    if part_cells:                   # grid cells split among finer leaves: reduced over them
        cp, lp = np.concatenate(part_cells), np.concatenate(part_leaves)
        bp = b[lp]
        for first in (LOWER_R, LOWER_S):     # fmin / fmax skip the NaN of unevaluated leaves
            np.fmin.at(fields[first], cp, bp[:, first])
            np.fmax.at(fields[first + 1], cp, bp[:, first + 1])
            np.fmax.at(fields[first + 2], cp, bp[:, first + 2])
        for k in masks:
            if k == "over":
                np.logical_or.at(out[k], cp, is_in[k][lp])
            else:                    # in the mask only if all of them are
                np.logical_or.at(out[k], cp, ~is_in[k][lp])     # here: some leaf is not in it
                part = np.zeros(size, bool)
                part[cp] = True
                out[k][part] = ~out[k][part]
    return fields.reshape((6,) + tuple(shape)), {k: v.reshape(shape) for k, v in out.items()}
