"""3D hand families. A new family is one file plus one line in ``HANDS_3D``."""

from __future__ import annotations

from .base import Hand3D
from .finger_hand import FingerHand
from .primitives import Primitives3D
from .u_gripper import UGripper

HANDS_3D: dict[str, type[Hand3D]] = {
    "finger_hand": FingerHand,
    "u_gripper": UGripper,
    "primitives": Primitives3D,
}

__all__ = ["HANDS_3D", "Hand3D", "FingerHand", "UGripper", "Primitives3D"]
