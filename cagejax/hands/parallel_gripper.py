"""``parallel_gripper`` (paper III-B): a planar two-finger gripper with tips and foam pads.

Hand frame: palm top face on ``y = 0``, fingers along +y, symmetric about ``x = 0``. The palm spans
``|x| <= width/2 + finger_thickness``, ``-palm_thickness <= y <= 0``. Each finger is a rigid bar with its
inner face at ``x = ±width/2``, ``finger_thickness`` wide, from ``y = 0`` to ``finger_length``; at its top a
rigid tip reaches ``tip_length`` inwards and is ``tip_thickness`` high. Soft pads ``pad_thickness`` thick
cover each finger's inner face from the palm up to the tip; an optional palm pad
(``palm_pad_thickness``) covers the palm between the fingers. The pocket is ``|x| < width/2``,
``0 < y < finger_length - tip_thickness``; the gap between the tips is ``width - 2 tip_length``.
Defaults (m) are those of a small lab gripper: fingers 6 cm long and 1 cm thick, 8 mm tips, 5 mm
pads. Swept: ``width``. A zero ``tip_length`` or pad thickness removes that part.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..geometry import Parts
from ..spec import Param, ParamError
from .base import Hand, pytree_hand


@pytree_hand()
class ParallelGripper(Hand):
    width: jnp.ndarray
    finger_length: jnp.ndarray
    finger_thickness: jnp.ndarray
    palm_thickness: jnp.ndarray
    tip_length: jnp.ndarray
    tip_thickness: jnp.ndarray
    pad_thickness: jnp.ndarray
    palm_pad_thickness: jnp.ndarray

    name = "parallel_gripper"
    SOFT_THICKNESS = "pad_thickness"      # the parameter cagejax.minimum_soft_thickness searches
    PARAMS = {
        "width": Param("length", doc="distance between the fingers' inner faces (m)"),
        "finger_length": Param("length", 0.06, "finger length from the palm's top face (m)"),
        "finger_thickness": Param("length", 0.01, "finger bar thickness along x (m)"),
        "palm_thickness": Param("length", 0.01, "palm depth below y = 0 (m)"),
        "tip_length": Param("nonneg_length", 0.008, "inward reach of each tip from the inner face (m)"),
        "tip_thickness": Param("length", 0.006, "tip height along y (m)"),
        "pad_thickness": Param("nonneg_length", 0.005, "soft pad thickness on each finger (m)"),
        "palm_pad_thickness": Param("nonneg_length", 0.0, "soft pad thickness on the palm (m)"),
    }

    def check(self, prefix: str = "") -> None:
        v = self.value
        w, pocket = v("width"), v("finger_length") - v("tip_thickness")
        for key, limit, text in (("tip_length", w / 2, "width/2"), ("pad_thickness", w / 2, "width/2"),
                                 ("tip_thickness", v("finger_length"), "finger_length"),
                                 ("palm_pad_thickness", pocket, "finger_length - tip_thickness")):
            if not v(key) < limit:
                raise ParamError(prefix + key, v(key), f"must be less than {text} = {limit:g}")

    def rigid_parts(self) -> Parts:
        w2, ft, L = self.width / 2, self.finger_thickness, self.finger_length
        pt, tl, tt = self.palm_thickness, self.tip_length, self.tip_thickness
        z = jnp.zeros_like(w2)
        rows = [
            [z, -pt / 2, w2 + ft, pt / 2],                   # palm
            [w2 + ft / 2, L / 2, ft / 2, L / 2],             # right finger
            [-w2 - ft / 2, L / 2, ft / 2, L / 2],            # left finger
            [w2 - tl / 2, L - tt / 2, tl / 2, tt / 2],       # right tip
            [-w2 + tl / 2, L - tt / 2, tl / 2, tt / 2],      # left tip
        ]
        return Parts.make(boxes=jnp.stack([jnp.stack(r) for r in rows]))

    def soft_parts(self) -> Parts:
        """The pads, each extended backwards through the rigid part it is glued to: the union with
        the rigid parts (``A'``) is unchanged, but a pad's SDF then measures depth from its free face,
        which makes ``deformation_depth`` the squeeze of the pad."""
        w2, L, tt = self.width / 2, self.finger_length, self.tip_thickness
        p, pp = self.pad_thickness, self.palm_pad_thickness
        ft, pt = self.finger_thickness, self.palm_thickness
        h = (L - tt) / 2
        z = jnp.zeros_like(w2)
        rows = [
            [w2 + (ft - p) / 2, h, (p + ft) / 2, h],      # right pad (+ backing)
            [-w2 - (ft - p) / 2, h, (p + ft) / 2, h],     # left pad (+ backing)
            [z, (pp - pt) / 2, w2, (pp + pt) / 2],        # palm pad (+ backing)
        ]
        active = jnp.stack([p > 0, p > 0, pp > 0])
        return Parts.make(boxes=jnp.stack([jnp.stack(r) for r in rows]), box_active=active)

    def mujoco_layout(self, open_factor: float) -> dict:
        """The MJCF layout (docs/contracts.md) from the same parameters as the SDF parts, in the hand frame (m):

        - ``base``: the palm (and the palm pad), on slide joints x and y driven by position actuators
          (the protocol moves the whole hand through it), 0.2 kg;
        - ``finger_r`` / ``finger_l``: each a body with its frame on the finger's inner face at
          ``x = ±width/2`` on a slide-x joint relative to the base (position actuator; 0.2 kg with its carriage),
          carrying the finger bar, the tip and the REAL pad: ``pad_thickness`` thick on the inner face
          from the palm (y = 0) to the tip (y = finger_length − tip_thickness). (The SDF's pads run
          back through the bar; the union with the rigid parts is the same.)

        ``open`` gives each joint's open offset: the fingers start ``(open_factor − 1)·width/2`` wider
        on each side; 0 is the candidate's closed position. Parts are ``(cx, cy, hx, hy, soft)`` boxes
        in the body frame.
        """
        v = self.value
        w2, ft, L = v("width") / 2, v("finger_thickness"), v("finger_length")
        pt, tl, tt = v("palm_thickness"), v("tip_length"), v("tip_thickness")
        p, pp = v("pad_thickness"), v("palm_pad_thickness")
        palm = [(0.0, -pt / 2, w2 + ft, pt / 2, False)]
        if pp > 0:
            palm.append((0.0, pp / 2, w2 - p, pp / 2, True))

        def finger(s):                    # s = +1 right, −1 left; body frame on the inner face
            parts = [(s * ft / 2, L / 2, ft / 2, L / 2, False)]
            if tl > 0:
                parts.append((-s * tl / 2, L - tt / 2, tl / 2, tt / 2, False))
            if p > 0:
                h = (L - tt) / 2
                parts.append((-s * p / 2, h, p / 2, h, True))
            return parts

        d = (open_factor - 1.0) * w2
        return {
            "anchors": [{"name": "base", "pos": (0.0, 0.0), "open": (0.0, 0.0), "mass": 0.2, "parts": palm}],
            "fingers": [{"name": "finger_r", "parent": "base", "pos": (w2, 0.0), "open": d, "mass": 0.2,
                         "parts": finger(+1)},
                        {"name": "finger_l", "parent": "base", "pos": (-w2, 0.0), "open": -d, "mass": 0.2,
                         "parts": finger(-1)}],
            "soft_thickness": p if p > 0 else pp,
            "floor": False,
        }
