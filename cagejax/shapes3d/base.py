"""The 3D shape contract and the machinery the 3D shapes share.

A 3D shape is a frozen dataclass registered as a pytree: its array fields (float32 scalars or
vectors) are leaves, so the engine can pass it through ``jit``. Every shape provides

- ``sdf_xyz(x, y, z)`` / ``sdf(p[..., 3])``: its signed distance in metres, 1-Lipschitz; ``SDF_KIND``
  says how exact: ``"exact"`` (the Euclidean signed distance everywhere), ``"exact outside"`` (exact
  outside the shape, inside a bound that never overstates the depth) or ``"bound"`` (never overstates
  the distance anywhere; see :mod:`cagejax.geometry.sdf3d`);
- ``boundary_samples(spacing)``: host array ``[M, 3]`` of points on the surface such that every
  surface point lies within ``spacing / 2`` of a sample (each shape says why);
- ``skeleton()``: for shapes that are exactly a union of balls swept along points, segments and
  circles (sphere, torus, dumbbell) that union as a :class:`~cagejax.geometry.parts3d.Parts3D` of
  spheres, capsules and tori (object frame), so clearances can be computed exactly from a few terms
  instead of samples; ``None`` otherwise;
- ``circumradius()``: the largest distance of a point of the shape from its origin (m);
- ``bounds()``: its axis-aligned bounding box ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` (m);
- ``symmetry()``: the rotations about the origin that map the shape onto itself: ``"all"`` (a ball),
  ``("revolution", flip)`` (every rotation about the z axis, and with ``flip`` also the half turns
  about horizontal axes, i.e. symmetric about the mid-plane z = 0), or a tuple of unit quaternions
  ``[w, x, y, z]`` (a finite group, the identity first);
- ``volume()`` (m³);
- ``decomposition(max_deviation)``: MuJoCo primitive geoms whose union deviates from the shape by at
  most a stated distance (see :class:`Decomposition`).

Frame: origin at the bounding-box centre unless the shape says otherwise.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any, ClassVar, Mapping

import jax
import numpy as np

from ..spec import Param, ParamError, coerce_params

#: Default bound on a MuJoCo decomposition's deviation from the shape (m).
DEFAULT_DEVIATION = 5e-4


@dataclasses.dataclass(frozen=True)
class LengthsParam(Param):
    """A list of ``count`` positive lengths in metres (e.g. a cuboid's ``size``)."""

    count: int = 3

    def coerce(self, key: str, value: Any) -> Any:
        ok = isinstance(value, (list, tuple)) and len(value) == self.count and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
            for v in value)
        if not ok:
            raise ParamError(key, value, f"must be a list of {self.count} positive lengths in metres")
        return [float(v) for v in value]


@dataclasses.dataclass(frozen=True)
class Decomposition:
    """MuJoCo geoms in the object frame, as MJCF attribute dicts (metres):
    ``{"type": "sphere", "pos": [3], "size": [r]}``, ``{"type": "capsule", "fromto": [6], "size": [r]}``,
    ``{"type": "box", "pos": [3], "size": [hx, hy, hz], "quat": [4]}``,
    ``{"type": "mesh", "vertices": [[x, y, z], ...]}`` (a convex mesh: MuJoCo uses the convex hull).
    ``deviation``: proven bound (m) on the Hausdorff distance between the union of the geoms and the
    shape, as solids and as surfaces: every surface point of either is within ``deviation`` of the
    other's surface. Only geoms MJX collides with boxes, capsules, spheres and meshes are used (no
    cylinders, no ellipsoids)."""

    geoms: tuple
    deviation: float


class Shape3D:
    name: ClassVar[str]
    PARAMS: ClassVar[Mapping[str, Param]]
    SDF_KIND: ClassVar[str] = "exact"

    @classmethod
    def from_params(cls, params: Mapping | None, prefix: str = "") -> "Shape3D":
        values = coerce_params(cls.PARAMS, params, prefix)
        cls.validate(values, prefix)
        return cls.build(**values)

    @classmethod
    def validate(cls, values: dict, prefix: str) -> None:
        """Relations between parameters (each shape; raise ParamError naming the key)."""

    @classmethod
    def build(cls, **params) -> "Shape3D":  # pragma: no cover - every shape overrides
        raise NotImplementedError

    def sdf_xyz(self, x, y, z):  # pragma: no cover - every shape overrides
        raise NotImplementedError

    def sdf(self, p):
        return self.sdf_xyz(p[..., 0], p[..., 1], p[..., 2])

    def sdf_outside_factor(self) -> float:
        """A proven ``k >= 1`` with ``dist(p, shape) <= k · sdf(p)`` at every point ``p`` outside the
        shape: 1 where the SDF is exact outside, ``inf`` for a ``"bound"`` SDF unless the shape proves
        a finite one (the ellipsoid does)."""
        return math.inf if self.SDF_KIND == "bound" else 1.0

    def boundary_samples(self, spacing: float) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def skeleton(self):
        return None

    def circumradius(self) -> float:  # pragma: no cover
        raise NotImplementedError

    def bounds(self) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def symmetry(self):  # pragma: no cover
        raise NotImplementedError

    def volume(self) -> float:  # pragma: no cover
        raise NotImplementedError

    def decomposition(self, max_deviation: float = DEFAULT_DEVIATION) -> Decomposition:  # pragma: no cover
        raise NotImplementedError

    def mujoco_primitives(self, max_deviation: float = DEFAULT_DEVIATION) -> list[dict]:
        """The geoms of :meth:`decomposition` (object frame)."""
        return list(self.decomposition(max_deviation).geoms)


def pytree_shape(cls):
    """Decorator: a frozen dataclass whose fields are all array leaves."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    return jax.tree_util.register_dataclass(cls)


def require_less(values: dict, prefix: str, small: str, large: str, factor: float = 1.0,
                 text: str | None = None) -> None:
    """ParamError on ``small`` unless ``values[small] < factor * values[large]``."""
    if not values[small] < factor * values[large]:
        what = large if factor == 1.0 else f"{factor:g} * {large}"
        raise ParamError(prefix + small, values[small],
                         text or f"must be less than {what} ({factor * values[large]:g} m)")


# --- boundary samples of bodies of revolution ----------------------------------------------------
# A meridian piece is ("segment", (ρ0, z0), (ρ1, z1)) or ("arc", (ρc, zc), r, α0, α1) with points
# (ρc + r cos α, zc + r sin α), α from α0 to α1; ρ >= 0 along every piece.

def _piece_points(piece, n: int) -> np.ndarray:
    t = np.arange(n + 1) / n
    if piece[0] == "segment":
        a, b = np.asarray(piece[1], float), np.asarray(piece[2], float)
        return a + t[:, None] * (b - a)
    _, c, r, a0, a1 = piece
    al = a0 + t * (a1 - a0)
    return np.stack([c[0] + r * np.cos(al), c[1] + r * np.sin(al)], 1)


def _piece_length(piece) -> float:
    if piece[0] == "segment":
        return float(np.hypot(piece[2][0] - piece[1][0], piece[2][1] - piece[1][1]))
    return abs(piece[2] * (piece[4] - piece[3]))


def _check_spacing(spacing: float) -> None:
    if not (isinstance(spacing, (int, float, np.floating)) and math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"sample spacing = {spacing!r}: must be a positive length in metres")


def revolution_samples(meridian, spacing: float) -> np.ndarray:
    """Samples on the surface swept by revolving the meridian pieces about the z axis, every surface
    point within ``spacing / 2`` of one.

    Proof. Each piece (arc length ``L``) gets ``n = ceil(L / a)`` equal steps, ``a = spacing / √2``,
    ends included, so every meridian point ``M`` is within arc (hence Euclidean) distance ``a / 2``
    of a meridian sample ``S``, and ``ρ_M <= ρ_S + a / 2`` (ρ is 1-Lipschitz). ``S`` is revolved into
    ``k`` equally spaced points, so a surface point over ``M`` is at angle ``|Δφ| <= π / k`` from one.
    For points ``(ρ, φ, z)`` and ``(ρ', φ', z')``: ``|P − Q|² = (ρ − ρ')² + (z − z')² + ρρ' (2 sin(Δφ/2))²
    <= |M − S|² + ρ_M ρ_S (π / k)²``. With ``k >= π √(8 ρ_S (ρ_S + a/2)) / spacing`` (one point where
    ``ρ_S = 0``) both terms are at most ``spacing² / 8``, so ``|P − Q| <= spacing / 2``.
    """
    _check_spacing(spacing)
    a = spacing / math.sqrt(2.0)
    out = []
    for piece in meridian:
        n = max(1, math.ceil(_piece_length(piece) / a))
        for rho, z in _piece_points(piece, n):
            rho = max(float(rho), 0.0)
            k = 1 if rho <= 0 else max(3, math.ceil(math.pi * math.sqrt(8 * rho * (rho + a / 2)) / spacing))
            phi = 2 * np.pi * np.arange(k) / k
            out.append(np.stack([rho * np.cos(phi), rho * np.sin(phi), np.full(k, z)], 1))
    return np.concatenate(out, 0)


def unit_sphere_samples(spacing: float) -> np.ndarray:
    """Points on the unit sphere, every sphere point within ``spacing / 2`` (chord) of one."""
    return revolution_samples([("arc", (0.0, 0.0), 1.0, -np.pi / 2, np.pi / 2)], spacing)


def face_grid(origin, du, dv, spacing: float) -> np.ndarray:
    """Grid on the rectangle ``origin + s du + t dv`` (``s, t`` in [0, 1]), edges included, steps at
    most ``spacing / √2`` in each direction: every point of it within ``spacing / 2`` of a node."""
    _check_spacing(spacing)
    du, dv = np.asarray(du, float), np.asarray(dv, float)
    a = spacing / math.sqrt(2.0)
    nu = max(1, math.ceil(np.linalg.norm(du) / a))
    nv = max(1, math.ceil(np.linalg.norm(dv) / a))
    s, t = np.meshgrid(np.arange(nu + 1) / nu, np.arange(nv + 1) / nv, indexing="ij")
    return np.asarray(origin, float) + s.reshape(-1, 1) * du + t.reshape(-1, 1) * dv


# --- symmetry groups -----------------------------------------------------------------------------

def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` of a rotation matrix, sign fixed so the first non-zero entry is
    positive."""
    r = np.asarray(r, float)
    t = np.trace(r)
    xx, yy, zz = r[0, 0], r[1, 1], r[2, 2]
    cands = [np.array([1 + t, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]),
             np.array([r[2, 1] - r[1, 2], 1 + xx - yy - zz, r[0, 1] + r[1, 0], r[0, 2] + r[2, 0]]),
             np.array([r[0, 2] - r[2, 0], r[0, 1] + r[1, 0], 1 - xx + yy - zz, r[1, 2] + r[2, 1]]),
             np.array([r[1, 0] - r[0, 1], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], 1 - xx - yy + zz])]
    q = max(cands, key=lambda c: np.linalg.norm(c))
    q = q / np.linalg.norm(q)
    first = q[np.nonzero(np.abs(q) > 1e-12)[0][0]]
    return q if first > 0 else -q


def box_symmetry(extents) -> tuple:
    """The rotations of a box with these three extents (or an ellipsoid with these radii) onto itself:
    the signed permutation matrices of determinant 1 that permute only equal extents — 4 (the half
    turns about the axes) if all differ, 8 if two are equal (the four-fold axis is the third, unequal
    one), 24 if all are equal. Quaternions, identity first."""
    e = list(extents)
    out = []
    for perm in itertools.permutations(range(3)):
        if any(e[perm[i]] != e[i] for i in range(3)):
            continue
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            for i in range(3):
                m[i, perm[i]] = signs[i]
            if np.linalg.det(m) > 0:
                out.append(m)
    out.sort(key=lambda m: -np.trace(m))
    return tuple(tuple(matrix_to_quat(m).tolist()) for m in out)


# --- decomposition helpers -----------------------------------------------------------------------

def polygon_count(radius: float, max_deviation: float, minimum: int = 8) -> int:
    """Least ``N >= minimum`` with ``radius (1 − cos(π/N)) <= max_deviation`` (an inscribed regular
    N-gon deviates from its circle by exactly that sagitta)."""
    if max_deviation >= radius:
        return minimum
    return max(minimum, math.ceil(math.pi / math.acos(1.0 - max_deviation / radius)))


def sagitta(radius: float, n: int) -> float:
    return radius * (1.0 - math.cos(math.pi / n))


def prism_mesh(radius: float, z0: float, z1: float, n: int) -> dict:
    """Convex regular N-gon prism inscribed in the cylinder ``ρ <= radius, z0 <= z <= z1``."""
    phi = 2 * np.pi * np.arange(n) / n
    ring = np.stack([radius * np.cos(phi), radius * np.sin(phi)], 1)
    v = [[x, y, z] for z in (z0, z1) for x, y in ring]
    return {"type": "mesh", "vertices": v}


def sector_meshes(inner: float, outer: float, z0: float, z1: float, n: int) -> list[dict]:
    """``n`` convex prisms whose union approximates the tube ``inner <= ρ <= outer, z0 <= z <= z1``:
    sector ``k`` is the trapezoid with corners at radii ``inner, outer`` and angles ``2πk/n``,
    ``2π(k+1)/n``, extruded. Its outer chord lies within the outer sagitta inside the outer circle, its
    inner chord within the inner sagitta inside the hole: deviation ``<= outer (1 − cos(π/n))``."""
    out = []
    for k in range(n):
        a0, a1 = 2 * np.pi * k / n, 2 * np.pi * (k + 1) / n
        corners = [(r * np.cos(a), r * np.sin(a)) for r in (inner, outer) for a in (a0, a1)]
        out.append({"type": "mesh", "vertices": [[x, y, z] for z in (z0, z1) for x, y in corners]})
    return out
