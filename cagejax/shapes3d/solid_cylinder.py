"""``solid_cylinder{radius, height}``: ``x² + y² <= radius², |z| <= height/2`` (flat caps)."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from ..spec import Param
from .base import (DEFAULT_DEVIATION, Decomposition, Shape3D, polygon_count, prism_mesh, pytree_shape,
                   revolution_samples, sagitta)


@pytree_shape
class SolidCylinder(Shape3D):
    radius: jnp.ndarray
    height: jnp.ndarray

    name = "solid_cylinder"
    PARAMS = {"radius": Param("length", doc="radius (m)"),
              "height": Param("length", doc="height along z (m)")}
    SDF_KIND = "exact"

    @classmethod
    def build(cls, radius, height):
        return cls(jnp.float32(radius), jnp.float32(height))

    def _rh(self):
        return float(self.radius), float(self.height)

    def sdf_xyz(self, x, y, z):
        return sdf3d.cylinder_z_xyz(x, y, z, self.radius, 0.5 * self.height)

    def meridian(self):
        r, h = self._rh()
        return [("segment", (0.0, -h / 2), (r, -h / 2)), ("segment", (r, -h / 2), (r, h / 2)),
                ("segment", (r, h / 2), (0.0, h / 2))]

    def boundary_samples(self, spacing):
        """Caps and side revolved from the meridian (:func:`~cagejax.shapes3d.base.revolution_samples`):
        every surface point within ``spacing / 2`` of a sample."""
        return revolution_samples(self.meridian(), spacing)

    def circumradius(self):
        r, h = self._rh()
        return math.hypot(r, h / 2)

    def bounds(self):
        r, h = self._rh()
        return np.array([[-r, -r, -h / 2], [r, r, h / 2]])

    def symmetry(self):
        return ("revolution", True)

    def volume(self):
        r, h = self._rh()
        return math.pi * r * r * h

    def decomposition(self, max_deviation=DEFAULT_DEVIATION):
        """A convex regular N-gon prism inscribed in the cylinder (MJX has no cylinder–box or
        cylinder–mesh collision): deviation ``r (1 − cos(π/N))``, the sagitta, ``N >= 8``."""
        r, h = self._rh()
        n = polygon_count(r, max_deviation)
        return Decomposition((prism_mesh(r, -h / 2, h / 2, n),), sagitta(r, n))
