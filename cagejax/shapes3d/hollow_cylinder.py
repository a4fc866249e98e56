"""``hollow_cylinder{outer_radius, inner_radius, height}``: the open tube
``inner_radius <= √(x² + y²) <= outer_radius, |z| <= height/2``."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from ..spec import Param
from .base import (DEFAULT_DEVIATION, Decomposition, Shape3D, polygon_count, pytree_shape, require_less,
                   revolution_samples, sagitta, sector_meshes)


@pytree_shape
class HollowCylinder(Shape3D):
    outer_radius: jnp.ndarray
    inner_radius: jnp.ndarray
    height: jnp.ndarray

    name = "hollow_cylinder"
    PARAMS = {"outer_radius": Param("length", doc="outer radius (m)"),
              "inner_radius": Param("length", doc="radius of the bore, < outer_radius (m)"),
              "height": Param("length", doc="height along z (m)")}
    SDF_KIND = "exact"

    @classmethod
    def validate(cls, values, prefix):
        require_less(values, prefix, "inner_radius", "outer_radius")

    @classmethod
    def build(cls, outer_radius, inner_radius, height):
        return cls(jnp.float32(outer_radius), jnp.float32(inner_radius), jnp.float32(height))

    def _v(self):
        return float(self.outer_radius), float(self.inner_radius), float(self.height)

    def sdf_xyz(self, x, y, z):
        return sdf3d.tube_z_xyz(x, y, z, self.inner_radius, self.outer_radius, 0.5 * self.height)

    def meridian(self):
        ro, ri, h = self._v()
        return [("segment", (ri, -h / 2), (ro, -h / 2)), ("segment", (ro, -h / 2), (ro, h / 2)),
                ("segment", (ro, h / 2), (ri, h / 2)), ("segment", (ri, h / 2), (ri, -h / 2))]

    def boundary_samples(self, spacing):
        """End rings, outer and bore walls revolved from the meridian
        (:func:`~cagejax.shapes3d.base.revolution_samples`): every surface point within ``spacing / 2``."""
        return revolution_samples(self.meridian(), spacing)

    def circumradius(self):
        ro, _, h = self._v()
        return math.hypot(ro, h / 2)

    def bounds(self):
        ro, _, h = self._v()
        return np.array([[-ro, -ro, -h / 2], [ro, ro, h / 2]])

    def symmetry(self):
        return ("revolution", True)

    def volume(self):
        ro, ri, h = self._v()
        return math.pi * (ro * ro - ri * ri) * h

    def decomposition(self, max_deviation=DEFAULT_DEVIATION):
        """``N`` convex sector prisms (:func:`~cagejax.shapes3d.base.sector_meshes`): deviation
        ``R (1 − cos(π/N))`` with ``R`` the outer radius, ``N >= 8``."""
        ro, ri, h = self._v()
        n = polygon_count(ro, max_deviation)
        return Decomposition(tuple(sector_meshes(ri, ro, -h / 2, h / 2, n)), sagitta(ro, n))
