"""The shape contract (docs/contracts.md) and the polygon machinery most 2D shapes share.

A shape is a frozen dataclass registered as a pytree: its array fields are leaves, so the engine can
pass it through ``jit``. Every shape provides

- ``sdf_xy(x, y)``: exact (or exactly bounded, see :mod:`cagejax.geometry.sdf`) signed distance in
  metres at points with coordinate arrays ``x, y`` (``sdf(p)`` takes ``p[..., 2]``);
- ``boundary_samples(spacing)``: host array ``[M, 2]``, every boundary point within ``spacing/2``;
- ``circumradius()``: largest distance of a point of the shape from its origin (m);
- ``symmetry()``: order ``k`` of its rotational symmetry about the origin (``0`` = every rotation);
- ``outline()``: a closed polygon of its boundary, for drawings.

Frame: origin at the bounding-box centre unless the shape says otherwise.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ..geometry import sampling, sdf as _sdf
from ..spec import Param, ParamError, coerce_params


class Shape:
    name: ClassVar[str]
    PARAMS: ClassVar[Mapping[str, Param]]

    @classmethod
    def from_params(cls, params: Mapping | None, prefix: str = "") -> "Shape":
        return cls.build(**coerce_params(cls.PARAMS, params, prefix))

    @classmethod
    def build(cls, **params) -> "Shape":  # pragma: no cover - every shape overrides
        raise NotImplementedError

    def sdf_xy(self, x, y):
        raise NotImplementedError

    def sdf(self, p):
        return self.sdf_xy(p[..., 0], p[..., 1])

    def boundary_samples(self, spacing: float) -> np.ndarray:
        raise NotImplementedError

    def circumradius(self) -> float:
        raise NotImplementedError

    def symmetry(self) -> int:
        raise NotImplementedError

    def outline(self) -> np.ndarray:
        raise NotImplementedError


def pytree_shape(cls):
    """Decorator: a frozen dataclass whose fields are all array leaves."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    return jax.tree_util.register_dataclass(cls)


class PolygonShape(Shape):
    """Base for shapes that are simple polygons (``vertices[N, 2]`` in the object frame)."""

    vertices: jnp.ndarray

    def sdf_xy(self, x, y):
        return _sdf.polygon_xy(x, y, self.vertices)

    def boundary_samples(self, spacing: float) -> np.ndarray:
        return sampling.polyline(np.asarray(self.vertices), spacing)

    def circumradius(self) -> float:
        return float(np.max(np.linalg.norm(np.asarray(self.vertices, np.float64), axis=1)))

    def symmetry(self) -> int:
        return polygon_symmetry(np.asarray(self.vertices, np.float64))

    def outline(self) -> np.ndarray:
        return np.asarray(self.vertices, np.float64)

    def mujoco_primitives(self) -> list[dict]:
        """MuJoCo decomposition (docs/contracts.md): convex pieces ``{'type': 'convex', 'vertices': [[x, y], ...]}``
        (m, counter-clockwise) whose union is the polygon: the polygon itself if convex, else the
        triangles of an ear-clipping triangulation. Exact (deviation 0)."""
        v = np.asarray(self.vertices, np.float64)
        if _signed_area(v) < 0:
            v = v[::-1]
        if _is_convex(v):
            return [{"type": "convex", "vertices": v.tolist()}]
        return [{"type": "convex", "vertices": t.tolist()} for t in _ear_clip(v)]


def _signed_area(v: np.ndarray) -> float:
    return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def _cross(o, a, b) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _is_convex(v: np.ndarray) -> bool:
    """Counter-clockwise ``v`` has no reflex vertex."""
    n = len(v)
    return all(_cross(v[i - 1], v[i], v[(i + 1) % n]) >= -1e-15 for i in range(n))


def _ear_clip(v: np.ndarray) -> list[np.ndarray]:
    """Triangles ``[3, 2]`` of a counter-clockwise simple polygon (ear clipping, O(n³), n small)."""
    idx = list(range(len(v)))
    out = []
    while len(idx) > 3:
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = v[i0], v[i1], v[i2]
            if _cross(a, b, c) <= 1e-15:
                continue                       # reflex or degenerate: not an ear
            inside = any(_cross(a, b, v[j]) >= 0 and _cross(b, c, v[j]) >= 0 and _cross(c, a, v[j]) >= 0
                         for j in idx if j not in (i0, i1, i2))
            if not inside:
                out.append(np.stack([a, b, c]))
                idx.pop(k)
                break
        else:                                  # pragma: no cover - simple polygons always have an ear
            raise ValueError("ear clipping failed: polygon not simple")
    out.append(v[idx])
    return out


def polygon_symmetry(v: np.ndarray, max_order: int = 24) -> int:
    """Largest ``k`` such that rotating the polygon by ``2π/k`` about the origin maps its vertex cycle
    onto itself (a cyclic shift; rotations keep the orientation)."""
    n = len(v)
    tol = 1e-7 * max(1e-12, float(np.max(np.abs(v))))
    for k in range(min(max_order, n), 1, -1):
        a = 2 * np.pi / k
        r = v @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        j = np.nonzero(np.linalg.norm(v - r[0], axis=1) < tol)[0]
        if len(j) and np.all(np.linalg.norm(np.roll(v, -j[0], axis=0) - r, axis=1) < tol):
            return k
    return 1


def check_simple_polygon(v: np.ndarray, key: str) -> np.ndarray:
    """Raise ParamError unless ``v`` is a simple polygon (no repeated vertices, no self-crossing, no
    zero area); returns it as float64."""
    v = np.asarray(v, np.float64)
    n = len(v)
    edges = np.roll(v, -1, 0) - v
    if np.any(np.linalg.norm(edges, axis=1) <= 0):
        raise ParamError(key, v.tolist(), "must be a simple polygon: two consecutive vertices coincide")
    area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    scale = float(np.max(np.abs(v)))
    if abs(area) <= 1e-12 * max(scale, 1e-9) ** 2:
        raise ParamError(key, v.tolist(), "must be a simple polygon with non-zero area")
    for i in range(n):
        for j in range(i + 1, n):
            adjacent = j == i + 1 or (i == 0 and j == n - 1)
            if _segments_meet(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n], adjacent):
                raise ParamError(key, v.tolist(), f"must be a simple polygon: edges {i} and {j} intersect")
    return v


def _segments_meet(p1, p2, q1, q2, adjacent: bool) -> bool:
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    if adjacent:
        # adjacent edges share one vertex; they are bad only if they fold back onto each other
        shared_first = np.allclose(p2, q1)
        a, b, c = (p1, p2, q2) if shared_first else (q1, p1, p2)
        if abs(orient(a, b, c)) > 1e-15:
            return False
        return float(np.dot(np.subtract(a, b), np.subtract(c, b))) > 0
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 * d2 < 0 and d3 * d4 < 0:
        return True

    def on_segment(a, b, c, d):
        return abs(d) <= 1e-18 and min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and \
            min(a[1], b[1]) <= c[1] <= max(a[1], b[1])

    return on_segment(q1, q2, p1, d1) or on_segment(q1, q2, p2, d2) or \
        on_segment(p1, p2, q1, d3) or on_segment(p1, p2, q2, d4)
