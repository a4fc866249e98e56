"""Regular, dyadically nested grids over a configuration space (host side, NumPy).

A :class:`Grid` covers the box ``lower <= q < upper`` with ``shape`` cells; axes flagged ``periodic``
wrap around (rotation axes). Cell ``i`` along an axis spans ``[lower + i Δ, lower + (i+1) Δ]``; a level
``refined()`` halves every Δ, so each cell has ``2^d`` children that tile it exactly. Axes are generic:
translations come first (metres), then rotations (radians); 2D uses (x, y, θ) or (x, y) for shapes
with continuous rotational symmetry, and the 3D half will add axes without changing this module.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Grid:
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    shape: tuple[int, ...]
    periodic: tuple[bool, ...]
    translation_axes: int = 2

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def cell_size(self) -> np.ndarray:
        return (np.asarray(self.upper) - np.asarray(self.lower)) / np.asarray(self.shape)

    def refined(self) -> "Grid":
        return dataclasses.replace(self, shape=tuple(2 * n for n in self.shape))

    def coarsened(self, levels: int) -> "Grid":
        f = 2 ** levels
        if any(n % f for n in self.shape):
            raise ValueError(f"grid shape {self.shape} is not divisible by {f}")
        return dataclasses.replace(self, shape=tuple(n // f for n in self.shape))

    def centres(self, index: np.ndarray) -> np.ndarray:
        """Cell centres for integer ``index[..., ndim]``."""
        return np.asarray(self.lower) + (np.asarray(index) + 0.5) * self.cell_size

    def all_centres(self) -> np.ndarray:
        """Centres of every cell, ``[*shape, ndim]`` in C order."""
        axes = [self.lower[a] + (np.arange(n) + 0.5) * self.cell_size[a] for a, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1)

    def half_widths(self) -> np.ndarray:
        return 0.5 * self.cell_size

    def motion_bound(self, radius: float) -> float:
        """δ: how far any point of a body within ``radius`` of its origin moves between a cell's centre
        and any configuration of the cell (translation half-diagonal + radius × rotation half-width;
        a rotation by α moves such a point by at most ``radius · α``)."""
        h = self.half_widths()
        t = self.translation_axes
        return float(np.linalg.norm(h[:t]) + radius * np.sum(h[t:]))

    def outer_ring(self) -> np.ndarray:
        """Boolean mask of the cells on the outer boundary of the translation box (``Qdist``)."""
        m = np.zeros(self.shape, bool)
        for a in range(self.translation_axes):
            sl = [slice(None)] * self.ndim
            sl[a] = 0
            m[tuple(sl)] = True
            sl[a] = -1
            m[tuple(sl)] = True
        return m

    def wrap(self, q: np.ndarray) -> np.ndarray:
        """``q`` with periodic coordinates brought into ``[lower, upper)``."""
        q = np.array(q, np.float64)
        for a, p in enumerate(self.periodic):
            if p:
                period = self.upper[a] - self.lower[a]
                q[..., a] = self.lower[a] + np.mod(q[..., a] - self.lower[a], period)
        return q

    def contains(self, q: np.ndarray) -> bool:
        q = self.wrap(q)
        return bool(np.all((q >= np.asarray(self.lower)) & (q <= np.asarray(self.upper))))

    def cells_containing(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Mask of every (closed) cell that contains the configuration ``q`` (1 to ``2^d`` cells)."""
        q = self.wrap(q)
        idx = []
        for a in range(self.ndim):
            u = (q[a] - self.lower[a]) / self.cell_size[a]
            lo, hi = int(np.floor(u - tol)), int(np.floor(u + tol))
            cand = {lo, hi}
            if self.periodic[a]:
                cand = {i % self.shape[a] for i in cand}
            else:
                cand = {min(max(i, 0), self.shape[a] - 1) for i in cand}
            idx.append(sorted(cand))
        m = np.zeros(self.shape, bool)
        m[np.ix_(*idx)] = True
        return m

    def cell_volume(self) -> float:
        return float(np.prod(self.cell_size))


def upsample(a: np.ndarray, batch_axes: int = 0) -> np.ndarray:
    """Every cell's value copied to its ``2^d`` children (the first ``batch_axes`` axes are not grid
    axes: a batch of grids)."""
    lead, grid = a.shape[:batch_axes], a.shape[batch_axes:]
    spread = a.reshape(lead + tuple(x for n in grid for x in (n, 1)))
    return np.broadcast_to(spread, lead + tuple(x for n in grid for x in (n, 2))).reshape(
        lead + tuple(2 * n for n in grid))


def children(grid: Grid, parents: np.ndarray) -> np.ndarray:
    """Flat indices, in the refined grid, of the children of the cells where ``parents`` is True."""
    fine = grid.refined()
    pidx = np.argwhere(parents)                       # [P, d]
    offs = np.stack(np.meshgrid(*[[0, 1]] * grid.ndim, indexing="ij"), -1).reshape(-1, grid.ndim)
    cidx = (2 * pidx[:, None, :] + offs[None]).reshape(-1, grid.ndim)
    return np.ravel_multi_index(tuple(cidx.T), fine.shape)
