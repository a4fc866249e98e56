"""``finger_hand`` (paper IV-A): a flat disc palm with two or three identical two-joint fingers.

Hand frame: the palm is a disc of radius ``palm_radius`` on the z axis, ``palm_thickness`` thick, its top
face on ``z = 0``. ``fingers`` identical fingers stand on it with circular symmetry: finger ``i``'s base
is at ``base_radius · e_r(φ_i)``, ``φ_i = 2πi/fingers`` (finger 0 on +x), ``e_r(φ) = (cos φ, sin φ, 0)``.

Each finger is three cuboid links (``link_lengths`` = [L1, L2, L3]; cross-section ``link_width`` along
the joint axis × ``link_depth`` in the finger's plane). Link 1 stands fixed and upright on the palm, from
the base up to joint 1 at height L1; link 2 runs from joint 1 to joint 2, link 3 from joint 2 to the
fingertip. The joints lie on the links' centre lines and their axes are tangent to the base circle,
``t = (−sin φ, cos φ, 0)``. A link at cumulative angle ``α`` points along
``cos α · z − sin α · e_r``: angle 0 is straight up, positive angles curl the finger towards the hand's
axis. Link 2 is at ``α = theta1``, link 3 at ``α = theta1 + theta2`` (every finger's first joints share
``theta1``, every second joint ``theta2``, as in the paper). In its own frame (``quat`` of the box row)
a link's x axis is ``cos α · e_r + sin α · z`` (depth), its y axis ``t`` (width), its z axis the link
direction; its quaternion is ``q_z(φ) ⊗ q_{−y}(α)``.

Soft parts: the paper's fingers are covered with urethane foam forming a cylinder around each link
("to each of the finger links"), so every one of the three links carries a soft cylinder of radius
``soft_radius`` coaxial with it, over the link's length. The cylinder contains the link's centre line;
if ``soft_radius`` exceeds the cross-section's half-diagonal ``√(link_width² + link_depth²)/2`` the foam
wraps the whole link, otherwise the link's edges stick through the foam (allowed: the rigid edges then
touch first). ``soft_radius = 0`` removes the foam. An optional palm pad ``palm_pad_thickness`` covers
the palm's top face; like the 2D pads it runs back through the palm, so its SDF measures depth from its
free face. No self-collision check is made: with large angles the fingers may overlap each other or
dip into the palm (the parts are then simply a union).

Defaults (m) are those of a hand like the paper's, whose finger joints are RC servos (about
36 × 20 × 25 mm): links 4.5, 4.5 and 3.5 cm long with a 2 × 2 cm section, foam cylinders 1.6 cm in
radius (6 mm of foam on the faces, 2 mm over the edges), bases on a 4 cm circle of a palm 6 cm in
radius and 1 cm thick; three fingers. Swept: ``theta1``, ``theta2`` (rad, each in [−π/2, π]).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..geometry.parts3d import Parts3D
from ..spec import Param, ParamError
from .base import Hand3D, LengthsParam, pytree_hand

ANGLE_RANGE = (-math.pi / 2, math.pi)   # allowed joint angles (rad): back-bent by 90° to folded flat


@pytree_hand(static=("fingers",))
class FingerHand(Hand3D):
    fingers: int
    theta1: jnp.ndarray
    theta2: jnp.ndarray
    link_lengths: jnp.ndarray
    link_width: jnp.ndarray
    link_depth: jnp.ndarray
    soft_radius: jnp.ndarray
    base_radius: jnp.ndarray
    palm_radius: jnp.ndarray
    palm_thickness: jnp.ndarray
    palm_pad_thickness: jnp.ndarray

    name = "finger_hand"
    SOFT_THICKNESS = "soft_radius"      # the foam cylinders' radius bounds their squeeze
    STATIC = ("fingers",)
    PARAMS = {
        "fingers": Param("count", 3, "number of fingers (2 or 3)", minimum=2),
        "theta1": Param("angle", doc="first joint angle of every finger (rad; 0 = link 2 straight up, "
                                     "positive = curling towards the axis; in [-pi/2, pi])"),
        "theta2": Param("angle", doc="second joint angle of every finger (rad, relative to link 2; in [-pi/2, pi])"),
        "link_lengths": LengthsParam("lengths", (0.045, 0.045, 0.035), "lengths of links 1, 2, 3 (m)"),
        "link_width": Param("length", 0.02, "link cross-section along the joint axis (m)"),
        "link_depth": Param("length", 0.02, "link cross-section in the finger's plane (m)"),
        "soft_radius": Param("nonneg_length", 0.016, "radius of the foam cylinder around each link (m)"),
        "base_radius": Param("length", 0.04, "radius of the circle of finger bases on the palm (m)"),
        "palm_radius": Param("length", 0.06, "palm disc radius (m)"),
        "palm_thickness": Param("length", 0.01, "palm thickness below z = 0 (m)"),
        "palm_pad_thickness": Param("nonneg_length", 0.0, "soft pad thickness on the palm's top face (m)"),
    }

    def check(self, prefix: str = "") -> None:
        v = self.value
        if self.fingers not in (2, 3):
            raise ParamError(prefix + "fingers", self.fingers, "must be 2 or 3")
        lo, hi = ANGLE_RANGE
        for key in ("theta1", "theta2"):      # compared in float32, as stored: theta = pi is allowed
            if not np.float32(lo) <= np.asarray(getattr(self, key), np.float32) <= np.float32(hi):
                raise ParamError(prefix + key, v(key), f"must be an angle in [-pi/2, pi] = [{lo:.6g}, {hi:.6g}] rad")
        reach = v("base_radius") + v("link_depth") / 2
        if not reach <= v("palm_radius"):
            raise ParamError(prefix + "palm_radius", v("palm_radius"),
                             f"must be at least base_radius + link_depth/2 = {reach:g} (the fingers stand on the palm)")
        first = v("link_lengths")[0]
        if not v("palm_pad_thickness") < first:
            raise ParamError(prefix + "palm_pad_thickness", v("palm_pad_thickness"),
                             f"must be less than link_lengths[0] = {first:g}")

    # --- kinematics (pure jnp) ---------------------------------------------------------------------

    def finger_angles(self) -> jnp.ndarray:
        """``[fingers]``: the azimuth ``φ_i`` of each finger's base (rad)."""
        return 2 * jnp.pi * jnp.arange(self.fingers) / self.fingers

    def link_axes(self) -> tuple[jnp.ndarray, jnp.ndarray]:
        """``(start, end)``, each ``[fingers, 3, 3]``: the end points of every link's centre line
        (finger, link, xyz); ``end[:, 2]`` are the fingertips, ``start[:, 1]``/``start[:, 2]`` the joints."""
        phi = self.finger_angles()
        e_r = jnp.stack([jnp.cos(phi), jnp.sin(phi), jnp.zeros_like(phi)], -1)       # [F, 3]
        up = jnp.array([0.0, 0.0, 1.0])
        alpha = self._link_angles()                                                  # [3]
        d = jnp.cos(alpha)[None, :, None] * up - jnp.sin(alpha)[None, :, None] * e_r[:, None, :]
        steps = self.link_lengths[None, :, None] * d                                 # [F, 3, 3]
        base = self.base_radius * e_r
        ends = base[:, None, :] + jnp.cumsum(steps, axis=1)
        starts = jnp.concatenate([base[:, None, :], ends[:, :2]], axis=1)
        return starts, ends

    def _link_angles(self) -> jnp.ndarray:
        z = jnp.zeros_like(self.theta1)
        return jnp.stack([z, self.theta1, self.theta1 + self.theta2])

    def link_quaternions(self) -> jnp.ndarray:
        """``[fingers, 3, 4]``: each link's box frame as a unit quaternion ``q_z(φ) ⊗ q_{−y}(α)``
        (``w x y z``), in closed form."""
        cp, sp = jnp.cos(self.finger_angles() / 2)[:, None], jnp.sin(self.finger_angles() / 2)[:, None]
        alpha = self._link_angles()
        ca, sa = jnp.cos(alpha / 2)[None, :], jnp.sin(alpha / 2)[None, :]
        return jnp.stack([cp * ca, sp * sa, -cp * sa, sp * ca], -1)

    # --- parts -------------------------------------------------------------------------------------

    def _palm(self, top) -> jnp.ndarray:
        z = jnp.zeros_like(self.palm_radius)
        return jnp.stack([z, z, -self.palm_thickness, z, z, top, self.palm_radius])

    def rigid_parts(self) -> Parts3D:
        """The palm (one cylinder from ``z = −palm_thickness`` to 0) and ``3·fingers`` link boxes, finger
        by finger (row ``3i + k`` is finger ``i``'s link ``k + 1``)."""
        starts, ends = self.link_axes()
        centres = (starts + ends) / 2
        half = jnp.stack([jnp.broadcast_to(self.link_depth / 2, (3,)), jnp.broadcast_to(self.link_width / 2, (3,)),
                          self.link_lengths / 2], -1)                                 # [3, 3]
        half = jnp.broadcast_to(half, centres.shape)
        boxes = jnp.concatenate([centres, half, self.link_quaternions()], -1).reshape(-1, 10)
        return Parts3D.make(boxes=boxes, cylinders=self._palm(jnp.zeros_like(self.palm_radius))[None])

    def soft_parts(self) -> Parts3D:
        """A foam cylinder of radius ``soft_radius`` along each link's centre line (row ``3i + k`` as for
        the boxes), then the palm pad (a cylinder from the palm's bottom to ``z = palm_pad_thickness``)."""
        starts, ends = self.link_axes()
        n = 3 * self.fingers
        r = jnp.broadcast_to(self.soft_radius, (n, 1))
        links = jnp.concatenate([starts.reshape(n, 3), ends.reshape(n, 3), r], -1)
        rows = jnp.concatenate([links, self._palm(self.palm_pad_thickness)[None]], 0)
        active = jnp.concatenate([jnp.broadcast_to(self.soft_radius > 0, (n,)), (self.palm_pad_thickness > 0)[None]])
        return Parts3D.make(cylinders=rows, cylinder_active=active)
