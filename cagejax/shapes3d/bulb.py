"""``bulb{ball_radius, neck_radius, neck_length}``: a ball with a cylindrical neck along +z.

Geometry: the ball of ``ball_radius`` (R) centred at ``z_c = −neck_length/2``, united with the solid
cylinder ``ρ <= neck_radius`` (r < R) from the ball's centre up to a flat top at ``neck_length`` (ℓ)
above the ball's top pole, ``z = z_c + R + ℓ = R + ℓ/2``. So ``neck_length`` is how far the neck
reaches beyond the ball; its side leaves the ball at ``z_c + √(R² − r²)``. The origin is the
bounding-box centre (the box spans ``z`` from ``−R − ℓ/2`` to ``R + ℓ/2``). Symmetric about z, not
about z = 0.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from ..spec import Param
from .base import (DEFAULT_DEVIATION, Decomposition, Shape3D, polygon_count, prism_mesh, pytree_shape,
                   require_less, revolution_samples, sagitta)


@pytree_shape
class Bulb(Shape3D):
    ball_radius: jnp.ndarray
    neck_radius: jnp.ndarray
    neck_length: jnp.ndarray

    name = "bulb"
    PARAMS = {"ball_radius": Param("length", doc="radius of the ball (m)"),
              "neck_radius": Param("length", doc="radius of the cylindrical neck, < ball_radius (m)"),
              "neck_length": Param("length", doc="how far the neck's flat top lies above the ball's top "
                                                 "pole (m)")}
    SDF_KIND = "exact"

    @classmethod
    def validate(cls, values, prefix):
        require_less(values, prefix, "neck_radius", "ball_radius")

    @classmethod
    def build(cls, ball_radius, neck_radius, neck_length):
        return cls(jnp.float32(ball_radius), jnp.float32(neck_radius), jnp.float32(neck_length))

    def _v(self):
        return float(self.ball_radius), float(self.neck_radius), float(self.neck_length)

    def sdf_xyz(self, x, y, z):
        """Exact. Outside, the ``min`` of the ball's and the neck cylinder's exact SDFs (the union's
        distance). Inside, minus the distance to the boundary in the meridian half-plane ``(ρ, z)``
        (:func:`~cagejax.geometry.sdf3d.segment_distance_2d`): the ball's visible arc (polar angles
        below the neck; a direction above it is nearest to the arc's end ``(r, z_c + √(R² − r²))``), the
        neck's side ``ρ = r`` and its top ``z = R + ℓ/2``."""
        big, r, ell = self.ball_radius, self.neck_radius, self.neck_length
        zc, top = -0.5 * ell, big + 0.5 * ell
        ball = sdf3d.sphere_xyz(x, y, z - zc, big)
        # neck: z from zc to top, i.e. centred at big/2 with half height (big + ell)/2
        neck = sdf3d.cylinder_z_xyz(x, y, z - 0.5 * big, r, 0.5 * (big + ell))
        outside = jnp.minimum(ball, neck)
        rho = sdf3d.norm2(x, y)
        s = jnp.sqrt(big * big - r * r)
        dc = sdf3d.norm2(rho, z - zc)
        arc = jnp.where(z - zc <= (s / big) * dc, jnp.abs(dc - big), sdf3d.norm2(rho - r, z - zc - s))
        side = sdf3d.segment_distance_2d(rho, z, r, zc + s, r, top)
        lid = sdf3d.segment_distance_2d(rho, z, 0.0, top, r, top)
        depth = jnp.minimum(jnp.minimum(arc, side), lid)
        return jnp.where(outside > 0, outside, -depth)

    def meridian(self):
        big, r, ell = self._v()
        zc, top = -ell / 2, big + ell / 2
        return [("arc", (0.0, zc), big, -math.pi / 2, math.acos(r / big)),
                ("segment", (r, zc + math.sqrt(big * big - r * r)), (r, top)),
                ("segment", (r, top), (0.0, top))]

    def boundary_samples(self, spacing):
        """The ball outside the neck, the neck's side and top revolved from the meridian
        (:func:`~cagejax.shapes3d.base.revolution_samples`): every surface point within ``spacing / 2``."""
        return revolution_samples(self.meridian(), spacing)

    def circumradius(self):
        """The neck top's rim, ``√(r² + (R + ℓ/2)²)`` (the ball's farthest point, its bottom pole, is at
        ``R + ℓ/2``)."""
        big, r, ell = self._v()
        return math.hypot(r, big + ell / 2)

    def bounds(self):
        big, _, ell = self._v()
        return np.array([[-big, -big, -big - ell / 2], [big, big, big + ell / 2]])

    def symmetry(self):
        return ("revolution", False)

    def volume(self):
        """The ball plus the neck outside it, ``∫₀^r 2πρ (R + ℓ − √(R² − ρ²)) dρ``."""
        big, r, ell = self._v()
        return (4 / 3 * math.pi * big ** 3 + math.pi * r * r * (big + ell)
                - 2 / 3 * math.pi * (big ** 3 - (big * big - r * r) ** 1.5))

    def decomposition(self, max_deviation=DEFAULT_DEVIATION):
        """A sphere and the neck as a convex regular N-gon prism inscribed in it (from the ball's centre
        to the top): deviation ``r (1 − cos(π/N))``, ``N >= 8``."""
        big, r, ell = self._v()
        n = polygon_count(r, max_deviation)
        return Decomposition(({"type": "sphere", "pos": [0.0, 0.0, -ell / 2], "size": [big]},
                              prism_mesh(r, -ell / 2, big + ell / 2, n)), sagitta(r, n))
