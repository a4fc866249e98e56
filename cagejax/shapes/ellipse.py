"""``ellipse{a, b}``: semi-axis ``a`` along x, ``b`` along y, centred at the origin.

The SDF is the 1-Lipschitz bound :func:`cagejax.geometry.sdf.ellipse_bound` (exact when a = b)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..geometry import sampling, sdf as _sdf
from ..spec import Param
from .base import Shape, pytree_shape


@pytree_shape
class Ellipse(Shape):
    a: jnp.ndarray
    b: jnp.ndarray

    name = "ellipse"
    PARAMS = {"a": Param("length", doc="semi-axis along x (m)"), "b": Param("length", doc="semi-axis along y (m)")}

    @classmethod
    def build(cls, a, b):
        return cls(jnp.float32(a), jnp.float32(b))

    def sdf_xy(self, x, y):
        return _sdf.ellipse_bound_xy(x, y, self.a, self.b)

    def boundary_samples(self, spacing):
        return sampling.ellipse(float(self.a), float(self.b), spacing)

    def circumradius(self):
        return float(max(self.a, self.b))

    def symmetry(self):
        return 0 if float(self.a) == float(self.b) else 2

    def outline(self):
        t = np.linspace(0, 2 * np.pi, 129)[:-1]
        return np.stack([float(self.a) * np.cos(t), float(self.b) * np.sin(t)], 1)

    def mujoco_primitives(self, segments: int = 20):
        """MuJoCo decomposition: one convex polygon of ``segments`` vertices (MJX has no ellipsoid–box
        collision; MJX warns above 20 vertices per face). The vertices lie on the ellipse scaled by ``s = 2/(1 + cos(π/segments))``, so the
        polygon's edges cut inside and its vertices stick out by about the same amount (for a circle,
        exactly ±r(1 − cos(π/n))/(1 + cos(π/n))); the deviation is measured by ``cagejax.sim``."""
        s = 2.0 / (1.0 + np.cos(np.pi / segments))
        t = 2 * np.pi * np.arange(segments) / segments
        v = np.stack([s * float(self.a) * np.cos(t), s * float(self.b) * np.sin(t)], 1)
        return [{"type": "convex", "vertices": v.tolist()}]
