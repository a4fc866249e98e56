"""Rigid motions of the plane: :class:`SE2` (jit/vmap-able) and periodic cells of its angle (host side).

A planar pose is ``(x, y, θ)`` (m, m, rad): ``T p = R(θ) p + t``. The dtype follows the input (float64
stays float64 when JAX's x64 mode is on).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SE2:
    """A rigid motion of the plane: one parameter array ``xytheta[..., 3]`` = ``[x, y (m), θ (rad)]``.
    ``a @ b`` composes (``b`` first), ``a @ points`` applies. ``θ`` is kept as given (not wrapped): poses
    whose angles differ by 2π are the same motion (compare with :meth:`as_matrix`)."""

    xytheta: jax.Array

    @staticmethod
    def from_xytheta(x, y=None, theta=None) -> "SE2":
        """From an array ``[..., 3]``, or from ``x, y, theta`` arrays that broadcast."""
        if y is None and theta is None:
            return SE2(jnp.asarray(x))
        if y is None or theta is None:
            raise ValueError("SE2.from_xytheta takes one [..., 3] array or all of x, y, theta")
        x, y, theta = jnp.broadcast_arrays(jnp.asarray(x), jnp.asarray(y), jnp.asarray(theta))
        return SE2(jnp.stack([x, y, theta], -1))

    @staticmethod
    def identity(batch_shape: tuple[int, ...] = (), dtype=None) -> "SE2":
        return SE2(jnp.zeros(batch_shape + (3,), dtype))

    @property
    def translation(self) -> jax.Array:
        return self.xytheta[..., :2]

    @property
    def theta(self) -> jax.Array:
        return self.xytheta[..., 2]

    def apply(self, points) -> jax.Array:
        """``R(θ) p + t`` for ``points[..., 2]`` (m); batch axes broadcast with the pose's."""
        p = jnp.asarray(points)
        c, s = jnp.cos(self.theta), jnp.sin(self.theta)
        px, py = p[..., 0], p[..., 1]
        return jnp.stack([c * px - s * py + self.xytheta[..., 0], s * px + c * py + self.xytheta[..., 1]], -1)

    def compose(self, other: "SE2") -> "SE2":
        """``self ∘ other``: ``other`` applied first; angles add."""
        t = self.apply(other.translation)
        th = self.theta + other.theta
        return SE2(jnp.concatenate([t, th[..., None]], -1))

    def inverse(self) -> "SE2":
        c, s = jnp.cos(self.theta), jnp.sin(self.theta)
        x, y = self.xytheta[..., 0], self.xytheta[..., 1]
        return SE2(jnp.stack([-(c * x + s * y), s * x - c * y, -self.theta], -1))

    def __matmul__(self, other):
        return self.compose(other) if isinstance(other, SE2) else self.apply(other)

    def rotation_matrix(self) -> jax.Array:
        c, s = jnp.cos(self.theta), jnp.sin(self.theta)
        return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)

    def as_matrix(self) -> jax.Array:
        """Homogeneous matrices ``[..., 3, 3]``."""
        r = self.rotation_matrix()
        top = jnp.concatenate([r, self.translation[..., None]], -1)
        bottom = jnp.broadcast_to(jnp.asarray([0, 0, 1], r.dtype), r.shape[:-2] + (1, 3))
        return jnp.concatenate([top, bottom], -2)


@dataclasses.dataclass(frozen=True)
class AngleCells:
    """Periodic cells of the planar rotation angle, reduced by the object's rotational symmetry.

    ``symmetry = k ≥ 1``: the object looks the same after a turn by ``2π/k``, so angles are taken modulo
    the period ``2π/k``; ``symmetry = 0``: every rotation leaves it unchanged (a disc about its centre),
    the angle does not matter and there is one cell of radius 0 at every level. At ``level`` the period is
    cut into ``count(level) = base·2^level`` cells; cell ``i`` spans ``[lower + i w, lower + (i+1) w]``
    (``w = width(level)``), so each cell has 2 children that tile it. Indices are int arrays of any shape.
    """

    symmetry: int = 1
    base: int = 1
    lower: float = 0.0

    def __post_init__(self):
        if self.symmetry < 0 or self.base < 1:
            raise ValueError(f"symmetry = {self.symmetry}, base = {self.base}: need symmetry >= 0, base >= 1")

    @property
    def continuous(self) -> bool:
        return self.symmetry == 0

    @property
    def period(self) -> float:
        """rad; 0 for a continuous symmetry (no rotation axis)."""
        return 0.0 if self.continuous else 2.0 * math.pi / self.symmetry

    def count(self, level: int) -> int:
        return 1 if self.continuous else self.base * 2 ** int(level)

    def width(self, level: int) -> float:
        """Cell width (rad); 0 when the angle does not matter."""
        return 0.0 if self.continuous else self.period / self.count(level)

    def radius(self, level: int) -> float:
        """Geodesic radius α (rad) of every cell: half its width (the rotation from its centre to any of
        its angles is at most that)."""
        return 0.5 * self.width(level)

    def centre(self, level: int, index) -> np.ndarray:
        index = np.asarray(index, np.int64)
        return self.lower + (index + 0.5) * self.width(level)

    def canonical(self, theta) -> np.ndarray:
        """The representative of ``theta`` (rad) in ``[lower, lower + period)``; ``lower`` when continuous."""
        theta = np.asarray(theta, np.float64)
        if self.continuous:
            return np.full_like(theta, self.lower)
        return self.lower + np.mod(theta - self.lower, self.period)

    def distance(self, a, b) -> np.ndarray:
        """Rotation distance (rad) between angles modulo the period (0 when continuous)."""
        if self.continuous:
            return np.zeros(np.broadcast_shapes(np.shape(a), np.shape(b)))
        d = np.mod(np.asarray(a, np.float64) - np.asarray(b, np.float64), self.period)
        return np.minimum(d, self.period - d)

    def locate(self, level: int, theta) -> np.ndarray:
        """Index of the cell at ``level`` containing each angle (rad; any real, wrapped)."""
        theta = np.asarray(theta, np.float64)
        n = self.count(level)
        if self.continuous:
            return np.zeros(theta.shape, np.int64)
        t = np.mod(theta - self.lower, self.period) / self.width(level)
        return np.clip(np.floor(t), 0, n - 1).astype(np.int64)

    def neighbours(self, level: int, index) -> np.ndarray:
        """``[..., 2]``: the cells before and after, with wrap (with 1 cell both are the cell itself,
        with 2 both are the other one)."""
        index = np.asarray(index, np.int64)
        n = self.count(level)
        return np.stack([np.mod(index - 1, n), np.mod(index + 1, n)], -1)

    def children(self, level: int, index) -> np.ndarray:
        """``[..., 2]`` indices at ``level + 1`` (one child when continuous)."""
        index = np.asarray(index, np.int64)
        if self.continuous:
            return index[..., None]
        return np.stack([2 * index, 2 * index + 1], -1)

    def parent(self, level: int, index) -> np.ndarray:
        if level < 1:
            raise ValueError("level 0 cells have no parent")
        index = np.asarray(index, np.int64)
        return index if self.continuous else index // 2
