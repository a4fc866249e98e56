"""``sphere{radius}``: a ball centred at the origin."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from ..geometry.parts3d import Parts3D
from ..spec import Param
from .base import Decomposition, Shape3D, pytree_shape, unit_sphere_samples


@pytree_shape
class Sphere(Shape3D):
    radius: jnp.ndarray

    name = "sphere"
    PARAMS = {"radius": Param("length", doc="radius (m)")}
    SDF_KIND = "exact"

    @classmethod
    def build(cls, radius):
        return cls(jnp.float32(radius))

    def sdf_xyz(self, x, y, z):
        return sdf3d.sphere_xyz(x, y, z, self.radius)

    def boundary_samples(self, spacing):
        """Unit-sphere samples at chord spacing ``spacing / r``, scaled by ``r`` (distances scale by
        ``r``): every surface point within ``spacing / 2`` of one."""
        r = float(self.radius)
        return r * unit_sphere_samples(spacing / r)

    def skeleton(self):
        """Exactly the ball: one point with radius ``r``."""
        return Parts3D.make(spheres=[[0.0, 0.0, 0.0, float(self.radius)]])

    def circumradius(self):
        return float(self.radius)

    def bounds(self):
        r = float(self.radius)
        return np.array([[-r, -r, -r], [r, r, r]])

    def symmetry(self):
        return "all"

    def volume(self):
        return 4.0 / 3.0 * math.pi * float(self.radius) ** 3

    def decomposition(self, max_deviation=None):
        """One sphere geom: exact."""
        return Decomposition(({"type": "sphere", "pos": [0.0, 0.0, 0.0], "size": [float(self.radius)]},), 0.0)
