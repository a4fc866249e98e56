"""Polygonal shapes: ``polygon{vertices}``, ``triangle{vertices} | triangle{side}``,
``rectangle{width, height}``.

``polygon`` and ``triangle{vertices}`` take their vertices (m) in the object frame as given (either
orientation, simple); ``triangle{side}`` is equilateral with its centroid at the origin and a vertex
towards +y; ``rectangle`` is centred, ``width`` along x."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf as _sdf
from ..spec import Param, ParamError
from .base import PolygonShape, check_simple_polygon, pytree_shape


@pytree_shape
class Polygon(PolygonShape):
    vertices: jnp.ndarray

    name = "polygon"
    PARAMS = {"vertices": Param("points", doc="simple polygon vertices [[x, y], ...] (m)")}

    @classmethod
    def build(cls, vertices, _key="vertices"):
        return cls(jnp.asarray(check_simple_polygon(np.asarray(vertices), _key), jnp.float32))

    @classmethod
    def from_params(cls, params, prefix=""):
        from ..spec import coerce_params
        p = coerce_params(cls.PARAMS, params, prefix)
        return cls.build(p["vertices"], _key=prefix + "vertices")


@pytree_shape
class Triangle(PolygonShape):
    vertices: jnp.ndarray

    name = "triangle"
    PARAMS = {"vertices": Param("points", None, "three vertices [[x, y], ...] (m), or give side"),
              "side": Param("length", None, "side of an equilateral triangle (m), centroid at the origin")}

    @classmethod
    def from_params(cls, params, prefix=""):
        from ..spec import coerce_params
        p = coerce_params(cls.PARAMS, params, prefix)
        if (p["vertices"] is None) == (p["side"] is None):
            raise ParamError(prefix + "side", p["side"], "give exactly one of 'side' and 'vertices'")
        if p["vertices"] is not None:
            if len(p["vertices"]) != 3:
                raise ParamError(prefix + "vertices", p["vertices"], "a triangle has exactly 3 vertices")
            return cls(jnp.asarray(check_simple_polygon(np.asarray(p["vertices"]), prefix + "vertices"), jnp.float32))
        return cls.build(side=p["side"])

    @classmethod
    def build(cls, side):
        r = side / np.sqrt(3.0)  # circumradius of the equilateral triangle
        ang = np.pi / 2 + 2 * np.pi * np.arange(3) / 3
        return cls(jnp.asarray(np.stack([r * np.cos(ang), r * np.sin(ang)], 1), jnp.float32))


@pytree_shape
class Rectangle(PolygonShape):
    vertices: jnp.ndarray

    name = "rectangle"
    PARAMS = {"width": Param("length", doc="extent along x (m)"), "height": Param("length", doc="extent along y (m)")}

    @classmethod
    def build(cls, width, height):
        w, h = width / 2, height / 2
        return cls(jnp.asarray([[-w, -h], [w, -h], [w, h], [-w, h]], jnp.float32))

    def sdf_xy(self, x, y):
        return _sdf.box_xy(x, y, self.vertices[2, 0], self.vertices[2, 1])   # exact; vertices[2] = (w/2, h/2)

    def mujoco_primitives(self):
        """MuJoCo decomposition: one box (exact)."""
        w, h = float(self.vertices[2, 0]), float(self.vertices[2, 1])
        return [{"type": "box", "center": (0.0, 0.0), "half": (w, h)}]
