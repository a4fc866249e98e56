"""Bar shapes ``cross``, ``H``, ``L``, ``T``, ``U`` (docs/contracts.md): unions of axis-aligned bars of
``thickness`` t in the box ``[-s/2, s/2]²`` (``size`` s), origin at the box centre.

Each stores its bars (for the SDF: the union of exact box SDFs, exact outside and a bound inside,
cheaper than the outline's polygon SDF) and the simple polygon outlining the union (for boundary
samples, symmetry and drawings)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..geometry import sdf as _sdf
from ..spec import Param, ParamError, coerce_params
from .base import PolygonShape, pytree_shape

_PARAMS = {"size": Param("length", doc="overall extent s of the bounding square (m)"),
           "thickness": Param("length", doc="bar thickness t (m)")}


def _outline(kind: str, s: float, t: float):
    a, b = s / 2, t / 2
    if kind == "cross":
        return [(a, -b), (a, b), (b, b), (b, a), (-b, a), (-b, b), (-a, b), (-a, -b), (-b, -b), (-b, -a),
                (b, -a), (b, -b)]
    if kind == "H":
        return [(-a, -a), (-a + t, -a), (-a + t, -b), (a - t, -b), (a - t, -a), (a, -a), (a, a), (a - t, a),
                (a - t, b), (-a + t, b), (-a + t, a), (-a, a)]
    if kind == "T":
        return [(-b, -a), (b, -a), (b, a - t), (a, a - t), (a, a), (-a, a), (-a, a - t), (-b, a - t)]
    if kind == "L":
        return [(-a, -a), (a, -a), (a, -a + t), (-a + t, -a + t), (-a + t, a), (-a, a)]
    if kind == "U":
        return [(-a, -a), (a, -a), (a, a), (a - t, a), (a - t, -a + t), (-a + t, -a + t), (-a + t, a), (-a, a)]
    raise KeyError(kind)


def _bars(kind: str, s: float, t: float):
    """Rows (centre x, centre y, half width, half height) of the bars."""
    a, b = s / 2, t / 2
    left, right = (-a + b, 0.0, b, a), (a - b, 0.0, b, a)
    horizontal = (0.0, 0.0, a, b)
    vertical = (0.0, 0.0, b, a)
    top, bottom = (0.0, a - b, a, b), (0.0, -a + b, a, b)
    return {"cross": [horizontal, vertical], "H": [left, right, horizontal], "T": [top, vertical],
            "L": [left, bottom], "U": [left, right, bottom]}[kind]


# thickness limits: the bars must stay separate where the letter has a gap
_MAX_RATIO = {"cross": 1.0, "H": 0.5, "T": 1.0, "L": 1.0, "U": 0.5}


def _make(kind: str):
    @pytree_shape
    class Bar(PolygonShape):
        vertices: jnp.ndarray
        bars: jnp.ndarray

        name = kind
        PARAMS = _PARAMS

        @classmethod
        def from_params(cls, params, prefix=""):
            p = coerce_params(cls.PARAMS, params, prefix)
            if not p["thickness"] < _MAX_RATIO[kind] * p["size"]:
                lim = "size" if _MAX_RATIO[kind] == 1.0 else "size/2"
                raise ParamError(prefix + "thickness", p["thickness"], f"must be less than {lim} for a {kind}")
            return cls.build(**p)

        @classmethod
        def build(cls, size, thickness):
            return cls(jnp.asarray(_outline(kind, size, thickness), jnp.float32),
                       jnp.asarray(_bars(kind, size, thickness), jnp.float32))

        def sdf_xy(self, x, y):
            b = self.bars
            val = _sdf.box_xy(x - b[0, 0], y - b[0, 1], b[0, 2], b[0, 3])
            for k in range(1, b.shape[0]):
                val = jnp.minimum(val, _sdf.box_xy(x - b[k, 0], y - b[k, 1], b[k, 2], b[k, 3]))
            return val

        def mujoco_primitives(self):
            """MuJoCo decomposition (docs/contracts.md): the bars themselves, ``{'type': 'box', 'center': (x, y),
            'half': (hx, hy)}`` in m; exact (deviation 0)."""
            return [{"type": "box", "center": (float(r[0]), float(r[1])), "half": (float(r[2]), float(r[3]))}
                    for r in np.asarray(self.bars, np.float64)]

    Bar.__name__ = Bar.__qualname__ = f"{kind.capitalize() if kind == 'cross' else kind}Shape"
    Bar.__doc__ = f"``{kind}{{size, thickness}}``: see the module docstring."
    return Bar


Cross = _make("cross")
HShape = _make("H")
LShape = _make("L")
TShape = _make("T")
UShape = _make("U")
