"""Pose spaces of the object: planar and spatial rigid motions, the motion bound of a cell of poses, cells
of rotations (the angle in 2D; the quaternion cube for SO(3); the cube-sphere for axis directions) and
their reduction by the object's symmetry. :mod:`cagejax.poses.quaternion` holds the unit-quaternion arithmetic
(``w x y z``) once, for NumPy and jax.numpy alike; the ``quat_*`` functions here are its jax.numpy form."""

from . import quaternion
from .motion import motion_bound, rotation_factor
from .se2 import SE2, AngleCells
from .se3 import (
    SE3,
    quat_angle,
    quat_conjugate,
    quat_from_axis_angle,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_to_matrix,
    rotation_between,
    rotation_from_z,
)
from .so3_cells import RADIUS_MARGIN, CubeSurfaceCells, direction_cells, rotation_cells, uniform_covering_figure
from .symmetry import SymmetryZones, cuboid_symmetry, generate_group, rotation_distance

__all__ = [
    "quaternion", "SE2", "SE3", "AngleCells", "CubeSurfaceCells", "SymmetryZones", "RADIUS_MARGIN",
    "motion_bound", "rotation_factor", "rotation_cells", "direction_cells", "uniform_covering_figure",
    "cuboid_symmetry", "generate_group", "rotation_distance",
    "quat_angle", "quat_conjugate", "quat_from_axis_angle", "quat_multiply", "quat_normalize",
    "quat_rotate", "quat_to_matrix", "rotation_between", "rotation_from_z",
]
