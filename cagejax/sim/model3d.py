"""MJCF of a 3D scene, from the same parameters as its SDFs (docs/physics.md).

World frame = hand frame at the start. Gravity ``spec.gravity`` along ``gravity_direction`` (default
−z of the hand frame; None = no gravity: the verification protocol applies the object's weight as an
external force on the object alone, so one model serves every direction and the hand's own weight is
compensated); a protocol may change ``model.opt.gravity`` or move the hand base. MJX's custom
numerics ``max_contact_points`` / ``max_geom_pairs`` are written as for 2D scenes
(:func:`cagejax.sim.model._mjx_numerics`; classic MuJoCo ignores them).

- **Object**: a free body (``freejoint``) at the pose ``(pose_pos, pose_quat)`` of the object in the
  hand frame, made of the shape's :meth:`~cagejax.shapes3d.base.Shape3D.decomposition` geoms (spheres,
  capsules, boxes, convex meshes) with its stated maximal deviation (``info["deviation"]``). Its mass is
  ``spec.density`` × the shape's exact volume and its centre of mass and inertia are integrated over the
  shape's SDF on a grid, then scaled to that mass: MuJoCo's own inertia from geoms counts every overlap
  of the pieces twice (the capsule polygon of a torus 3 cm × 8 mm is 1.74 times as heavy as the torus,
  the dumbbell's bar through its balls 1.09), so the body gets an explicit ``<inertial>``.
- **Hand**: the hand base is a free body ``hand`` at the origin, welded (an equality constraint,
  ``solref (spec.base_timeconst, 1)``, impedance 0.99) to the mocap body ``hand_target``; a protocol
  moves the whole hand by moving the target (``data.mocap_pos`` / ``data.mocap_quat``) and the base
  follows it like a gripper on a stiff arm (a critically damped 40 Hz follower at 4 ms: the path
  delayed by about 8 ms). A mocap body carrying the hand's geoms directly would be teleported: MuJoCo
  gives it no velocity, so the contacts' damping and friction would act on the object's velocity in
  the world instead of relative to the moving hand, and the rods would sink millimetres into the
  object (docs/physics.md). The base carries ``BASE_ARMATURE_RATIO`` × the object's mass as
  armature on its six degrees of freedom (kg on the translations, kg m² on the rotations: the arm's
  reflected inertia), so that contacts barely move it and MuJoCo's inverse weights of the hand's
  bodies, from which the foam's contact parameters are computed, are those of a hand held in place
  (as for a fixed hand); ``gravcomp`` cancels its own weight. Parts that the family does not move stay in it (the
  palms, the finger hand's first links, the U gripper's straight side fingers, every part of a
  ``primitives`` hand or of any other family, which is then a fixed hand).

  ``finger_hand``: finger ``i``'s links 2 and 3 are bodies ``finger{i}_link2`` / ``finger{i}_link3``
  whose frames are the links' box frames (x depth, y width along the base circle's tangent, z along the
  link), placed at joints 1 and 2, each on a hinge about its −y axis (positive = curling towards the
  hand's axis, as in the geometry) with ``ref`` = ``theta1`` / ``theta2``: the joint values are the
  geometry's angles, the model's default configuration is the given hand. Position actuators
  ``finger{i}_joint1`` / ``finger{i}_joint2`` hold them (ctrl = the target angle, rad).

  ``u_gripper``: each U finger (stem, base bar, prongs) is a body ``finger_right`` / ``finger_left`` on
  a slide joint along ±x (positive = opening, 0 = the given ``width``), held by a position actuator of
  the same name (ctrl = the opening, m).

  Servos: ``kp = I ω²``, ω = 2π·``SERVO_HZ`` (I: the joint's diagonal of the mass matrix at the given
  configuration, kg m² or kg) and critical joint damping ``2√(kp I)`` (integrated implicitly by
  Euler). Link densities: ``LINK_DENSITY`` (finger hand: an RC servo is about 40 g in 18 cm³),
  ``ROD_DENSITY`` (U gripper: steel rods), foam ``FOAM_DENSITY``.
- **Geoms MJX can collide**: MJX has no cylinder–box, cylinder–mesh, ellipsoid–box or ellipsoid–mesh
  collision, so hand cylinders (the finger hand's foam and palm, the U gripper's rods, ``cylinder``
  primitives) become convex regular N-gon prisms inscribed in them (meshes, the flat caps exact,
  deviation the sagitta ``r (1 − cos π/N)``, N the least ≥ 8 within ``max_deviation``), hand tori
  balanced capsule polygons (deviation ``R tan²(π/2N)``, as the torus shape's), boxes, spheres and
  capsules stay themselves (exact). ``info["hand_deviation"]`` is the largest of these (m).
- **Contacts**: hand–object pairs only (object geoms ``contype 1 conaffinity 0``, hand geoms
  ``contype 0 conaffinity 1``); hand geoms have priority 1, so their friction, solref and solimp apply.
  Rigid: ``solref (rigid_timeconst, 1)``. Soft (foam): the 2D pad model
  (:func:`cagejax.sim.model.pad_solref`, constant impedance ``pad_impedance``): a face contact of
  :data:`~cagejax.sim.model.POINTS_PER_FACE` contact points is a spring of
  ``spec.pad_stiffness(t)`` N/m with ``pad_damping`` × critical damping, ``t`` the soft part's
  thickness, measured on the geometry: the largest distance from the soft part's free surface to the
  rigid parts (its depth of squeeze before the rigid core is reached; capped by its own thickness
  where nothing rigid is under it). A contact of one point (a ball on a pad) is a quarter as stiff.
  Soft parts buried in rigid ones (thickness 0) never touch first and are left out.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from ..poses import quaternion
from ..shapes3d.base import DEFAULT_DEVIATION, polygon_count, sagitta
from ..shapes3d.torus import Torus
from ..spec import ParamError
from .model import _mjx_numerics, pad_solref
from .spec import VerifySpec

SERVO_HZ = 40.0            # servo bandwidth of the finger joints and the U gripper's slides (Hz)
LINK_DENSITY = 2200.0      # finger hand links (kg/m³): an RC servo, ~40 g in 36 x 20 x 25 mm
ROD_DENSITY = 7850.0       # U gripper rods (kg/m³): steel
FOAM_DENSITY = 30.0        # soft parts (kg/m³): urethane foam
HAND_BODY = "hand"         # the hand base: a free body welded to HAND_TARGET
HAND_TARGET = "hand_target"  # the mocap body the protocol moves along the hand's path (no geoms)
BASE_ARMATURE_RATIO = 1000.0  # the hand base's armature / the object's mass (the arm's reflected inertia)

_KINDS = ("boxes", "spheres", "capsules", "cylinders", "tori")
_SINGULAR = {"boxes": "box", "spheres": "sphere", "capsules": "capsule", "cylinders": "cylinder", "tori": "torus"}
_FLAG = {"boxes": "box_active", "spheres": "sphere_active", "capsules": "capsule_active",
         "cylinders": "cylinder_active", "tori": "torus_active"}


_SDF = jax.jit(lambda obj, p: obj.sdf(p))                 # one compile per structure, not per op
_SDF_EACH = jax.jit(lambda parts, p: parts.sdf_each(p))


def _num(*v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


@dataclasses.dataclass(frozen=True)
class Frame:
    """A rigid frame: ``p ↦ R(quat) p + pos`` (m)."""

    pos: np.ndarray
    quat: np.ndarray

    @staticmethod
    def identity() -> "Frame":
        return Frame(np.zeros(3), np.array([1.0, 0, 0, 0]))

    def inverse_point(self, p) -> np.ndarray:
        """Points ``p[..., 3]`` (outer frame) in this frame's coordinates."""
        return (np.asarray(p, float) - self.pos) @ quaternion.to_matrix(self.quat)

    def inverse_quat(self, q) -> np.ndarray:
        return quaternion.multiply(quaternion.conjugate(self.quat), np.asarray(q, float))

    def relative_to(self, parent: "Frame") -> "Frame":
        """This frame expressed in ``parent``'s coordinates."""
        return Frame(parent.inverse_point(self.pos), parent.inverse_quat(self.quat))


# --- hand parts as MuJoCo geoms --------------------------------------------------------------------

def _perpendicular(u) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = a - np.dot(a, u) * u
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def part_geoms(kind: str, row, max_deviation: float = DEFAULT_DEVIATION) -> tuple[list[dict], float]:
    """MuJoCo geoms (dicts as in :class:`~cagejax.shapes3d.base.Decomposition`, same frame as the
    row) of one :class:`~cagejax.geometry.parts3d.Parts3D` row of ``kind`` (``"boxes"``, ...), and
    their deviation from the part (m; see the module docstring): boxes, spheres, capsules exact (a
    capsule of zero length a sphere); a cylinder a convex N-gon prism inscribed in it; a torus a
    balanced capsule polygon."""
    r = np.asarray(row, np.float64)
    if kind == "boxes":
        q = r[6:10] / np.linalg.norm(r[6:10])
        return [{"type": "box", "pos": r[0:3].tolist(), "size": r[3:6].tolist(), "quat": q.tolist()}], 0.0
    if kind == "spheres":
        return [{"type": "sphere", "pos": r[0:3].tolist(), "size": [r[3]]}], 0.0
    if kind == "capsules":
        if np.linalg.norm(r[3:6] - r[0:3]) <= 1e-12:
            return [{"type": "sphere", "pos": r[0:3].tolist(), "size": [r[6]]}], 0.0
        return [{"type": "capsule", "fromto": r[0:6].tolist(), "size": [r[6]]}], 0.0
    if kind == "cylinders":
        a, b, rad = r[0:3], r[3:6], r[6]
        u = (b - a) / np.linalg.norm(b - a)
        e1, e2 = _perpendicular(u)
        n = polygon_count(rad, max_deviation)
        phi = 2 * np.pi * np.arange(n) / n
        ring = rad * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
        return [{"type": "mesh", "vertices": np.concatenate([a + ring, b + ring]).tolist()}], sagitta(rad, n)
    if kind == "tori":
        c, axis, big, small = r[0:3], r[3:6] / np.linalg.norm(r[3:6]), r[6], r[7]
        dec = Torus.build(big, small).decomposition(max_deviation)
        rot = quaternion.to_matrix(quaternion.between(np.array([0.0, 0, 1]), axis, tol=1e-12))
        out = []
        for g in dec.geoms:
            ends = np.reshape(g["fromto"], (2, 3)) @ rot.T + c
            out.append({"type": "capsule", "fromto": ends.ravel().tolist(), "size": list(g["size"])})
        return out, dec.deviation
    raise ValueError(f"unknown part kind {kind!r}")


def _geom_in(g: dict, frame: Frame) -> dict:
    """Geom dict ``g`` (outer frame) in ``frame``'s coordinates."""
    g = dict(g)
    if "pos" in g:
        g["pos"] = frame.inverse_point(g["pos"]).tolist()
    if "quat" in g:
        g["quat"] = frame.inverse_quat(g["quat"]).tolist()
    if "fromto" in g:
        g["fromto"] = frame.inverse_point(np.reshape(g["fromto"], (2, 3))).ravel().tolist()
    if "vertices" in g:
        g["vertices"] = frame.inverse_point(g["vertices"]).tolist()
    return g


def _rows(parts) -> list[tuple[str, int, np.ndarray]]:
    """``(kind, index, row)`` of every active part of a Parts3D (host)."""
    out = []
    for kind in _KINDS:
        rows = np.asarray(getattr(parts, kind), np.float64)
        act = np.asarray(getattr(parts, _FLAG[kind]), bool)
        out += [(kind, i, rows[i]) for i in range(len(rows)) if act[i]]
    return out


def _inradius(kind: str, row) -> float:
    """The radius of the largest ball inside a part (m)."""
    r = np.asarray(row, np.float64)
    if kind == "boxes":
        return float(np.min(r[3:6]))
    if kind in ("spheres",):
        return float(r[3])
    if kind == "capsules":
        return float(r[6])
    if kind == "cylinders":
        return float(min(r[6], np.linalg.norm(r[3:6] - r[0:3]) / 2))
    return float(r[7])


def soft_thickness(rigid, soft, samples: int = 12) -> dict:
    """``{(kind, index): t}`` for every active soft part: its thickness ``t`` (m), the largest distance
    from its free surface (the part of its surface outside the rigid parts) to the rigid parts,
    measured on ``samples³`` grid points of its bounding box projected onto its surface (two Newton
    steps along its exact SDF's gradient); at most the part's own thickness (twice its inradius); 0
    when it lies inside the rigid parts."""
    import jax.numpy as jnp

    offsets, k = {}, 0
    for kind in _KINDS:
        offsets[kind] = k
        k += soft.counts[kind]
    parts = _rows(soft)
    pts, cols, caps = [], [], []
    for kind, i, row in parts:
        flags = {f: np.zeros_like(np.asarray(getattr(soft, f))) for f in _FLAG.values()}
        flags[_FLAG[kind]][i] = True
        lo, hi = dataclasses.replace(soft, **{f: jnp.asarray(v) for f, v in flags.items()}).bounds()
        pad = 0.05 * float(np.max(hi - lo)) + 1e-4
        ax = [np.linspace(lo[d] - pad, hi[d] + pad, samples) for d in range(3)]
        pts.append(np.stack(np.meshgrid(*ax, indexing="ij"), -1).reshape(-1, 3))
        cols.append(np.full(samples ** 3, offsets[kind] + i))
        caps.append(2 * _inradius(kind, row))
    p, col = np.concatenate(pts), np.concatenate(cols)
    owner = np.repeat(np.arange(len(parts)), samples ** 3)

    def sdf(x):                                   # x[..., M, 3] -> each point's own part's SDF
        v = np.asarray(_SDF_EACH(soft, jnp.asarray(x, jnp.float32)), np.float64)
        return np.take_along_axis(v, np.broadcast_to(col, x.shape[:-1])[..., None], -1)[..., 0]

    h = 1e-5
    steps = np.concatenate([np.zeros((1, 3)), h * np.eye(3), -h * np.eye(3)])[:, None, :]
    q = p
    for _ in range(2):
        v = sdf(q[None] + steps)                  # [7, M]
        grad = (v[1:4] - v[4:7]).T / (2 * h)
        grad /= np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)
        q = q - v[0][:, None] * grad
    on = np.abs(sdf(q)) < 1e-5
    d = np.asarray(_SDF(rigid, jnp.asarray(q, jnp.float32)), np.float64)
    out = {}
    for n, (kind, i, _) in enumerate(parts):
        free = d[on & (owner == n) & (d > 0)]
        out[(kind, i)] = float(min(free.max(), caps[n])) if len(free) else 0.0
    return out


# --- the object ------------------------------------------------------------------------------------

def mass_properties_3d(shape, density: float, n: int = 64) -> dict:
    """Mass (kg) = ``density`` × the shape's exact volume; centre of mass (m, object frame) and inertia
    about it (kg m², 3 × 3) by midpoint integration of ``sdf < 0`` on an ``n³`` grid over its bounding
    box, scaled to that mass (relative error of the distribution ~1/n). ``grid_volume``: the grid's
    volume (m³), a check of the integration."""
    import jax.numpy as jnp

    lo, hi = np.asarray(shape.bounds(), np.float64)
    step = (hi - lo) / n
    axes = [lo[d] + (np.arange(n) + 0.5) * step[d] for d in range(3)]
    p = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside = np.asarray(_SDF(shape, jnp.asarray(p, jnp.float32))) < 0
    q = p[inside]
    cell = float(np.prod(step))
    volume = float(shape.volume())
    mass = density * volume
    com = q.mean(0)
    d = q - com
    inertia = (np.eye(3) * np.sum(d * d) - d.T @ d) * (mass / len(q))
    return {"mass": mass, "volume": volume, "grid_volume": len(q) * cell, "com": com, "inertia": inertia}


# --- the hand's bodies -------------------------------------------------------------------------------

@dataclasses.dataclass
class _Body:
    name: str
    parent: str
    frame: Frame                      # in the hand frame (at the given parameters)
    joint: dict | None = None         # {"type", "axis", "ref", "open"} in the body's frame
    density: float = LINK_DENSITY
    geoms: list = dataclasses.field(default_factory=list)


def _hand_bodies(hand, open_factor: float):
    """The movable bodies of a family and ``owner(which, kind, index) -> body name`` (which: "rigid" or
    "soft"); parts not claimed stay in the hand base."""
    bodies = [_Body(HAND_BODY, "world", Frame.identity(), density=LINK_DENSITY)]
    owner = {}
    if hand.name == "finger_hand":
        starts, _ = (np.asarray(a, np.float64) for a in hand.link_axes())
        quats = np.asarray(hand.link_quaternions(), np.float64)
        thetas = (float(hand.theta1), float(hand.theta2))
        for i in range(hand.fingers):
            parent = HAND_BODY
            for k in (1, 2):
                name = f"finger{i}_link{k + 1}"
                q = quats[i, k] / np.linalg.norm(quats[i, k])
                bodies.append(_Body(name, parent, Frame(starts[i, k], q),
                                    {"type": "hinge", "axis": (0.0, -1.0, 0.0), "ref": thetas[k - 1],
                                     "open": thetas[k - 1] / open_factor, "name": f"finger{i}_joint{k}"},
                                    LINK_DENSITY))
                owner[("rigid", "boxes", 3 * i + k)] = name
                owner[("soft", "cylinders", 3 * i + k)] = name
                parent = name
    elif hand.name == "u_gripper":
        w2 = float(hand.width) / 2
        bodies[0].density = ROD_DENSITY
        for s, side, prongs in ((1.0, "right", (2, 3)), (-1.0, "left", (4, 5))):
            name = f"finger_{side}"
            bodies.append(_Body(name, HAND_BODY, Frame(np.array([s * w2, 0.0, 0.0]), np.array([1.0, 0, 0, 0])),
                                {"type": "slide", "axis": (s, 0.0, 0.0), "ref": 0.0,
                                 "open": (open_factor - 1.0) * w2, "name": name}, ROD_DENSITY))
            idx = 0 if s > 0 else 1
            for which in ("rigid", "soft"):
                owner[(which, "capsules", idx)] = name
                for c in (idx, *prongs):
                    owner[(which, "cylinders", c)] = name
    return bodies, owner


# --- MJCF ------------------------------------------------------------------------------------------

def _geom_xml(name: str, g: dict, cls: str, assets: list, extra: str = "") -> str:
    t = g["type"]
    if "density" in g:
        extra = f' density="{_num(g["density"])}"' + extra
    if t == "mesh":
        mesh = f"{name}_mesh"
        assets.append(f'<mesh name="{mesh}" vertex="{_num(*np.ravel(g["vertices"]))}"/>')
        return f'<geom name="{name}" class="{cls}" type="mesh" mesh="{mesh}"{extra}/>'
    attrs = f'type="{t}" size="{_num(*g["size"])}"'
    if "fromto" in g:
        attrs += f' fromto="{_num(*g["fromto"])}"'
    if "pos" in g:
        attrs += f' pos="{_num(*g["pos"])}"'
    if "quat" in g:
        attrs += f' quat="{_num(*g["quat"])}"'
    return f'<geom name="{name}" class="{cls}" {attrs}{extra}/>'


def _unit_quat(quat) -> np.ndarray:
    q = np.asarray(quat, np.float64).ravel()
    n = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
    if q.shape != (4,) or not np.all(np.isfinite(q)) or n < 1e-9:
        raise ParamError("pose.quat", np.asarray(quat).tolist(), "must be a non-zero quaternion [w, x, y, z]")
    return q / n


def build_model_3d(shape, hand, pose_pos, pose_quat, spec: VerifySpec = VerifySpec(),
                   gravity_direction=(0.0, 0.0, -1.0),
                   max_deviation: float = DEFAULT_DEVIATION) -> tuple[str, dict]:
    """MJCF (XML text) of a 3D shape at the pose ``(pose_pos [m], pose_quat [w, x, y, z])`` in the hand
    frame of a 3D hand, and what a protocol needs to drive it (see the module docstring).

    ``info`` (SI units): ``deviation`` (m, the object's decomposition, as the shape states it),
    ``hand_deviation`` (m, the hand's geoms vs its parts), ``mass`` (kg), ``volume`` (m³), ``com``,
    ``inertia`` (object frame), ``weight`` (N), ``object_body`` / ``object_geoms``, ``hand_body`` (the
    hand base, a free body welded to the mocap body :data:`HAND_TARGET`), ``qpos_hand`` / ``qvel_hand``
    (its free joint's indices: x y z qw qx qy qz / 6 velocities), ``rigid_geoms``, ``soft_geoms``,
    ``soft_thickness`` (m: the largest soft part's thickness, 0 without soft parts) and
    ``soft_thicknesses`` (geom → m), ``pad_solref`` (soft geom → ``(S, D)``, written ``solref="−S −D"``), ``pad_stiffness`` (N/m per face contact, geom →),
    ``joints`` / ``actuators`` (names, in ctrl order), ``ctrl_closed`` (the targets holding the given
    hand: rad for hinges, m for slides), ``ctrl_open`` (the family's open configuration: angles divided
    by ``spec.open_factor``, slides ``(open_factor − 1)·width/2`` apart), ``kp`` / ``joint_damping``,
    ``qpos0`` (the object's pose, the hand base's, then the joints' values), ``qpos_object`` (indices of x y z qw qx qy
    qz), ``qvel_object``, ``qpos_joints``, ``object_pose`` ``(pos, quat)``, ``region`` (the hand parts'
    bounding box, hand frame), ``circumradius``, ``hold_tolerance``, ``soft_time_constant`` (s),
    ``recovery_time`` (s), ``family``. The XML has a keyframe ``grasp`` (``qpos0``, ``ctrl_closed``)."""
    import mujoco

    pos = np.asarray(pose_pos, np.float64).ravel()
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise ParamError("pose.pos", np.asarray(pose_pos).tolist(), "must be 3 finite coordinates in metres")
    quat = _unit_quat(pose_quat)
    if gravity_direction is None:
        gdir, g_scale = np.array([0.0, 0.0, -1.0]), 0.0
    else:
        gdir, g_scale = np.asarray(gravity_direction, np.float64).ravel(), 1.0
        if gdir.shape != (3,) or not np.all(np.isfinite(gdir)) or np.linalg.norm(gdir) == 0:
            raise ValueError(f"gravity_direction must be a non-zero 3-vector or None, got {gravity_direction!r}")
        gdir = gdir / np.linalg.norm(gdir)

    dec = shape.decomposition(max_deviation)
    mp = mass_properties_3d(shape, spec.density)
    rigid, soft = hand.rigid_parts(), hand.soft_parts()
    thick = soft_thickness(rigid, soft) if any(True for _ in _rows(soft)) else {}
    bodies, owner = _hand_bodies(hand, spec.open_factor)
    by_name = {b.name: b for b in bodies}

    hand_dev = 0.0
    rigid_names, soft_names, soft_t = [], [], {}
    for which, parts in (("rigid", rigid), ("soft", soft)):
        for kind, i, row in _rows(parts):
            if which == "soft" and thick[(kind, i)] <= 1e-6:
                continue
            geoms, dev = part_geoms(kind, row, max_deviation)
            hand_dev = max(hand_dev, dev)
            body = by_name[owner.get((which, kind, i), HAND_BODY)]
            for m, g in enumerate(geoms):
                name = f"{which}_{_SINGULAR[kind]}{i}" + (f"_{m}" if len(geoms) > 1 else "")
                local = _geom_in(g, body.frame)
                if which == "rigid":          # rigid geoms carry their body's link density
                    local["density"] = body.density
                body.geoms.append((name, which, local))
                (soft_names if which == "soft" else rigid_names).append(name)
                if which == "soft":
                    soft_t[name] = thick[(kind, i)]

    base_armature = BASE_ARMATURE_RATIO * mp["mass"]

    def xml_text(kp: dict, damping: dict, solref: dict) -> tuple[str, list]:
        assets = []
        obj = [f'<body name="object" pos="{_num(*pos)}" quat="{_num(*quat)}">',
               '  <freejoint name="object"/>',
               f'  <inertial pos="{_num(*mp["com"])}" mass="{_num(mp["mass"])}" fullinertia="'
               f'{_num(*np.diag(mp["inertia"]), mp["inertia"][0, 1], mp["inertia"][0, 2], mp["inertia"][1, 2])}"/>']
        obj_names = []
        for k, g in enumerate(dec.geoms):
            name = f"object_g{k}"
            obj.append("  " + _geom_xml(name, g, "object", assets))
            obj_names.append(name)
        obj.append("</body>")
        act = []

        def body_xml(b: _Body, indent: str) -> list[str]:
            parent = by_name[b.parent].frame if b.parent in by_name else Frame.identity()
            rel = b.frame.relative_to(parent)
            if b.name == HAND_BODY:           # a free body, weightless (its arm carries it)
                lines = [indent + f'<body name="{b.name}" gravcomp="1">',
                         indent + f'  <joint name="{b.name}" type="free" armature="{_num(base_armature)}"/>']
            else:
                lines = [indent + f'<body name="{b.name}" pos="{_num(*rel.pos)}" quat="{_num(*rel.quat)}">']
            if b.joint is not None:
                j = b.joint
                lines.append(indent + f'  <joint name="{j["name"]}" type="{j["type"]}" axis="{_num(*j["axis"])}" '
                             f'ref="{_num(j["ref"])}" damping="{_num(damping.get(j["name"], 0.0))}"/>')
                act.append(f'<position name="{j["name"]}" joint="{j["name"]}" kp="{_num(kp.get(j["name"], 1.0))}"/>')
            for name, which, g in b.geoms:
                extra = ""
                if which == "soft":
                    extra = f' solref="{_num(*solref.get(name, (0.02, 1.0)))}"'
                    extra += f' solimp="{_num(spec.pad_impedance, spec.pad_impedance, max(soft_t[name], 1e-4))}"'
                lines.append(indent + "  " + _geom_xml(name, g, which, assets, extra))
            for c in bodies:
                if c.parent == b.name:
                    lines += body_xml(c, indent + "  ")
            lines.append(indent + "</body>")
            return lines

        hand_lines = body_xml(bodies[0], "")
        g = g_scale * spec.gravity * gdir + 0.0
        text = "\n".join([
            f'<mujoco model="cagejax_{shape.name}_{hand.name}">',
            '  <compiler angle="radian" autolimits="true"/>',
            f'  <option timestep="{_num(spec.dt)}" gravity="{_num(*g)}" integrator="Euler" cone="{spec.cone}" '
            f'impratio="{_num(spec.impratio)}" solver="Newton" iterations="{spec.solver_iterations}" '
            f'ls_iterations="{spec.solver_ls_iterations}" tolerance="{_num(spec.solver_tolerance)}"/>',
            *_mjx_numerics(spec),
            '  <default>',
            '    <default class="object"><geom contype="1" conaffinity="0" condim="3" priority="0" '
            'friction="0.5 0.005 0.0001" rgba="0.0 0.45 0.7 1"/></default>',
            f'    <default class="rigid"><geom contype="0" conaffinity="1" condim="3" priority="1" '
            f'friction="{_num(spec.rigid_friction)} 0.005 0.0001" solref="{_num(spec.rigid_timeconst, 1)}" '
            f'solimp="0.9 0.95 0.001" rgba="0.35 0.35 0.35 1"/></default>',
            f'    <default class="soft"><geom contype="0" conaffinity="1" condim="3" priority="1" '
            f'friction="{_num(spec.soft_friction)} 0.005 0.0001" density="{_num(FOAM_DENSITY)}" '
            f'rgba="0.9 0.62 0.0 0.5"/></default>',
            '  </default>',
            '  <asset>', *["    " + a for a in assets], '  </asset>',
            '  <worldbody>', *["    " + s for s in obj], *["    " + s for s in hand_lines],
            f'    <body name="{HAND_TARGET}" mocap="true"/>', '  </worldbody>',
            '  <equality>',
            f'    <weld name="{HAND_BODY}" body1="{HAND_BODY}" body2="{HAND_TARGET}" relpose="0 0 0 1 0 0 0" '
            f'solref="{_num(spec.base_timeconst, 1)}" solimp="0.99 0.99 0.001"/>',
            '  </equality>',
            '  <actuator>', *["    " + a for a in act], '  </actuator>',
            '</mujoco>'])
        return text, obj_names

    joints = [b.joint["name"] for b in bodies if b.joint is not None]
    probe, _ = xml_text({}, {}, {})
    mjm = mujoco.MjModel.from_xml_string(probe)
    mjd = mujoco.MjData(mjm)
    mujoco.mj_forward(mjm, mjd)
    full = np.zeros((mjm.nv, mjm.nv))
    try:                                   # MuJoCo >= 4: (model, data, dst); before: (model, dst, qM)
        mujoco.mj_fullM(mjm, mjd, full)
    except TypeError:
        mujoco.mj_fullM(mjm, full, mjd.qM)
    omega = 2 * math.pi * SERVO_HZ
    kp, damping = {}, {}
    for j in joints:
        jid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, j)
        d = int(mjm.jnt_dofadr[jid])
        inertia = float(full[d, d])
        kp[j] = inertia * omega ** 2
        damping[j] = 2 * math.sqrt(kp[j] * inertia)
    obj_id = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "object")
    solrefs, stiff = {}, {}
    for name in soft_names:
        gid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, name)
        w = float(mjm.body_invweight0[obj_id, 0] + mjm.body_invweight0[mjm.geom_bodyid[gid], 0])
        s, dmp = pad_solref(spec, soft_t[name], mp["mass"], w, spec.soft_friction, float(mjm.opt.impratio), spec.cone)
        solrefs[name] = (-s, -dmp)
        stiff[name] = spec.pad_stiffness(soft_t[name])
    xml, obj_names = xml_text(kp, damping, solrefs)

    mjm = mujoco.MjModel.from_xml_string(xml)
    qpos_joints = np.array([int(mjm.jnt_qposadr[mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, j)])
                            for j in joints], int)
    fj = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, "object")
    qa, va = int(mjm.jnt_qposadr[fj]), int(mjm.jnt_dofadr[fj])
    hj = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, HAND_BODY)
    ha, hv = int(mjm.jnt_qposadr[hj]), int(mjm.jnt_dofadr[hj])
    qpos0 = np.array(mjm.qpos0, np.float64)
    ctrl_closed = np.array([next(b.joint["ref"] for b in bodies if b.joint and b.joint["name"] == j) for j in joints])
    ctrl_open = np.array([next(b.joint["open"] for b in bodies if b.joint and b.joint["name"] == j) for j in joints])
    key = (f'  <keyframe><key name="grasp" qpos="{_num(*qpos0)}"'
           + (f' ctrl="{_num(*ctrl_closed)}"' if len(joints) else "") + ' mpos="0 0 0" mquat="1 0 0 0"/></keyframe>\n')
    xml = xml.replace("</mujoco>", key + "</mujoco>")

    region = rigid.bounds()
    if soft_names:
        sb = soft.bounds()
        region = np.stack([np.minimum(region[0], sb[0]), np.maximum(region[1], sb[1])])
    t_soft = max(soft_t.values()) if soft_t else 0.0
    k_face = spec.pad_stiffness(t_soft) if soft_names else 0.0
    c_face = spec.pad_damping * 2.0 * math.sqrt(k_face * mp["mass"]) if soft_names else 0.0
    tau = c_face / k_face if soft_names else 0.0
    info = {
        "family": hand.name,
        "deviation": float(dec.deviation),
        "hand_deviation": float(hand_dev),
        "mass": mp["mass"], "volume": mp["volume"], "com": mp["com"], "inertia": mp["inertia"],
        "weight": mp["mass"] * spec.gravity,
        "object_body": "object", "object_geoms": obj_names, "hand_body": HAND_BODY,
        "rigid_geoms": rigid_names, "soft_geoms": soft_names,
        "soft_thickness": float(t_soft), "soft_thicknesses": soft_t,
        "pad_solref": {k: (-v[0], -v[1]) for k, v in solrefs.items()}, "pad_stiffness": stiff,
        "joints": joints, "actuators": joints, "ctrl_closed": ctrl_closed, "ctrl_open": ctrl_open,
        "kp": kp, "joint_damping": damping,
        "qpos0": qpos0, "qpos_object": np.arange(qa, qa + 7), "qvel_object": np.arange(va, va + 6),
        "qpos_hand": np.arange(ha, ha + 7), "qvel_hand": np.arange(hv, hv + 6),
        "qpos_joints": qpos_joints, "object_pose": (pos, quat),
        "region": region, "circumradius": float(shape.circumradius()),
        "hold_tolerance": spec.hold_tolerance(t_soft, float(shape.circumradius())),
        "soft_time_constant": tau, "recovery_time": spec.recovery(tau),
        "gravity": g_scale * spec.gravity * gdir + 0.0,
        "dimension": 3,
        "object_body_id": int(mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "object")),
        "symmetry": shape.symmetry(),
    }
    return xml, info
