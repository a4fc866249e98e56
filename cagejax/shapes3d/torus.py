"""``torus{major_radius, minor_radius}``: the solid torus about the z axis, centred at the origin — the
points within ``minor_radius`` of the circle of ``major_radius`` in the plane z = 0."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from ..geometry.parts3d import Parts3D
from ..spec import Param
from .base import DEFAULT_DEVIATION, Decomposition, Shape3D, pytree_shape, require_less, revolution_samples


@pytree_shape
class Torus(Shape3D):
    major_radius: jnp.ndarray
    minor_radius: jnp.ndarray

    name = "torus"
    PARAMS = {"major_radius": Param("length", doc="radius of the tube's centre circle (m)"),
              "minor_radius": Param("length", doc="radius of the tube, < major_radius (m)")}
    SDF_KIND = "exact"

    @classmethod
    def validate(cls, values, prefix):
        require_less(values, prefix, "minor_radius", "major_radius")

    @classmethod
    def build(cls, major_radius, minor_radius):
        return cls(jnp.float32(major_radius), jnp.float32(minor_radius))

    def _rr(self):
        return float(self.major_radius), float(self.minor_radius)

    def sdf_xyz(self, x, y, z):
        return sdf3d.torus_z_xyz(x, y, z, self.major_radius, self.minor_radius)

    def boundary_samples(self, spacing):
        """The meridian circle revolved (:func:`~cagejax.shapes3d.base.revolution_samples`): every
        surface point within ``spacing / 2`` of a sample."""
        big, r = self._rr()
        return revolution_samples([("arc", (big, 0.0), r, -math.pi, math.pi)], spacing)

    def skeleton(self):
        """Exactly the torus: the centre circle with the tube radius."""
        big, r = self._rr()
        return Parts3D.make(tori=[[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, big, r]])

    def circumradius(self):
        return sum(self._rr())

    def bounds(self):
        big, r = self._rr()
        return np.array([[-big - r, -big - r, -r], [big + r, big + r, r]])

    def symmetry(self):
        return ("revolution", True)

    def volume(self):
        big, r = self._rr()
        return 2 * math.pi ** 2 * big * r * r

    def decomposition(self, max_deviation=DEFAULT_DEVIATION):
        """A balanced capsule polygon: ``N`` capsules of the tube radius along a regular N-gon in z = 0
        whose vertices are at ``ρ_v = 2R / (1 + cos(π/N))``, so its vertices lie ``R tan²(π/2N)``
        outside the centre circle and its edge midpoints (at ``ρ_v cos(π/N)``) as far inside. Every
        polygon point is within ``R tan²(π/2N)`` of the circle and back (along radial lines), and
        neighbourhoods of radius ``r`` of two sets are no farther apart than the sets: deviation
        ``R tan²(π/2N)``, ``N`` the least ``>= 8`` with that ``<= max_deviation``."""
        big, r = self._rr()
        n = max(8, math.ceil(math.pi / (2 * math.atan(math.sqrt(max_deviation / big)))))
        rv = 2 * big / (1 + math.cos(math.pi / n))
        phi = 2 * np.pi * np.arange(n + 1) / n
        v = np.stack([rv * np.cos(phi), rv * np.sin(phi), np.zeros(n + 1)], 1)
        geoms = tuple({"type": "capsule", "fromto": [*v[k].tolist(), *v[k + 1].tolist()], "size": [r]}
                      for k in range(n))
        return Decomposition(geoms, big * math.tan(math.pi / (2 * n)) ** 2)
