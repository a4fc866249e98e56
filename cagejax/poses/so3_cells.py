"""Cells of rotations (SO(3)) and of axis directions (S²) on the surface of a cube (host side, NumPy).

**The construction.** A unit vector ``v`` of R^D (a unit quaternion ``[w, x, y, z]`` for D = 4, a direction
for D = 3) is projected radially onto the cube ``|v|∞ = 1``. On the face whose axis ``f`` holds the largest
``|v_f|`` the other ``D − 1`` coordinates ``u = v_others / |v_f|`` lie in ``[−1, 1]``; on the quaternion
face ``f = 0`` they are the Rodrigues (Gibbs) vector ``tan(φ/2)·axis`` of the rotation by ``φ``, on the
faces ``f = 1, 2, 3`` the same construction with another component held at 1. A rotation cell is
``(face, level, D − 1 integer indices)``: level ``L`` cuts each face coordinate into ``n = base·2^L``
intervals, so each cell has ``2^(D−1)`` children that tile it exactly. The cut points are equi-angular:
the interval ``[a_k, a_(k+1)]`` of ``a = −1 + 2k/n`` becomes ``[tan(π a_k/4), tan(π a_(k+1)/4)]`` in ``u``,
which makes the cells near the face centre and near its edges much closer in size than plain Rodrigues
cuts (covering radius ~0.8× at the same count; ``equiangular=False`` gives the plain cuts). Because this
warp acts on each coordinate separately, a cell is still an axis-aligned box in ``u``, which is all the
radius proof below needs.

``q`` and ``−q`` are the same rotation, so SO(3) uses the 4 faces ``q_f = +1`` (``antipodal``); S² uses
all 6 faces ``(axis, sign)``; S² with the flip ``v ~ −v`` (a body of revolution that is also symmetric
under the mirror across its mid-plane: its axis direction only matters up to sign) uses 3 antipodal faces.

**Distances.** For unit quaternions, the geodesic distance (the angle of the relative rotation) is
``2·acos|p·q|``, for directions ``acos(p·q)`` (``acos|p·q|`` with the flip). Both depend on the inner
product only, so every coordinate permutation and sign change of R^D is an isometry and all faces are
alike.

**Exact cell radius.** A cell is ``normalize({e_f·σ + u : u ∈ B})`` for a box ``B``; its centre ``c`` is
the normalised image of the centre of the interval box in ``a``. The radius is the largest distance from
``c`` to any point of the cell, and it is attained at one of the box's ``2^(D−1)`` corners: the cone
``{x ∈ R^D : angle(x, c) ≤ β}`` is convex for ``β ≤ 90°``, so the set of points of the (convex) box
``e_f·σ + B`` within angle ``β`` of ``c`` is convex; with ``β`` the largest corner angle it contains every
corner, hence the whole box (every point is a convex combination of corners). The angle between
directions does not depend on the length, so the largest angle over the cell is the largest over its
corners. This needs ``c·corner > 0`` (angles below 90°, where also the antipodal minimum is the plain
angle), which every cell of these grids satisfies (a cell never straddles a face coordinate's zero
except the central interval of an odd ``base``, whose centre coordinate is then 0); the code checks it.
So ``radius = factor · max_corner angle(c, corner)`` (factor 2 for quaternions, 1 for directions), exact
up to float64 rounding, to which a margin of ``RADIUS_MARGIN`` rad is added so it never under-estimates.

**Neighbours.** ``face_neighbours``: the ``2(D − 1)`` cells sharing a facet (a (D−2)-dimensional side),
across cube faces by the explicit gluing: leaving face ``(f, σ)`` through ``u_k = s`` (``m`` = the axis of
``u_k``) enters face ``(m, s)`` on its side ``u_f = σ``, the other coordinates unchanged; with the
antipodal identification a face ``(m, −1)`` is replaced by ``(m, +1)`` with every coordinate negated (the
indices flip, ``i ↦ n − 1 − i``). ``touching``: every cell whose closure meets this one's (facets, edges
and corners), found from the cell's corners in exact integer arithmetic.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

RADIUS_MARGIN = 1e-12
"""rad added to every exact radius so float64 rounding cannot make it an under-estimate."""


def _warp(a):
    """Face coordinate ``u = tan(π a/4)`` of the equi-angular parameter ``a ∈ [−1, 1]``; exactly odd and
    exactly ±1 at ``a = ±1``."""
    a = np.asarray(a, np.float64)
    u = np.sign(a) * np.tan(0.25 * np.pi * np.abs(a))
    return np.where(np.abs(a) == 1.0, a, u)


def _unwarp(u):
    return np.asarray(4.0 / np.pi * np.arctan(np.asarray(u, np.float64)))


def _angle(p, q):
    """Angle (rad) between the vectors ``p[..., D]`` and ``q[..., D]`` (any lengths), stable near 0 and π."""
    p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return 2.0 * np.arctan2(np.linalg.norm(p - q, axis=-1), np.linalg.norm(p + q, axis=-1))


@dataclasses.dataclass(frozen=True)
class CubeSurfaceCells:
    """Dyadic cells on the surface of the cube ``|v|∞ = 1`` in R^``dim`` (see the module docstring).

    Cells at a level are integer arrays ``[..., dim]``: column 0 the face id, then ``dim − 1`` indices in
    ``[0, side(level))``. Face ids: ``f`` (axis f, sign +) when ``antipodal``, else ``2f`` (axis f, +) and
    ``2f + 1`` (axis f, −). ``factor``: distance = factor × angle between vectors (2 for quaternions).
    ``equiangular``: cut at ``tan(π a/4)`` (default) or, if False, at plain, evenly spaced ``u``.
    """

    dim: int
    antipodal: bool
    factor: float
    base: int = 1
    equiangular: bool = True

    def __post_init__(self):
        if self.dim < 2 or self.base < 1:
            raise ValueError(f"dim = {self.dim}, base = {self.base}: need dim >= 2 and base >= 1")

    def _warp(self, a):
        """Face coordinate ``u`` of the cut parameter ``a ∈ [−1, 1]`` (equi-angular or plain)."""
        return _warp(a) if self.equiangular else np.asarray(a, np.float64)

    def _unwarp(self, u):
        return _unwarp(u) if self.equiangular else np.asarray(u, np.float64)

    # -- counts and layout -------------------------------------------------------------------------
    @property
    def faces(self) -> int:
        return self.dim if self.antipodal else 2 * self.dim

    def side(self, level: int) -> int:
        """Intervals per face coordinate at ``level``."""
        return self.base * 2 ** int(level)

    def count(self, level: int) -> int:
        """Number of cells that tile the whole space at ``level``."""
        return self.faces * self.side(level) ** (self.dim - 1)

    def all_cells(self, level: int) -> np.ndarray:
        """Every cell at ``level``, ``[count, dim]`` int64, in face-major C order."""
        n = self.side(level)
        grids = np.meshgrid(np.arange(self.faces), *([np.arange(n)] * (self.dim - 1)), indexing="ij")
        return np.stack([g.ravel() for g in grids], -1).astype(np.int64)

    def _axis_sign(self, face):
        face = np.asarray(face, np.int64)
        if self.antipodal:
            return face, np.ones_like(face)
        return face // 2, np.where(face % 2 == 0, 1, -1)

    def _face_id(self, axis, sign):
        axis, sign = np.asarray(axis, np.int64), np.asarray(sign, np.int64)
        return axis if self.antipodal else 2 * axis + (sign < 0)

    def _others(self, axis):
        """``[..., dim − 1]`` axes other than ``axis``, ascending."""
        axis = np.asarray(axis, np.int64)[..., None]
        k = np.arange(self.dim - 1)
        return k + (k >= axis)

    def _embed(self, face, u):
        """Vectors ``[..., dim]``: ``σ`` on the face's axis, ``u[..., dim − 1]`` on the others."""
        axis, sign = self._axis_sign(face)
        u = np.asarray(u, np.float64)
        v = np.zeros(u.shape[:-1] + (self.dim,))
        np.put_along_axis(v, np.broadcast_to(self._others(axis), u.shape), u, -1)
        np.put_along_axis(v, np.broadcast_to(axis[..., None], u.shape[:-1] + (1,)), sign[..., None] * 1.0, -1)
        return v

    # -- geometry ----------------------------------------------------------------------------------
    def distance(self, p, q):
        """Geodesic distance (rad) between unit vectors ``p[..., dim]`` and ``q[..., dim]`` of this space."""
        p, q = np.asarray(p, np.float64), np.asarray(q, np.float64)
        a = _angle(p, q)
        if self.antipodal:
            a = np.minimum(a, np.pi - a)
        return self.factor * a

    def box(self, level: int, cells):
        """The cell's box in face coordinates ``u``: ``(lo, hi)``, each ``[..., dim − 1]``."""
        cells = np.asarray(cells, np.int64)
        n = self.side(level)
        idx = cells[..., 1:]
        return self._warp(-1.0 + 2.0 * idx / n), self._warp(-1.0 + 2.0 * (idx + 1) / n)

    def centre(self, level: int, cells) -> np.ndarray:
        """Unit centre vectors ``[..., dim]`` (image of the centre of the equi-angular interval box)."""
        cells = np.asarray(cells, np.int64)
        n = self.side(level)
        u = self._warp(-1.0 + (2.0 * cells[..., 1:] + 1.0) / n)
        v = self._embed(cells[..., 0], u)
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    def corners(self, level: int, cells) -> np.ndarray:
        """The cell's ``2^(dim−1)`` corners as unit vectors, ``[..., 2^(dim−1), dim]``."""
        cells = np.asarray(cells, np.int64)
        lo, hi = self.box(level, cells)
        pick = np.array(list(itertools.product((0, 1), repeat=self.dim - 1)), bool)  # [C, dim-1]
        u = np.where(pick, hi[..., None, :], lo[..., None, :])
        v = self._embed(np.broadcast_to(cells[..., None, 0], u.shape[:-1]), u)
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    def radius(self, level: int, cells) -> np.ndarray:
        """Exact geodesic radius (rad) of each cell about its centre, plus ``RADIUS_MARGIN``: the largest
        distance from the centre to any point of the cell, attained at a corner (module docstring)."""
        c = self.centre(level, cells)
        k = self.corners(level, cells)
        if not np.all(np.einsum("...d,...cd->...c", c, k) > 0.0):  # pragma: no cover - by construction
            raise AssertionError("a cell spans 90 degrees or more from its centre; the corner rule needs less")
        return self.factor * np.max(_angle(c[..., None, :], k), axis=-1) + RADIUS_MARGIN

    def max_radius(self, level: int) -> float:
        """Largest cell radius at ``level`` (rad): a covering radius of the level's centres."""
        return float(np.max(self.radius(level, self.all_cells(level))))

    def locate(self, level: int, v) -> np.ndarray:
        """The cell at ``level`` that contains each unit vector ``v[..., dim]`` (``[..., dim]`` int64).
        Points on a shared side go to one of its cells, deterministically (lowest axis, lower index)."""
        v = np.asarray(v, np.float64)
        n = self.side(level)
        axis = np.argmax(np.abs(v), axis=-1)
        vf = np.take_along_axis(v, axis[..., None], -1)[..., 0]
        sign = np.where(vf < 0, -1, 1)
        w = v * sign[..., None] if self.antipodal else v
        u = np.take_along_axis(w, self._others(axis), -1) / np.abs(vf)[..., None]
        idx = np.clip(np.floor((self._unwarp(u) + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)
        face = self._face_id(axis, 1 if self.antipodal else sign)
        return np.concatenate([np.asarray(face)[..., None], idx], -1)

    def contains(self, level: int, cells, v) -> np.ndarray:
        """Whether the closed cell holds the unit vector ``v`` (exact up to rounding in ``u``)."""
        cells = np.asarray(cells, np.int64)
        v = np.asarray(v, np.float64)
        axis, sign = self._axis_sign(cells[..., 0])
        vf = np.take_along_axis(v, axis[..., None], -1)[..., 0]
        if self.antipodal:
            v = v * np.where(vf < 0, -1.0, 1.0)[..., None]
            vf = np.abs(vf)
        u = np.take_along_axis(v, self._others(axis), -1) / np.abs(vf)[..., None]
        lo, hi = self.box(level, cells)
        tol = 1e-12
        on_face = (np.abs(vf) >= np.max(np.abs(v), axis=-1) * (1 - tol)) & (vf * sign > 0)
        return on_face & np.all((u >= lo - tol) & (u <= hi + tol), axis=-1)

    # -- hierarchy ---------------------------------------------------------------------------------
    def children(self, level: int, cells) -> np.ndarray:
        """The ``2^(dim−1)`` children at ``level + 1`` of each cell, ``[..., 2^(dim−1), dim]``."""
        cells = np.asarray(cells, np.int64)
        off = np.array(list(itertools.product((0, 1), repeat=self.dim - 1)), np.int64)
        idx = 2 * cells[..., None, 1:] + off
        face = np.broadcast_to(cells[..., None, :1], idx.shape[:-1] + (1,))
        return np.concatenate([face, idx], -1)

    def parent(self, level: int, cells) -> np.ndarray:
        """The cell at ``level − 1`` that contains each cell at ``level``."""
        if level < 1:
            raise ValueError("level 0 cells have no parent")
        cells = np.asarray(cells, np.int64)
        return np.concatenate([cells[..., :1], cells[..., 1:] // 2], -1)

    # -- adjacency ---------------------------------------------------------------------------------
    def face_neighbours(self, level: int, cells) -> np.ndarray:
        """The ``2(dim − 1)`` cells sharing a facet with each cell, ``[..., 2(dim − 1), dim]``, ordered
        (coordinate 0 −, coordinate 0 +, coordinate 1 −, ...). Across a cube edge the explicit gluing of the
        module docstring applies. At tiny sides (``side(level) == 1``) entries may repeat.

        They suffice for connectivity: the cells whose closures hold any one point are face-connected
        among themselves (the cube's surface is a manifold; tested at every grid vertex), so a
        continuous path meets a chain of face-adjacent cells, each holding a point of the path."""
        cells = np.asarray(cells, np.int64)
        n = self.side(level)
        out = []
        for k in range(self.dim - 1):
            for s in (-1, 1):
                out.append(self._step(n, cells, k, s))
        return np.stack(out, -2)

    def _step(self, n, cells, k, s):
        face, idx = cells[..., 0], cells[..., 1:]
        moved = idx[..., k] + s
        inside = (moved >= 0) & (moved < n)
        same = idx.copy()
        same[..., k] = np.clip(moved, 0, n - 1)
        # crossing: from face (f, σ) through u_k = s into face (m, s), m = others(f)[k]
        f, sigma = self._axis_sign(face)
        others_f = self._others(f)
        m = others_f[..., k]
        new_sign, flip = (np.ones_like(m), s < 0) if self.antipodal else (np.full_like(m, s), False)
        sigma_new = -sigma if flip else sigma  # the coordinate along f on the new face
        others_m = self._others(m)  # [..., dim-1]
        # position of each of m's other axes within f's others (the axis f itself maps to the side σ)
        pos = np.argmax(others_m[..., :, None] == others_f[..., None, :], axis=-1)
        carried = np.take_along_axis(idx, pos, -1)
        if flip:
            carried = n - 1 - carried
        is_f = others_m == f[..., None]
        side_idx = np.where(sigma_new > 0, n - 1, 0)[..., None]
        crossed = np.where(is_f, side_idx, carried)
        new_face = self._face_id(m, new_sign)
        result_idx = np.where(inside[..., None], same, crossed)
        result_face = np.where(inside, face, new_face)
        return np.concatenate([result_face[..., None], result_idx], -1)

    def _vertex_cells(self, n, V) -> set:
        """Cells (as tuples) whose closure contains the grid vertex ``V`` (ints in ``[−n, n]``, ``|V|∞ = n``,
        coordinates ≡ n mod 2; the point ``V/n`` on the cube)."""
        found = set()
        for g in range(self.dim):
            if abs(V[g]) != n:
                continue
            tau = 1 if V[g] > 0 else -1
            W = [tau * x for x in V] if self.antipodal else list(V)
            face = int(self._face_id(g, 1 if self.antipodal else tau))
            choices = []
            for r in range(self.dim):
                if r == g:
                    continue
                k = (W[r] + n) // 2
                choices.append([i for i in (k - 1, k) if 0 <= i < n])
            for idx in itertools.product(*choices):
                found.add((face, *idx))
        return found

    def _corner_vertices(self, n, cell):
        f, sigma = (int(x) for x in self._axis_sign(cell[0]))
        others = [r for r in range(self.dim) if r != f]
        for off in itertools.product((0, 1), repeat=self.dim - 1):
            V = [0] * self.dim
            V[f] = sigma * n
            for r, i, o in zip(others, cell[1:], off):
                V[r] = 2 * (int(i) + o) - n
            yield off, V

    def touching(self, level: int, cell) -> np.ndarray:
        """Every other cell at ``level`` whose closure meets the closure of ``cell`` (a single cell
        ``[dim]``), sorted, ``[M, dim]``. Two closed grid cells meet iff they share a grid vertex, and the
        only grid vertices of a cell are its corners, so this is the union of the cells at its corners."""
        n = self.side(level)
        cell = tuple(int(x) for x in np.asarray(cell).ravel())
        found = set()
        for _, V in self._corner_vertices(n, cell):
            found |= self._vertex_cells(n, V)
        found.discard(cell)
        return np.array(sorted(found), np.int64).reshape(-1, self.dim)

    def facet_sharing(self, level: int, cell) -> np.ndarray:
        """Cells sharing a whole facet with ``cell``, from the corner vertices alone (an independent check
        of :meth:`face_neighbours`' gluing): the other cells holding all ``2^(dim−2)`` corners of a facet."""
        n = self.side(level)
        cell = tuple(int(x) for x in np.asarray(cell).ravel())
        corners = list(self._corner_vertices(n, cell))
        found = set()
        for k in range(self.dim - 1):
            for s in (0, 1):
                sets = [self._vertex_cells(n, V) for off, V in corners if off[k] == s]
                common = set.intersection(*sets)
                common.discard(cell)
                found |= common
        return np.array(sorted(found), np.int64).reshape(-1, self.dim)

    def cells_meeting_ball(self, level: int, centre, radius: float) -> np.ndarray:
        """A cover of the closed geodesic ball of ``radius`` (rad) about the unit vector ``centre``: every
        cell at ``level`` whose closure meets it, plus possibly a few more, sorted ``[M, dim]``.

        Breadth-first from the cell holding ``centre`` through touching cells, keeping those whose centre
        is within ``radius`` + their own radius (necessary for meeting the ball). The cells that do meet the
        ball cover a connected set, so they are reached through one another: none is missed."""
        centre = np.asarray(centre, np.float64)
        start = tuple(int(x) for x in self.locate(level, centre))
        seen, keep, frontier = {start}, [start], [start]
        while frontier:
            nxt = []
            for cell in frontier:
                for t in map(tuple, self.touching(level, np.array(cell))):
                    if t in seen:
                        continue
                    seen.add(t)
                    arr = np.array(t)
                    if self.distance(self.centre(level, arr), centre) <= radius + self.radius(level, arr):
                        keep.append(t)
                        nxt.append(t)
            frontier = nxt
        return np.array(sorted(keep), np.int64).reshape(-1, self.dim)

    def sample(self, level: int, cells, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` random unit vectors in each closed cell (uniform in the equi-angular parameter),
        ``[..., count, dim]``."""
        cells = np.asarray(cells, np.int64)
        n = self.side(level)
        t = rng.random(cells.shape[:-1] + (count, self.dim - 1))
        a = -1.0 + 2.0 * (cells[..., None, 1:] + t) / n
        v = self._embed(np.broadcast_to(cells[..., None, 0], t.shape[:-1]), self._warp(a))
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rotation_cells(base: int = 1, equiangular: bool = True) -> CubeSurfaceCells:
    """Cells of SO(3): the 4 faces of the quaternion cube with ``q ~ −q`` (vectors are unit quaternions
    ``[w, x, y, z]``; distance = rotation angle of ``p⁻¹q``). ``count(L) = 4·(base·2^L)³``."""
    return CubeSurfaceCells(dim=4, antipodal=True, factor=2.0, base=base, equiangular=equiangular)


def direction_cells(base: int = 1, flip: bool = False, equiangular: bool = True) -> CubeSurfaceCells:
    """Cells of S² (axis directions of a body of revolution): the cube-sphere, 6 faces,
    ``count(L) = 6·(base·2^L)²``; with ``flip`` (``v ~ −v``, a body also symmetric across its mid-plane)
    the 3 faces of the projective plane, half as many cells. Distance = angle between directions.

    For a body of revolution about its z axis, the pose of direction ``v`` is ``rotation_from_z(v)`` (any
    turn about the axis places the same set). Every direction ``v'`` of a cell of radius ``β`` about ``c``
    is reached from the centre's pose by a rotation by ``∠(c, v') ≤ β`` (the shortest turn ``c → v'``), so
    the cell's motion bound uses ``α = β``."""
    return CubeSurfaceCells(dim=3, antipodal=flip, factor=1.0, base=base, equiangular=equiangular)


def uniform_covering_figure(count: int) -> float:
    """Reference covering radius (rad) of a good uniform grid of ``count`` rotations: ≈28° at 576, scaling
    as ``count^(−1/3)`` (≈14° at 4608, ≈7° at 36864)."""
    return math.radians(28.0) * (576.0 / count) ** (1.0 / 3.0)
