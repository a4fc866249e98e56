"""``disc_robots`` (paper III-A): mobile robots with foam rings around an object.

``count`` robots of radius ``robot_radius`` (rigid), each ringed by foam ``soft_thickness`` thick;
robot ``i`` is centred at ``spread · (cos φ_i, sin φ_i)``, ``φ_i = phase + 2πi/count``. Hand frame:
origin at the formation centre. Defaults are those of iRobot Create robots (diameter 0.34 m) with a
3 cm urethane foam ring, as in the paper's experiments. Swept: ``spread``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ..geometry import Parts
from ..spec import Param
from .base import Hand, pytree_hand


@pytree_hand(static=("count",))
class DiscRobots(Hand):
    count: int
    robot_radius: jnp.ndarray
    soft_thickness: jnp.ndarray
    spread: jnp.ndarray
    phase: jnp.ndarray

    name = "disc_robots"
    SOFT_THICKNESS = "soft_thickness"     # the parameter cagejax.minimum_soft_thickness searches
    STATIC = ("count",)
    PARAMS = {
        "count": Param("count", 3, "number of robots", minimum=2),
        "robot_radius": Param("length", 0.17, "radius of each robot's rigid body (m)"),
        "soft_thickness": Param("nonneg_length", 0.03, "thickness of the foam ring around each robot (m)"),
        "spread": Param("length", doc="distance of each robot centre from the hand origin (m)"),
        "phase": Param("angle", math.pi / 2, "angle of robot 0 (rad)"),
    }

    def _centres(self):
        phi = self.phase + 2 * jnp.pi * jnp.arange(self.count) / self.count
        return self.spread * jnp.stack([jnp.cos(phi), jnp.sin(phi)], 1)

    def rigid_parts(self) -> Parts:
        c = self._centres()
        return Parts.make(discs=jnp.concatenate([c, jnp.broadcast_to(self.robot_radius, (self.count, 1))], 1))

    def soft_parts(self) -> Parts:
        """Each robot with its foam ring, as one disc of radius ``robot_radius + soft_thickness`` (the
        ring's union with the robot), so SDF depths count from the foam's free surface."""
        c = self._centres()
        r = jnp.broadcast_to(self.robot_radius + self.soft_thickness, (self.count, 1))
        return Parts.make(discs=jnp.concatenate([c, r], 1),
                          disc_active=jnp.broadcast_to(self.soft_thickness > 0, (self.count,)))

    def mujoco_layout(self, open_factor: float) -> dict:
        """The MJCF layout (docs/contracts.md) from the same parameters as the SDF parts (m, hand frame): each
        robot is a body (3.6 kg, an iRobot Create) on slide joints x and y driven by position actuators,
        its frame at its centre; parts are a rigid ``robot_radius`` disc and the REAL foam ring as a
        soft disc of radius ``robot_radius + soft_thickness`` around it (the soft geom is the ring's
        outer extent; the rigid disc inside stops deeper penetration). Discs are ``(cx, cy, r, soft)``.
        ``open``: each robot starts ``open_factor`` times further from the formation centre. The robots
        and the object stand on a floor with friction (``floor: True``).
        """
        v = self.value
        r, t = v("robot_radius"), v("soft_thickness")
        centres = [tuple(float(c) for c in row) for row in self._centres().tolist()]
        anchors = []
        for i, c in enumerate(centres):
            parts = [(0.0, 0.0, r, False)] + ([(0.0, 0.0, r + t, True)] if t > 0 else [])
            anchors.append({"name": f"robot{i}", "pos": c, "mass": 3.6, "parts": parts,
                            "open": ((open_factor - 1.0) * c[0], (open_factor - 1.0) * c[1])})
        return {"anchors": anchors, "fingers": [], "soft_thickness": t, "floor": True}
