"""The 3D shape library. A new shape is one file plus one line in ``SHAPES_3D``."""

from __future__ import annotations

from .base import Decomposition, Shape3D
from .bulb import Bulb
from .cuboid import Cuboid
from .cup import Cup
from .dumbbell import Dumbbell
from .ellipsoid import Ellipsoid
from .hollow_cylinder import HollowCylinder
from .solid_cylinder import SolidCylinder
from .sphere import Sphere
from .torus import Torus

SHAPES_3D: dict[str, type[Shape3D]] = {
    "sphere": Sphere,
    "cuboid": Cuboid,
    "ellipsoid": Ellipsoid,
    "torus": Torus,
    "solid_cylinder": SolidCylinder,
    "hollow_cylinder": HollowCylinder,
    "dumbbell": Dumbbell,
    "bulb": Bulb,
    "cup": Cup,
}

__all__ = ["SHAPES_3D", "Shape3D", "Decomposition", *[c.__name__ for c in SHAPES_3D.values()]]
