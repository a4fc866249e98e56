"""``dumbbell{ball_radius, bar_radius, bar_length}``: two balls of ``ball_radius`` centred at
``z = ±bar_length/2`` joined by a bar of ``bar_radius`` along z.

The bar is the capsule of ``bar_radius`` around the segment between the ball centres (its rounded
ends lie inside the balls, so the visible bar is the cylinder ``ρ <= bar_radius`` between the balls,
``bar_length − 2√(ball_radius² − bar_radius²)`` long). The whole dumbbell is balls swept along a
skeleton: two points and a segment. Requires ``bar_radius < ball_radius`` and
``bar_length > 2 ball_radius`` (the balls apart).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from ..geometry.parts3d import Parts3D
from ..spec import Param, ParamError
from .base import Decomposition, Shape3D, pytree_shape, require_less, revolution_samples


@pytree_shape
class Dumbbell(Shape3D):
    ball_radius: jnp.ndarray
    bar_radius: jnp.ndarray
    bar_length: jnp.ndarray

    name = "dumbbell"
    PARAMS = {"ball_radius": Param("length", doc="radius of each ball (m)"),
              "bar_radius": Param("length", doc="radius of the bar, < ball_radius (m)"),
              "bar_length": Param("length", doc="distance between the ball centres, along z, "
                                                "> 2 ball_radius (m)")}
    SDF_KIND = "exact"

    @classmethod
    def validate(cls, values, prefix):
        require_less(values, prefix, "bar_radius", "ball_radius")
        if not values["bar_length"] > 2 * values["ball_radius"]:
            raise ParamError(prefix + "bar_length", values["bar_length"],
                             f"must exceed 2 * ball_radius ({2 * values['ball_radius']:g} m): the balls "
                             "must not touch")

    @classmethod
    def build(cls, ball_radius, bar_radius, bar_length):
        return cls(jnp.float32(ball_radius), jnp.float32(bar_radius), jnp.float32(bar_length))

    def _v(self):
        return float(self.ball_radius), float(self.bar_radius), float(self.bar_length)

    def sdf_xyz(self, x, y, z):
        """Exact. Outside, the ``min`` of the two balls' and the bar capsule's exact SDFs (the union's
        distance). Inside, minus the distance to the boundary, computed in the meridian half-plane
        ``(ρ, z)`` (:func:`~cagejax.geometry.sdf3d.segment_distance_2d`) to its three pieces: each
        ball's visible arc (the points of the ball's circle at polar angles not hidden by the bar; a
        point whose direction from the centre falls in the hidden range is nearest to the arc's end
        ``(r, ±(L/2 − √(R² − r²)))``) and the bar's side segment ``ρ = r`` between those ends."""
        big, r, length = self.ball_radius, self.bar_radius, self.bar_length
        h = 0.5 * length
        balls = jnp.minimum(sdf3d.sphere_xyz(x, y, z - h, big), sdf3d.sphere_xyz(x, y, z + h, big))
        bar = sdf3d.norm3(x, y, z - jnp.clip(z, -h, h)) - r
        outside = jnp.minimum(balls, bar)
        rho = sdf3d.norm2(x, y)
        s = jnp.sqrt(big * big - r * r)
        end = h - s                                  # the bar meets the balls at z = ±end, ρ = r
        du = sdf3d.norm2(rho, z - h)                 # from the upper centre
        dl = sdf3d.norm2(rho, z + h)
        upper = jnp.where(z - h >= -(s / big) * du, jnp.abs(du - big), sdf3d.norm2(rho - r, z - end))
        lower = jnp.where(z + h <= (s / big) * dl, jnp.abs(dl - big), sdf3d.norm2(rho - r, z + end))
        side = sdf3d.segment_distance_2d(rho, z, r, -end, r, end)
        depth = jnp.minimum(jnp.minimum(upper, lower), side)
        return jnp.where(outside > 0, outside, -depth)

    def meridian(self):
        big, r, length = self._v()
        h, a, s = length / 2, math.acos(r / big), math.sqrt(big * big - r * r)
        return [("arc", (0.0, h), big, -a, math.pi / 2), ("segment", (r, -h + s), (r, h - s)),
                ("arc", (0.0, -h), big, -math.pi / 2, a)]

    def boundary_samples(self, spacing):
        """The balls' visible parts and the bar's side revolved from the meridian
        (:func:`~cagejax.shapes3d.base.revolution_samples`): every surface point within ``spacing / 2``."""
        return revolution_samples(self.meridian(), spacing)

    def skeleton(self):
        """Exactly the dumbbell: the two centres with the ball radius, the segment with the bar radius."""
        big, r, length = self._v()
        h = length / 2
        return Parts3D.make(spheres=[[0.0, 0.0, h, big], [0.0, 0.0, -h, big]],
                            capsules=[[0.0, 0.0, -h, 0.0, 0.0, h, r]])

    def circumradius(self):
        big, _, length = self._v()
        return length / 2 + big

    def bounds(self):
        big, _, length = self._v()
        return np.array([[-big, -big, -length / 2 - big], [big, big, length / 2 + big]])

    def symmetry(self):
        return ("revolution", True)

    def volume(self):
        """Two balls plus the bar outside them, ``∫₀^r 2πρ (L − 2√(R² − ρ²)) dρ``."""
        big, r, length = self._v()
        return (8 / 3 * math.pi * big ** 3 + math.pi * r * r * length
                - 4 / 3 * math.pi * (big ** 3 - (big * big - r * r) ** 1.5))

    def decomposition(self, max_deviation=None):
        """Two spheres and a capsule: exact."""
        big, r, length = self._v()
        h = length / 2
        return Decomposition(({"type": "sphere", "pos": [0.0, 0.0, h], "size": [big]},
                              {"type": "sphere", "pos": [0.0, 0.0, -h], "size": [big]},
                              {"type": "capsule", "fromto": [0.0, 0.0, -h, 0.0, 0.0, h], "size": [r]}), 0.0)
