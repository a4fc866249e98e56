"""The shape library (docs/contracts.md). A new shape is one file plus one line in ``SHAPES``."""

from __future__ import annotations

from .bars import Cross, HShape, LShape, TShape, UShape
from .base import Shape
from .disc import Disc
from .ellipse import Ellipse
from .polygon import Polygon, Rectangle, Triangle

SHAPES: dict[str, type[Shape]] = {
    "disc": Disc,
    "ellipse": Ellipse,
    "rectangle": Rectangle,
    "triangle": Triangle,
    "polygon": Polygon,
    "cross": Cross,
    "H": HShape,
    "L": LShape,
    "T": TShape,
    "U": UShape,
}

__all__ = ["SHAPES", "Shape", *[c.__name__ for c in SHAPES.values()]]
