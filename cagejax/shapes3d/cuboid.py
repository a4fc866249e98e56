"""``cuboid{size: [sx, sy, sz]}``: the box ``|x| <= sx/2, |y| <= sy/2, |z| <= sz/2``."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf3d
from .base import Decomposition, LengthsParam, Shape3D, box_symmetry, face_grid, pytree_shape


@pytree_shape
class Cuboid(Shape3D):
    half_size: jnp.ndarray   # [3] (m)

    name = "cuboid"
    PARAMS = {"size": LengthsParam("lengths", doc="edge lengths [sx, sy, sz] along x, y, z (m)")}
    SDF_KIND = "exact"

    @classmethod
    def build(cls, size):
        return cls(0.5 * jnp.asarray(size, jnp.float32))

    def _h(self):
        return np.asarray(self.half_size, np.float64)

    def sdf_xyz(self, x, y, z):
        h = self.half_size
        return sdf3d.box_xyz(x, y, z, h[0], h[1], h[2])

    def boundary_samples(self, spacing):
        """A grid on each face with steps at most ``spacing / √2`` along both face axes, edges
        included: every face point within half a cell diagonal, ``spacing / 2``, of a node."""
        h = self._h()
        out = []
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            du, dv = np.zeros(3), np.zeros(3)
            du[j], dv[k] = 2 * h[j], 2 * h[k]
            for s in (-1.0, 1.0):
                o = -h.copy()
                o[i] = s * h[i]
                out.append(face_grid(o, du, dv, spacing))
        return np.unique(np.concatenate(out), axis=0)

    def circumradius(self):
        return float(np.linalg.norm(self._h()))

    def bounds(self):
        h = self._h()
        return np.stack([-h, h])

    def symmetry(self):
        """4 rotations (half turns about x, y, z) if the sides differ; 8 with a square section (the
        four-fold axis is the remaining side's); 24 for a cube. Sides compare exactly as stored
        (float32), the values the SDF uses."""
        return box_symmetry(np.asarray(self.half_size).tolist())

    def volume(self):
        return float(np.prod(2 * self._h()))

    def decomposition(self, max_deviation=None):
        """One box geom: exact."""
        return Decomposition(({"type": "box", "pos": [0.0, 0.0, 0.0], "size": self._h().tolist(),
                               "quat": [1.0, 0.0, 0.0, 0.0]},), 0.0)
