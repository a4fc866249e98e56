"""3D hand parts: unions of boxes, spheres, capsules, cylinders and tori in the hand frame, one pytree.

The 3D counterpart of :class:`cagejax.geometry.parts.Parts`. A 3D hand family returns its rigid and its
soft parts as two :class:`Parts3D`. Each primitive is a connected closed set and carries an ``active``
flag, so a part of zero size drops out without changing array shapes (hands stay traceable by
``jit``/``vmap`` over their parameters).

Rows, in metres, hand frame (float32):

- ``boxes[Nb, 10]``: centre (3), half size (3), quaternion (4, ``w x y z``: the rotation of the box's
  own frame in the hand frame; unit);
- ``spheres[Ns, 4]``: centre (3), radius;
- ``capsules[Nc, 7]``: from (3), to (3), radius (a ball swept along the segment);
- ``cylinders[Ny, 7]``: from (3), to (3), radius (solid, flat caps through ``from`` and ``to``);
- ``tori[Nt, 8]``: centre (3), axis (3, unit), major radius, minor radius (a ball of the minor radius
  swept along the circle of the major radius about the axis; its SDF is exact for minor <= major, and
  for a self-intersecting torus, minor > major, exact outside and a bound inside).

The methods take one hand's parts (rows ``[N, k]``, no leading batch axes; ``vmap`` over hands).

Guarantees of :meth:`Parts3D.sdf` (the min over the active primitives of their exact SDFs): it is
1-Lipschitz; outside the union it equals the Euclidean distance to the union exactly; inside it is
negative with magnitude at most the distance to the union's complement (a bound: it never overstates
the depth). So ``|sdf| <= |exact|`` everywhere and the sign is always right.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from . import sdf3d as _sdf

Array = jnp.ndarray

#: Reference points per primitive (see :meth:`Parts3D.reference_points`).
REFERENCE_POINTS = 8

_WIDTHS = {"boxes": 10, "spheres": 4, "capsules": 7, "cylinders": 7, "tori": 8}
_FLAGS = ("box_active", "sphere_active", "capsule_active", "cylinder_active", "torus_active")


def _perpendicular_basis(u: Array):
    """Two unit vectors ``e1, e2`` with ``(e1, e2, u)`` orthonormal, for unit ``u[..., 3]``."""
    ex = jnp.array([1.0, 0.0, 0.0], u.dtype)
    ey = jnp.array([0.0, 1.0, 0.0], u.dtype)
    a = jnp.where((jnp.abs(u[..., 0]) < 0.9)[..., None], ex, ey)
    e1 = a - jnp.sum(a * u, -1, keepdims=True) * u
    e1 = e1 / _sdf.safe_norm(e1)[..., None]
    e2 = jnp.cross(u, e1)
    return e1, e2


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Parts3D:
    boxes: Array
    spheres: Array
    capsules: Array
    cylinders: Array
    tori: Array
    box_active: Array
    sphere_active: Array
    capsule_active: Array
    cylinder_active: Array
    torus_active: Array

    @staticmethod
    def make(boxes=(), spheres=(), capsules=(), cylinders=(), tori=(), box_active=None,
             sphere_active=None, capsule_active=None, cylinder_active=None, torus_active=None) -> "Parts3D":
        """Build from lists of rows (or arrays). Box rows may have 6 entries (centre, half size: no
        rotation) or 10; quaternions and torus axes are normalised here. ``*_active`` default to "every
        extent > 0" (box: all half sizes; sphere, capsule, torus: radius / minor radius; cylinder: radius
        and length)."""
        given = (boxes, spheres, capsules, cylinders, tori, box_active, sphere_active, capsule_active,
                 cylinder_active, torus_active)
        traced = any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(given))
        xp = jnp if traced else np        # concrete input: NumPy, then one transfer per field (fast)

        def rows(v, width):
            return xp.reshape(xp.asarray(v, xp.float32), (-1, width))

        def unit(v, default):
            n = xp.sqrt(xp.sum(v * v, -1, keepdims=True))
            ok = n > 0
            return xp.where(ok, v / xp.where(ok, n, 1.0), xp.asarray(default, xp.float32))

        b = xp.asarray(boxes, xp.float32)
        if b.size and b.shape[-1] == 6:
            b = xp.concatenate([b, xp.broadcast_to(xp.asarray([1.0, 0, 0, 0], xp.float32),
                                                   b.shape[:-1] + (4,))], -1)
        b = rows(b, 10)
        b = xp.concatenate([b[:, :6], unit(b[:, 6:10], [1.0, 0, 0, 0])], -1)
        s, c, y, t = rows(spheres, 4), rows(capsules, 7), rows(cylinders, 7), rows(tori, 8)
        t = xp.concatenate([t[:, :3], unit(t[:, 3:6], [0.0, 0, 1]), t[:, 6:8]], -1)
        if box_active is None:
            box_active = xp.all(b[:, 3:6] > 0, -1)
        if sphere_active is None:
            sphere_active = s[:, 3] > 0
        if capsule_active is None:
            capsule_active = c[:, 6] > 0
        if cylinder_active is None:
            d = y[:, 3:6] - y[:, 0:3]
            cylinder_active = (y[:, 6] > 0) & (xp.sum(d * d, -1) > 0)
        if torus_active is None:
            torus_active = t[:, 7] > 0
        flags = [jnp.asarray(xp.asarray(f).astype(bool)) for f in
                 (box_active, sphere_active, capsule_active, cylinder_active, torus_active)]
        return Parts3D(*(jnp.asarray(v) for v in (b, s, c, y, t)), *flags)

    @staticmethod
    def concat(a: "Parts3D", b: "Parts3D") -> "Parts3D":
        """All parts of ``a`` and of ``b`` (per kind: ``a``'s rows first)."""
        rows = {k: jnp.concatenate([getattr(a, k), getattr(b, k)], -2) for k in _WIDTHS}
        flags = {f: jnp.concatenate([getattr(a, f), getattr(b, f)], -1) for f in _FLAGS}
        return Parts3D(**rows, **flags)

    @property
    def counts(self) -> dict:
        """Number of rows of each kind (active or not)."""
        return {k: getattr(self, k).shape[-2] for k in _WIDTHS}

    @property
    def count(self) -> int:
        """Number of primitives (active or not), the length of :meth:`sdf_each`'s last axis."""
        return sum(self.counts.values())

    def active(self) -> Array:
        """``[..., count]``: which parts are present, in the order boxes, spheres, capsules, cylinders,
        tori."""
        return jnp.concatenate([self.box_active, self.sphere_active, self.capsule_active,
                                self.cylinder_active, self.torus_active], -1)

    def sdf_each(self, p: Array) -> Array:
        """Exact SDF of every part at ``p[..., 3]`` (hand frame): ``[..., count]``, +inf for inactive
        parts."""
        x, y, z = p[..., None, 0], p[..., None, 1], p[..., None, 2]
        b = self.boxes
        r = _sdf.quat_to_matrix(b[:, 6:10])                       # [Nb, 3, 3], box frame -> hand
        dx, dy, dz = x - b[:, 0], y - b[:, 1], z - b[:, 2]
        lx = r[:, 0, 0] * dx + r[:, 1, 0] * dy + r[:, 2, 0] * dz  # Rᵀ (p − c)
        ly = r[:, 0, 1] * dx + r[:, 1, 1] * dy + r[:, 2, 1] * dz
        lz = r[:, 0, 2] * dx + r[:, 1, 2] * dy + r[:, 2, 2] * dz
        vb = _sdf.box_xyz(lx, ly, lz, b[:, 3], b[:, 4], b[:, 5])
        s = self.spheres
        vs = _sdf.sphere_xyz(x - s[:, 0], y - s[:, 1], z - s[:, 2], s[:, 3])
        c = self.capsules
        vc = _sdf.capsule_xyz(x, y, z, c[:, 0:3], c[:, 3:6], c[:, 6])
        cy = self.cylinders
        vy = _sdf.cylinder_xyz(x, y, z, cy[:, 0:3], cy[:, 3:6], cy[:, 6])
        t = self.tori
        vt = _sdf.torus_xyz(x, y, z, t[:, 0:3], t[:, 3:6], t[:, 6], t[:, 7])
        return jnp.where(self.active(), jnp.concatenate([vb, vs, vc, vy, vt], -1), jnp.inf)

    def sdf(self, p: Array) -> Array:
        """SDF of the union of the active parts at ``p[..., 3]`` (+inf where there are none); exact
        outside the union, a bound inside (module docstring)."""
        return jnp.min(self.sdf_each(p), axis=-1, initial=jnp.inf)

    def reference_points(self) -> Array:
        """``[count, 8, 3]``: eight points of every part, all on the part (its closed set), spread over
        it: box — its 8 corners; sphere — the 8 points ``centre + r(±1, ±1, ±1)/√3``; capsule and
        cylinder — 4 rim points ``end ± r e1, end ± r e2`` at each end (``e1, e2 ⟂`` the axis; on the
        cylinder's cap edges, on the capsule's surface); torus — 8 points of its outer equator
        (``centre + (R + r)(cos φ e1 + sin φ e2)``, ``φ = kπ/4``). Inactive parts give points too (use
        :meth:`active`). A certificate that needs "some point of the part" may test any of them."""
        sg = jnp.array([[i, j, k] for i in (1.0, -1.0) for j in (1.0, -1.0) for k in (1.0, -1.0)])
        b = self.boxes
        rot = _sdf.quat_to_matrix(b[:, 6:10])                                  # [Nb, 3, 3]
        rb = b[:, None, 0:3] + jnp.einsum("nij,nkj->nki", rot, sg[None] * b[:, None, 3:6])
        s = self.spheres
        rs = s[:, None, 0:3] + s[:, None, 3:4] * sg / np.sqrt(3.0)

        def rims(rows):
            a, e, rad = rows[:, 0:3], rows[:, 3:6], rows[:, 6:7]
            _, u, _ = _sdf.axis_frame(a, e)
            e1, e2 = _perpendicular_basis(u)
            off = jnp.stack([e1, -e1, e2, -e2], 1) * rad[:, None]               # [N, 4, 3]
            return jnp.concatenate([a[:, None] + off, e[:, None] + off], 1)

        t = self.tori
        e1, e2 = _perpendicular_basis(t[:, 3:6])
        phi = jnp.arange(8) * (np.pi / 4)
        rt = t[:, None, 0:3] + (t[:, None, 6:7] + t[:, None, 7:8]) * (
            jnp.cos(phi)[None, :, None] * e1[:, None] + jnp.sin(phi)[None, :, None] * e2[:, None])
        return jnp.concatenate([rb, rs, rims(self.capsules), rims(self.cylinders), rt], 0)

    def transformed(self, pos, quat) -> "Parts3D":
        """The same parts expressed in a frame where the hand frame has pose ``(pos[3], quat[4])``
        (``p ↦ R(quat) p + pos``); exact (rigid motion)."""
        pos = jnp.asarray(pos, jnp.float32)
        quat = _sdf.quat_normalize(jnp.asarray(quat, jnp.float32))

        def pt(v):
            return _sdf.apply_pose(pos, quat, v)

        b, s, c, y, t = self.boxes, self.spheres, self.capsules, self.cylinders, self.tori
        nb = jnp.concatenate([pt(b[:, 0:3]), b[:, 3:6],
                              _sdf.quat_multiply(jnp.broadcast_to(quat, b[:, 6:10].shape), b[:, 6:10])], -1)
        ns = jnp.concatenate([pt(s[:, 0:3]), s[:, 3:4]], -1)
        nc = jnp.concatenate([pt(c[:, 0:3]), pt(c[:, 3:6]), c[:, 6:7]], -1)
        ny = jnp.concatenate([pt(y[:, 0:3]), pt(y[:, 3:6]), y[:, 6:7]], -1)
        nt = jnp.concatenate([pt(t[:, 0:3]), _sdf.quat_rotate(quat, t[:, 3:6]), t[:, 6:8]], -1)
        return dataclasses.replace(self, boxes=nb, spheres=ns, capsules=nc, cylinders=ny, tori=nt)

    def bounds(self, pose=None) -> np.ndarray:
        """Exact axis-aligned bounding box ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` (host, float64)
        of the active parts, in the hand frame or, with ``pose = (pos, quat)``, after placing the hand
        there; zeros if no part is active."""
        parts = self if pose is None else self.transformed(*pose)
        lo, hi = [], []

        def add(center, half):
            lo.append(center - half)
            hi.append(center + half)

        act = {k: np.asarray(getattr(parts, k + "_active"), bool) for k in
               ("box", "sphere", "capsule", "cylinder", "torus")}
        b = np.asarray(parts.boxes, np.float64)[act["box"]]
        if len(b):
            q = b[:, 6:10] / np.linalg.norm(b[:, 6:10], axis=1, keepdims=True)
            rot = _sdf.quat_to_matrix(q)                      # float64 (NumPy in, NumPy out)
            add(b[:, 0:3], np.einsum("nij,nj->ni", np.abs(rot), b[:, 3:6]))
        s = np.asarray(parts.spheres, np.float64)[act["sphere"]]
        if len(s):
            add(s[:, 0:3], s[:, 3:4])
        c = np.asarray(parts.capsules, np.float64)[act["capsule"]]
        if len(c):
            add(c[:, 0:3], c[:, 6:7])
            add(c[:, 3:6], c[:, 6:7])
        y = np.asarray(parts.cylinders, np.float64)[act["cylinder"]]
        if len(y):
            d = y[:, 3:6] - y[:, 0:3]
            u = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
            ext = y[:, 6:7] * np.sqrt(np.clip(1.0 - u * u, 0.0, 1.0))      # a disc's extent per axis
            add(y[:, 0:3], ext)
            add(y[:, 3:6], ext)
        t = np.asarray(parts.tori, np.float64)[act["torus"]]
        if len(t):
            u = t[:, 3:6] / np.linalg.norm(t[:, 3:6], axis=1, keepdims=True)
            add(t[:, 0:3], t[:, 6:7] * np.sqrt(np.clip(1.0 - u * u, 0.0, 1.0)) + t[:, 7:8])
        if not lo:
            return np.zeros((2, 3))
        return np.stack([np.min(np.concatenate(lo), 0), np.max(np.concatenate(hi), 0)])
