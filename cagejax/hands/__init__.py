"""Hand families. A new family is one file plus one line in ``HANDS``."""

from __future__ import annotations

from .base import Hand
from .disc_robots import DiscRobots
from .parallel_gripper import ParallelGripper
from .primitives import Primitives

HANDS: dict[str, type[Hand]] = {
    "disc_robots": DiscRobots,
    "parallel_gripper": ParallelGripper,
    "primitives": Primitives,
}

__all__ = ["HANDS", "Hand", "DiscRobots", "ParallelGripper", "Primitives"]
