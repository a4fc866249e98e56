"""Hand parts: unions of axis-aligned boxes and discs in the hand frame, as one small pytree.

A hand family returns its rigid parts and its soft parts as two :class:`Parts`. Each primitive is a
connected set (the certificate in :mod:`cagejax.cspace.clearance` relies on it) and carries an
``active`` flag, so a part of zero size (a pad of thickness 0) drops out without changing array
shapes: hands stay traceable by ``jit``/``vmap`` over their parameters. Placement of the whole hand in
the world is a pose applied by the caller, so boxes stay axis-aligned in the hand frame.

Rows, in metres, hand frame:
- ``boxes[B, 4]``: centre x, centre y, half width, half height;
- ``discs[D, 3]``: centre x, centre y, radius.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from . import sdf as _sdf

Array = jnp.ndarray


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Parts:
    boxes: Array
    box_active: Array
    discs: Array
    disc_active: Array

    @staticmethod
    def make(boxes=(), discs=(), box_active=None, disc_active=None) -> "Parts":
        """Build from rows; ``*_active`` default to "every extent > 0"."""
        b = jnp.reshape(jnp.asarray(boxes, jnp.float32), (-1, 4))
        d = jnp.reshape(jnp.asarray(discs, jnp.float32), (-1, 3))
        if box_active is None:
            box_active = (b[:, 2] > 0) & (b[:, 3] > 0)
        if disc_active is None:
            disc_active = d[:, 2] > 0
        return Parts(b, jnp.asarray(box_active, bool), d, jnp.asarray(disc_active, bool))

    @property
    def count(self) -> int:
        return self.boxes.shape[-2] + self.discs.shape[-2]

    def active(self) -> Array:
        """``[..., count]``: which parts are present (leading axes: a batch of hands)."""
        return jnp.concatenate([self.box_active, self.disc_active], -1)

    def sdf_each(self, p: Array) -> Array:
        """SDF of every part at ``p[..., 2]`` (hand frame): ``[..., count]``, +inf for inactive parts."""
        b, d = self.boxes, self.discs
        x, y = p[..., None, 0], p[..., None, 1]
        vb = _sdf.box_xy(x - b[:, 0], y - b[:, 1], b[:, 2], b[:, 3])
        vd = _sdf.disc_xy(x - d[:, 0], y - d[:, 1], d[:, 2])
        return jnp.where(self.active(), jnp.concatenate([vb, vd], -1), jnp.inf)

    def sdf(self, p: Array) -> Array:
        """SDF of the union of the active parts at ``p[..., 2]`` (+inf where there are none)."""
        return jnp.min(self.sdf_each(p), axis=-1, initial=jnp.inf)

    def reference_points(self) -> Array:
        """Four points of every part, ``[..., count, 4, 2]`` (box: corners; disc: four rim points): the
        points the certificate tests against the object's SDF (any point of a part would do; these
        are the ones most likely to lie outside the object, and a swallowed part has them all inside)."""
        b, d = self.boxes, self.discs
        sx = jnp.array([1.0, 1, -1, -1])
        sy = jnp.array([1.0, -1, 1, -1])
        rb = jnp.stack([b[..., 0:1] + sx * b[..., 2:3], b[..., 1:2] + sy * b[..., 3:4]], -1)
        ux = jnp.array([1.0, 0, -1, 0])
        uy = jnp.array([0.0, 1, 0, -1])
        rd = jnp.stack([d[..., 0:1] + ux * d[..., 2:3], d[..., 1:2] + uy * d[..., 2:3]], -1)
        return jnp.concatenate([rb, rd], -3)

    def bounds(self, pose=(0.0, 0.0, 0.0)) -> np.ndarray:
        """World bounding box ``[[xmin, ymin], [xmax, ymax]]`` of the active parts placed at ``pose``
        (host side); zeros if there are none."""
        pts = []
        b = np.asarray(self.boxes, np.float64)[np.asarray(self.box_active)]
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            pts.append(b[:, :2] + np.stack([sx * b[:, 2], sy * b[:, 3]], 1))
        d = np.asarray(self.discs, np.float64)[np.asarray(self.disc_active)]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rot = np.array([[c, -s], [s, c]])
        pts = np.concatenate(pts, 0) @ rot.T + np.asarray(pose[:2]) if len(b) else np.zeros((0, 2))
        lo = [pts.min(0)] if len(pts) else []
        hi = [pts.max(0)] if len(pts) else []
        if len(d):
            dc = d[:, :2] @ rot.T + np.asarray(pose[:2])
            lo.append((dc - d[:, 2:3]).min(0))
            hi.append((dc + d[:, 2:3]).max(0))
        if not lo:
            return np.zeros((2, 2))
        return np.stack([np.min(lo, 0), np.max(hi, 0)])

