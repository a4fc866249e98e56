"""Hand families (DESIGN §2). A new family is one file plus one line in ``HANDS``."""

from __future__ import annotations

from .base import Hand
from .disc_robots import DiscRobots
from .parallel_gripper import ParallelGripper

HANDS: dict[str, type[Hand]] = {
    "disc_robots": DiscRobots,
    "parallel_gripper": ParallelGripper,
}

__all__ = ["HANDS", "Hand", "DiscRobots", "ParallelGripper"]
