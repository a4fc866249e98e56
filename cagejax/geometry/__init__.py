"""2D geometry: SDF primitives and combinators, hand parts, boundary sampling."""

from . import sdf, sampling
from .parts import Parts

__all__ = ["sdf", "sampling", "Parts"]
