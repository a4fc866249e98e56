"""``ellipsoid{radii: [a, b, c]}``: ``(x/a)² + (y/b)² + (z/c)² <= 1``."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from .base import (DEFAULT_DEVIATION, Decomposition, LengthsParam, Shape3D, box_symmetry, pytree_shape,
                   unit_sphere_samples)


@pytree_shape
class Ellipsoid(Shape3D):
    radii: jnp.ndarray   # [3] (m)

    name = "ellipsoid"
    PARAMS = {"radii": LengthsParam("lengths", doc="semi-axes [a, b, c] along x, y, z (m)")}
    SDF_KIND = "bound"

    @classmethod
    def build(cls, radii):
        return cls(jnp.asarray(radii, jnp.float32))

    def _r(self):
        return np.asarray(self.radii, np.float64)

    def sdf_xyz(self, x, y, z):
        """The bound of :func:`cagejax.geometry.sdf3d.ellipsoid_bound_xyz`: never overstates the
        distance, and at least ``min/max`` of the radii times it."""
        r = self.radii
        return sdf3d.ellipsoid_bound_xyz(x, y, z, r[0], r[1], r[2])

    def sdf_outside_factor(self):
        """``max / min`` of the radii: outside, the bound is at least ``min/max`` times the distance
        (:func:`cagejax.geometry.sdf3d.ellipsoid_bound_xyz`)."""
        r = self._r()
        return float(r.max() / r.min())

    def boundary_samples(self, spacing):
        """Unit-sphere samples at chord spacing ``spacing / M`` (``M`` the largest radius) mapped by
        ``diag(a, b, c)``: the map stretches distances by at most ``M``, so every surface point is
        within ``spacing / 2`` of a sample."""
        r = self._r()
        return unit_sphere_samples(spacing / r.max()) * r

    def circumradius(self):
        return float(self._r().max())

    def bounds(self):
        r = self._r()
        return np.stack([-r, r])

    def symmetry(self):
        """Three equal radii: ``"all"`` (a ball). ``a = b`` (the odd radius along z): a body of
        revolution symmetric about z = 0, ``("revolution", True)``. Otherwise the finite group of the
        box with the same extents: 4 half turns, or 8 when two radii are equal but the odd one is not
        along z — that ellipsoid is a body of revolution about x or y, but ``"revolution"`` means
        about z, so the 8 rotations it has in common with its bounding box are returned (a subgroup of
        its symmetries: sound, it only reduces less; put the odd radius along z for the full
        reduction)."""
        a, b, c = np.asarray(self.radii).tolist()
        if a == b == c:
            return "all"
        if a == b:
            return ("revolution", True)
        return box_symmetry([a, b, c])

    def volume(self):
        return 4.0 / 3.0 * math.pi * float(np.prod(self._r()))

    def decomposition(self, max_deviation=DEFAULT_DEVIATION):
        """A convex mesh: the vertices ``diag(a, b, c) u`` for unit-sphere samples ``u`` with covering
        chord ``s / 2``, ``s = √(8 δ / M)``, ``δ = max_deviation``.

        Deviation ``<= M s² / 8``: the hull of sphere points with covering angle ``γ`` contains the ball
        of radius ``cos γ`` (a facet plane at distance ``h < cos γ`` would leave the cap beyond it, of
        angular radius ``> γ``, without a vertex), and ``cos γ = 1 − s²/8`` for chord ``s / 2``. The
        linear map keeps that: ``cos γ · E ⊂ hull ⊂ E``, and ``|e − cos γ e| <= (1 − cos γ) M``.
        (MJX has no ellipsoid–box or ellipsoid–mesh collision, hence no ellipsoid geom.)"""
        r = self._r()
        m = r.max()
        s = min(1.0, math.sqrt(8 * max_deviation / m) * (1 - 1e-9))
        v = unit_sphere_samples(s) * r
        return Decomposition(({"type": "mesh", "vertices": v.tolist()},), m * s * s / 8)
