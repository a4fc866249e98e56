"""``disc{radius}``: a disc centred at the origin."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..geometry import sampling, sdf as _sdf
from ..spec import Param
from .base import Shape, pytree_shape


@pytree_shape
class Disc(Shape):
    radius: jnp.ndarray

    name = "disc"
    PARAMS = {"radius": Param("length", doc="radius (m)")}

    @classmethod
    def build(cls, radius):
        return cls(jnp.float32(radius))

    def sdf_xy(self, x, y):
        return _sdf.disc_xy(x, y, self.radius)

    def boundary_samples(self, spacing):
        r = float(self.radius)
        return sampling.ellipse(r, r, spacing)

    def circumradius(self):
        return float(self.radius)

    def symmetry(self):
        return 0

    def outline(self):
        r = float(self.radius)
        t = np.linspace(0, 2 * np.pi, 129)[:-1]
        return np.stack([r * np.cos(t), r * np.sin(t)], 1)

    def mujoco_primitives(self):
        """MuJoCo decomposition: one ``disc`` (a capsule along z in the MJCF; MJX has no cylinder–box
        collision). Exact in the plane."""
        return [{"type": "disc", "center": (0.0, 0.0), "radius": float(self.radius)}]
