"""``cup{outer_radius, wall_thickness, height, bottom_thickness}``: a cylindrical cup open at +z.

The solid cylinder ``ρ <= R, |z| <= H/2`` (R = ``outer_radius``, H = ``height``) minus the cavity
``ρ < R − w, z > −H/2 + b`` (w = ``wall_thickness`` < R, b = ``bottom_thickness`` < H). Origin at the
bounding-box centre. Symmetric about z, not about z = 0.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from ..spec import Param
from .base import (DEFAULT_DEVIATION, Decomposition, Shape3D, polygon_count, prism_mesh, pytree_shape,
                   require_less, revolution_samples, sagitta, sector_meshes)


@pytree_shape
class Cup(Shape3D):
    outer_radius: jnp.ndarray
    wall_thickness: jnp.ndarray
    height: jnp.ndarray
    bottom_thickness: jnp.ndarray

    name = "cup"
    PARAMS = {"outer_radius": Param("length", doc="outer radius (m)"),
              "wall_thickness": Param("length", doc="radial thickness of the wall, < outer_radius (m)"),
              "height": Param("length", doc="overall height along z (m)"),
              "bottom_thickness": Param("length", doc="thickness of the bottom, < height (m)")}
    SDF_KIND = "exact"

    @classmethod
    def validate(cls, values, prefix):
        require_less(values, prefix, "wall_thickness", "outer_radius")
        require_less(values, prefix, "bottom_thickness", "height")

    @classmethod
    def build(cls, outer_radius, wall_thickness, height, bottom_thickness):
        return cls(jnp.float32(outer_radius), jnp.float32(wall_thickness), jnp.float32(height),
                   jnp.float32(bottom_thickness))

    def _v(self):
        return (float(self.outer_radius), float(self.wall_thickness), float(self.height),
                float(self.bottom_thickness))

    def sdf_xyz(self, x, y, z):
        """Exact. Outside the cup, the ``min`` of the exact SDFs of the bottom disc and the wall tube
        (the union's distance). Inside, ``max(outer, −cavity)`` (the cup is the outer cylinder minus the
        cavity, and inside an intersection ``max`` is exact), with the cavity's exact SDF taken as that
        of the cylinder ``ρ <= R − w`` from the floor ``2H`` up: for points of the cup (``z <= H/2``)
        the nearest point of the unbounded cavity lies below ``H/2``, so the finite one gives the same
        distance."""
        big, w, h, b = self.outer_radius, self.wall_thickness, self.height, self.bottom_thickness
        ri, floor = big - w, -0.5 * h + b
        bottom = sdf3d.cylinder_z_xyz(x, y, z + 0.5 * h - 0.5 * b, big, 0.5 * b)
        wall = sdf3d.tube_z_xyz(x, y, z, ri, big, 0.5 * h)
        outside = jnp.minimum(bottom, wall)
        outer = sdf3d.cylinder_z_xyz(x, y, z, big, 0.5 * h)
        cavity = sdf3d.cylinder_z_xyz(x, y, z - floor - h, ri, h)
        return jnp.where(outside > 0, outside, jnp.maximum(outer, -cavity))

    def meridian(self):
        big, w, h, b = self._v()
        ri, floor = big - w, -h / 2 + b
        return [("segment", (0.0, -h / 2), (big, -h / 2)), ("segment", (big, -h / 2), (big, h / 2)),
                ("segment", (big, h / 2), (ri, h / 2)), ("segment", (ri, h / 2), (ri, floor)),
                ("segment", (ri, floor), (0.0, floor))]

    def boundary_samples(self, spacing):
        """Bottom, outer wall, rim, inner wall and floor revolved from the meridian
        (:func:`~cagejax.shapes3d.base.revolution_samples`): every surface point within ``spacing / 2``."""
        return revolution_samples(self.meridian(), spacing)

    def circumradius(self):
        big, _, h, _ = self._v()
        return math.hypot(big, h / 2)

    def bounds(self):
        big, _, h, _ = self._v()
        return np.array([[-big, -big, -h / 2], [big, big, h / 2]])

    def symmetry(self):
        return ("revolution", False)

    def volume(self):
        big, w, h, b = self._v()
        return math.pi * (big * big * h - (big - w) ** 2 * (h - b))

    def decomposition(self, max_deviation=DEFAULT_DEVIATION):
        """The wall as ``N`` convex sector prisms (:func:`~cagejax.shapes3d.base.sector_meshes`), the
        bottom as a convex regular N-gon prism inscribed in the disc ``ρ <= R`` (same vertex angles):
        deviation ``R (1 − cos(π/N))``, ``N >= 8``."""
        big, w, h, b = self._v()
        n = polygon_count(big, max_deviation)
        geoms = sector_meshes(big - w, big, -h / 2, h / 2, n) + [prism_mesh(big, -h / 2, -h / 2 + b, n)]
        return Decomposition(tuple(geoms), sagitta(big, n))
