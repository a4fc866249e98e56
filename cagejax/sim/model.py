"""MJCF of a 2D scene, from the same parameters as its SDFs (docs/physics.md).

The scene is planar: the plane z = 0 of MuJoCo's world is the hand frame's plane at the start (the
hand frame's x, y are the world's x, y). Gravity is off in the model (``gravity = 0``); the protocol
applies the object's weight as an external force on the object alone (the hand's weight is
compensated by its actuators, as with gravcomp), so one model serves every gravity direction.

- **Object**: one body with joints slide x, slide y, hinge z (the pose ``[x, y, θ]`` of the object in
  the hand frame is its initial ``qpos``). Geoms: the shape's ``mujoco_primitives()`` as prisms
  ``thickness`` thick (boxes; discs as capsules along z, exact in the plane, because MJX 3.17 has no
  cylinder–box pair; convex pieces as convex meshes). Mass and inertia from the shape's SDF area
  (grid integration) × ``density`` × ``thickness``, so overlapping pieces are not counted twice.
- **Hand**: the family's ``mujoco_layout()``: actuated anchor bodies (gripper base, or each robot) on
  slide x/y joints, finger bodies on slide x relative to the base; position actuators with
  ``kp = m (2π·20 Hz)²`` (robots 5 Hz) and critically damped joint damping ``2√(kp m)`` (integrated
  implicitly by Euler). Hand parts are prisms ``2·thickness`` thick, so every contact with the
  object is on their side faces.
- **Contacts**: only hand–object pairs (object geoms ``contype 1, conaffinity 0``; hand geoms
  ``contype 0, conaffinity 1``): no hand self-collision, no object self-collision. Hand geoms have
  priority 1, so their friction, solref and solimp apply: rigid ``(rigid_timeconst, 1)`` (MuJoCo's
  time-constant form: stiff whatever the masses). Soft geoms: see *Pads* below.
- **MJX contact budget**: ``spec.max_geom_pairs`` / ``spec.max_contact_points`` are written as
  MJX's custom numerics of those names (classic MuJoCo ignores them): MJX runs its narrow phase on
  the closest pairs only and hands the solver the deepest points only (see
  :class:`cagejax.sim.spec.VerifySpec`); every allowed pair otherwise costs its 4 box–box points
  every step, touching or not.
- **Pads** (soft geoms): a foam pad is a linear spring-damper whose stiffness does not depend on the
  object's mass. Foam model: ``k = pad_modulus · pad_area / (softness · t)`` (N/m) per face contact,
  ``t`` the pad (foam) thickness (m) of the hand; the defaults (50 kPa, 1.2 cm², softness 1) give
  1000 N/m for the 6 mm pads of fig4: 3 N at 3 mm of squeeze. Damping ``c = pad_damping ·
  2√(k m)`` (N·s/m, m the object's mass: critical for 1). MuJoCo's constraint is written in
  acceleration space, so neither its positive nor its direct (negative) ``solref`` is a force per
  metre: at rest a contact row's force is ``k_acc · imp² · r / ((1 − imp) · w)`` (``w``: the row's
  inverse weight from ``body_invweight0``; pyramidal cone: ``w = 2μ²(1 + μ²)(w₁ + w₂)/impratio``,
  ``2(condim − 1) = 4`` rows per point). :func:`pad_solref` inverts that: with a constant impedance
  ``imp = pad_impedance`` (solimp ``(imp, imp, t)``) and the direct form ``solref = (−S, −D)``
  (``k_acc = S/imp²``, ``b = D/imp``) the point stiffness is exactly ``S·2·impratio / ((1 −
  imp)(1 + μ²)μ²(w₁ + w₂))``; ``S`` and ``D`` are set per soft geom so that the 4 points of a face
  contact (box–box and box–mesh faces of the prisms) sum to ``k`` and ``c``. An impedance close to 1
  keeps the pads' soft friction from creeping (the sliding speed under a tangential load ``F`` is
  ``∝ F (1 − imp) / b``): 0.99 by default. MJX evaluates the direct form with the same formulas
  (``mjx._src.constraint._kbi``).
- **Floor** (mobile robots): dry friction on the object's joints, ``frictionloss = floor_friction ·
  m g`` on the slides and ``floor_friction · m g · r_g`` on the hinge (``r_g``: radius of gyration).

:func:`deviation` measures how far the primitive decomposition's boundary lies from the SDF shape.
"""

from __future__ import annotations

import math

import numpy as np

from ..caging import Scene
from ..geometry import sampling
from .spec import VerifySpec

SERVO_HZ = {"parallel_gripper": 20.0, "disc_robots": 5.0}


def _fmt(*v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _primitive_sdf(prims, p: np.ndarray) -> np.ndarray:
    """SDF (m) of the union of 2D primitives at points ``p[N, 2]`` (host, float64)."""
    out = np.full(len(p), np.inf)
    for q in prims:
        if q["type"] == "box":
            c, h = np.asarray(q["center"]), np.asarray(q["half"])
            d = np.abs(p - c) - h
            v = np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(np.max(d, axis=1), 0)
        elif q["type"] == "disc":
            v = np.linalg.norm(p - np.asarray(q["center"]), axis=1) - q["radius"]
        else:                                   # convex polygon, counter-clockwise
            v = _convex_sdf(np.asarray(q["vertices"], np.float64), p)
        out = np.minimum(out, v)
    return out


def _convex_sdf(v: np.ndarray, p: np.ndarray) -> np.ndarray:
    a, b = v, np.roll(v, -1, 0)
    e = b - a
    w = p[:, None, :] - a[None]
    t = np.clip(np.sum(w * e, -1) / np.sum(e * e, -1), 0, 1)
    dist = np.linalg.norm(w - t[..., None] * e, axis=-1).min(1)
    cross = e[None, :, 0] * w[..., 1] - e[None, :, 1] * w[..., 0]
    inside = np.all(cross >= 0, axis=1) if _area(v) > 0 else np.all(cross <= 0, axis=1)
    return np.where(inside, -dist, dist)


def _area(v: np.ndarray) -> float:
    return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def _primitive_boundary(prims, spacing: float) -> np.ndarray:
    pts = []
    for q in prims:
        if q["type"] == "box":
            (cx, cy), (hx, hy) = q["center"], q["half"]
            v = np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])
            pts.append(sampling.polyline(v, spacing))
        elif q["type"] == "disc":
            pts.append(sampling.ellipse(q["radius"], q["radius"], spacing) + np.asarray(q["center"]))
        else:
            pts.append(sampling.polyline(np.asarray(q["vertices"], np.float64), spacing))
    return np.concatenate(pts, 0)


def deviation(shape, prims=None, spacing: float | None = None) -> float:
    """Largest distance (m) between the boundary of the primitive decomposition and the SDF shape:
    ``max(max_{p∈∂shape} |sdf_prims(p)|, max_{p∈∂prims, on the union's boundary} |sdf_shape(p)|)``,
    sampled at ``spacing`` (default circumradius/2000; sampling adds at most spacing/2)."""
    prims = shape.mujoco_primitives() if prims is None else prims
    h = spacing or shape.circumradius() / 2000.0
    a = np.asarray(shape.boundary_samples(h), np.float64)
    d1 = np.abs(_primitive_sdf(prims, a))
    b = _primitive_boundary(prims, h)
    on_union = _primitive_sdf(prims, b) > -1e-9          # drop points buried inside another piece
    b = b[on_union]
    b32 = b.astype(np.float32)
    d2 = np.abs(np.asarray(shape.sdf_xy(b32[:, 0], b32[:, 1]), np.float64))
    # the shape SDF is float32: anything below its resolution is 0
    return float(max(d1.max(), d2.max() if len(d2) else 0.0))


def mass_properties(shape, density: float, thickness: float, n: int = 400) -> dict:
    """Mass (kg), centre of mass (m, object frame) and inertia about it (kg m², z axis) of the
    shape's prism, by midpoint integration of ``sdf < 0`` on an ``n × n`` grid over its bounding
    square (relative error ~1/n)."""
    r = shape.circumradius()
    c = (np.arange(n) + 0.5) / n * 2 * r - r
    x, y = np.meshgrid(c, c, indexing="ij")
    inside = np.asarray(shape.sdf_xy(x.astype(np.float32), y.astype(np.float32))) < 0
    cell = (2 * r / n) ** 2
    area = inside.sum() * cell
    m = density * thickness * area
    com = np.array([x[inside].mean(), y[inside].mean()])
    izz = density * thickness * cell * float(np.sum((x[inside] - com[0]) ** 2 + (y[inside] - com[1]) ** 2))
    return {"mass": float(m), "com": (float(com[0]), float(com[1])), "izz": izz, "area": float(area)}


def _geom(name, prim, half_z, cls, mesh_name=None, pos=(0.0, 0.0)) -> str:
    px, py = pos
    if prim["type"] == "box":
        (cx, cy), (hx, hy) = prim["center"], prim["half"]
        return (f'<geom name="{name}" class="{cls}" type="box" pos="{_fmt(px + cx, py + cy, 0)}" '
                f'size="{_fmt(hx, hy, half_z)}"/>')
    if prim["type"] == "disc":
        cx, cy = prim["center"]
        return (f'<geom name="{name}" class="{cls}" type="capsule" pos="{_fmt(px + cx, py + cy, 0)}" '
                f'size="{_fmt(prim["radius"], half_z)}"/>')
    return f'<geom name="{name}" class="{cls}" type="mesh" mesh="{mesh_name}" pos="{_fmt(px, py, 0)}"/>'


POINTS_PER_FACE = 4          # MuJoCo's box-box / box-mesh face contact of two prisms: the overlap's corners


def pad_solref(spec: VerifySpec, pad_thickness: float, mass: float, invweight: float,
               friction: float, impratio: float = 1.0, cone: str = "elliptic") -> tuple[float, float]:
    """MuJoCo direct-form ``solref = (−S, −D)`` of a pad contact (constant impedance
    ``spec.pad_impedance``) that makes a face contact (``POINTS_PER_FACE`` points) a spring of
    ``spec.pad_stiffness(pad_thickness)`` N/m with ``spec.pad_damping`` × critical damping for an object
    of ``mass`` kg. ``invweight``: ``w₁ + w₂``, the two bodies' ``body_invweight0`` (1/kg); ``friction``:
    the contact's sliding friction μ (condim 3); ``cone``: MuJoCo's friction cone. See the module
    docstring."""
    imp = spec.pad_impedance
    k_face = spec.pad_stiffness(pad_thickness)
    c_face = spec.pad_damping * 2.0 * math.sqrt(k_face * mass)
    k_point, c_point = k_face / POINTS_PER_FACE, c_face / POINTS_PER_FACE
    if cone == "elliptic":              # one normal row, inverse weight w1 + w2
        w_row, rows = invweight, 1
    else:                               # 4 pyramid edges, each w = 2μ²(1 + μ²)(w1 + w2)/impratio
        mu = max(float(friction), 1e-5)
        w_row, rows = 2.0 * mu * mu * (1.0 + mu * mu) * invweight / impratio, 4
    s = k_point * (1.0 - imp) * w_row / rows
    return s, s * c_point / k_point


def _mjx_numerics(spec: VerifySpec) -> list[str]:
    """MJX's custom numerics ``max_contact_points`` / ``max_geom_pairs`` (0 = not written; classic
    MuJoCo ignores them): one ``<custom>`` line, or none."""
    nums = [(k, v) for k, v in (("max_contact_points", spec.max_contact_points),
                                ("max_geom_pairs", spec.max_geom_pairs)) if v > 0]
    if not nums:
        return []
    return ["  <custom>" + "".join(f'<numeric name="{k}" data="{v}"/>' for k, v in nums) + "</custom>"]


def _hand_prim(part) -> dict:
    if len(part) == 5:
        cx, cy, hx, hy, _ = part
        return {"type": "box", "center": (cx, cy), "half": (hx, hy)}
    cx, cy, r, _ = part
    return {"type": "disc", "center": (cx, cy), "radius": r}


def build_model(scene: Scene, spec: VerifySpec = VerifySpec()) -> tuple[str, dict]:
    """MJCF (XML text) of a 2D scene and what the protocol needs to drive it.

    ``info`` (SI units): ``deviation`` (m, primitive decomposition vs SDF shape), ``object_body``,
    ``object_geoms``, ``hand_geoms`` (soft ones in ``soft_geoms``), ``anchor_bodies`` (actuated
    bodies whose positions define the hand frame), ``anchor_closed`` ``[A, 2]`` (their closed
    positions in the hand frame), ``anchor_open`` ``[A, 2]`` (open offsets), ``finger_open`` ``[F]``,
    ``actuators`` (names, in ``ctrl`` order: anchor x, y per anchor, then fingers), ``qpos_object``
    (indices of x, y, θ in qpos), ``qpos_anchor`` ``[A, 2]``, ``qpos_finger``, ``qvel_object``,
    ``object_pose`` (initial ``[x, y, θ]``), ``mass`` (kg), ``weight`` (N, under ``spec.gravity``),
    ``region`` (``[[xmin, ymin], [xmax, ymax]]``, hand frame: the bounding box of the hand's parts the
    object's origin must stay in), ``soft_thickness`` (m, the hand's pads / foam; 0 without),
    ``circumradius`` (m, the object's), ``hold_tolerance`` (``(m, rad)``, see
    :meth:`VerifySpec.hold_tolerance`), ``soft_time_constant`` (s, ``pad_damping / pad_stiffness``;
    0 without soft geoms), ``recovery_time`` (s, :meth:`VerifySpec.recovery`), ``floor`` (bool),
    ``family``, ``thickness``, ``pad_stiffness`` (N/m per face contact) and ``pad_damping`` (N·s/m)
    of the foam model, ``pad_solref`` (soft geom name → the direct-form ``(S, D)`` written as
    ``solref="−S −D"``).
    """
    if len(scene.pose) != 3:
        raise ValueError("build_model handles 2D scenes (pose [x, y, θ])")
    shape, hand = scene.shape, scene.hand
    layout = hand.mujoco_layout(spec.open_factor)
    prims = shape.mujoco_primitives()
    t = spec.thickness
    mp = mass_properties(shape, spec.density, t)
    weight = mp["mass"] * spec.gravity
    soft_t = max(float(layout["soft_thickness"]), 1e-4)
    hz = SERVO_HZ.get(hand.name, 10.0)
    omega = 2 * math.pi * hz

    assets, obj_geoms = [], []
    obj_names = []
    for i, q in enumerate(prims):
        name = f"object_g{i}"
        mesh = None
        if q["type"] == "convex":
            mesh = f"object_mesh{i}"
            v = np.asarray(q["vertices"], np.float64)
            verts = np.concatenate([np.c_[v, np.full(len(v), -t / 2)], np.c_[v, np.full(len(v), t / 2)]])
            assets.append(f'<mesh name="{mesh}" vertex="{_fmt(*verts.ravel())}"/>')
        obj_geoms.append(_geom(name, q, t / 2, "object", mesh))
        obj_names.append(name)

    floor = bool(layout["floor"])
    fl_slide = spec.floor_friction * weight if floor else 0.0
    r_g = math.sqrt(mp["izz"] / mp["mass"])
    fl_hinge = fl_slide * r_g
    x0, y0, th0 = (float(v) for v in scene.pose)
    ixy = mp["izz"] / 2 + mp["mass"] * t * t / 12
    body_lines = [
        '<body name="object">',
        f'  <joint name="object_x" type="slide" axis="1 0 0" frictionloss="{_fmt(fl_slide)}"/>',
        f'  <joint name="object_y" type="slide" axis="0 1 0" frictionloss="{_fmt(fl_slide)}"/>',
        f'  <joint name="object_theta" type="hinge" axis="0 0 1" frictionloss="{_fmt(fl_hinge)}"/>',
        f'  <inertial pos="{_fmt(*mp["com"], 0)}" mass="{_fmt(mp["mass"])}" diaginertia="{_fmt(ixy, ixy, mp["izz"])}"/>',
        *["  " + g for g in obj_geoms],
        "</body>",
    ]

    hand_names, soft_names, actuators, act_lines = [], [], [], []
    finger_mass = sum(f["mass"] for f in layout["fingers"])

    def parts_xml(body, parts):
        lines = []
        for j, part in enumerate(parts):
            soft = bool(part[-1])
            name = f"{body}_{'soft' if soft else 'rigid'}{j}"
            g = _geom(name, _hand_prim(part), t, "soft" if soft else "rigid")
            if soft:                    # per-geom direct solref, filled in once invweights are known
                g = g.replace("/>", f' solref="@{name}@"/>')
            lines.append("    " + g)
            hand_names.append(name)
            if soft:
                soft_names.append(name)
        return lines

    anchors = layout["anchors"]
    for k, a in enumerate(anchors):
        moved = a["mass"] + (finger_mass if k == 0 else 0.0)
        kp = moved * omega ** 2
        damp = 2 * math.sqrt(kp * moved)
        body_lines.append(f'<body name="{a["name"]}" pos="{_fmt(*a["pos"], 0)}">')
        for ax, axis in (("x", "1 0 0"), ("y", "0 1 0")):
            j = f'{a["name"]}_{ax}'
            body_lines.append(f'    <joint name="{j}" type="slide" axis="{axis}" damping="{_fmt(damp)}"/>')
            act_lines.append(f'<position name="{j}" joint="{j}" kp="{_fmt(kp)}"/>')
            actuators.append(j)
        body_lines.append(f'    <inertial pos="0 0 0" mass="{_fmt(a["mass"])}" diaginertia="1e-4 1e-4 1e-4"/>')
        body_lines += parts_xml(a["name"], a["parts"])
        if k == 0:
            for f in layout["fingers"]:
                kp_f = f["mass"] * omega ** 2
                body_lines.append(f'    <body name="{f["name"]}" pos="{_fmt(*f["pos"], 0)}">')
                j = f'{f["name"]}_x'
                body_lines.append(f'      <joint name="{j}" type="slide" axis="1 0 0" '
                                  f'damping="{_fmt(2 * math.sqrt(kp_f * f["mass"]))}"/>')
                body_lines.append(f'      <inertial pos="0 0 0" mass="{_fmt(f["mass"])}" diaginertia="1e-5 1e-5 1e-5"/>')
                body_lines += ["  " + s for s in parts_xml(f["name"], f["parts"])]
                body_lines.append("    </body>")
                act_lines.append(f'<position name="{j}" joint="{j}" kp="{_fmt(kp_f)}"/>')
                actuators.append(j)
        body_lines.append("</body>")

    xml = "\n".join([
        f'<mujoco model="cagejax_{scene.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_fmt(spec.dt)}" gravity="0 0 0" integrator="Euler" cone="{spec.cone}" impratio="{_fmt(spec.impratio)}" '
        f'solver="Newton" iterations="{spec.solver_iterations}" ls_iterations="{spec.solver_ls_iterations}" '
        f'tolerance="{_fmt(spec.solver_tolerance)}">',
        '    <flag contact="enable"/>',
        '  </option>',
        *_mjx_numerics(spec),
        '  <default>',
        '    <default class="object"><geom contype="1" conaffinity="0" condim="3" priority="0" '
        'friction="0.5 0.005 0.0001" rgba="0.85 0.37 0.0 1"/></default>',
        f'    <default class="rigid"><geom contype="0" conaffinity="1" condim="3" priority="1" '
        f'friction="{_fmt(spec.rigid_friction)} 0.005 0.0001" solref="{_fmt(spec.rigid_timeconst, 1)}" '
        f'solimp="0.9 0.95 0.001" rgba="0.3 0.3 0.35 1"/></default>',
        f'    <default class="soft"><geom contype="0" conaffinity="1" condim="3" priority="1" '
        f'friction="{_fmt(spec.soft_friction)} 0.005 0.0001" '
        f'solimp="{_fmt(spec.pad_impedance, spec.pad_impedance, soft_t)}" rgba="0.0 0.45 0.7 0.6"/></default>',
        '  </default>',
        '  <asset>', *["    " + a for a in assets], '  </asset>',
        '  <worldbody>', *["    " + b for b in body_lines], '  </worldbody>',
        '  <actuator>', *["    " + a for a in act_lines], '  </actuator>',
        '</mujoco>',
    ])

    import mujoco
    probe = xml
    for name in soft_names:
        probe = probe.replace(f'solref="@{name}@"', 'solref="0.02 1"')
    mjm = mujoco.MjModel.from_xml_string(probe)
    obj_body = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "object")
    pad_solrefs = {}
    for name in soft_names:
        gid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, name)
        w = float(mjm.body_invweight0[obj_body, 0] + mjm.body_invweight0[mjm.geom_bodyid[gid], 0])
        sr = pad_solref(spec, soft_t, mp["mass"], w, spec.soft_friction, float(mjm.opt.impratio), spec.cone)
        pad_solrefs[name] = sr
        xml = xml.replace(f'solref="@{name}@"', f'solref="{_fmt(-sr[0], -sr[1])}"')

    def qadr(name):
        return int(mjm.jnt_qposadr[mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, name)])

    fingers = layout["fingers"]
    qpos_object = np.array([qadr("object_x"), qadr("object_y"), qadr("object_theta")])
    qpos_anchor = np.array([[qadr(f'{a["name"]}_x'), qadr(f'{a["name"]}_y')] for a in anchors], int)
    qpos_finger = np.array([qadr(f'{f["name"]}_x') for f in fingers], int)
    qvel_object = np.array([int(mjm.jnt_dofadr[mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, n)])
                            for n in ("object_x", "object_y", "object_theta")])
    qpos0 = np.zeros(mjm.nq)
    qpos0[qpos_object] = (x0, y0, th0)
    for k, a in enumerate(anchors):
        qpos0[qpos_anchor[k]] = a["open"]
    for k, f in enumerate(fingers):
        qpos0[qpos_finger[k]] = f["open"]
    rigid, soft = hand.rigid_parts(), hand.soft_parts()
    region = rigid.bounds()
    if bool(np.any(np.asarray(soft.active()))):
        sb = soft.bounds()
        region = np.stack([np.minimum(region[0], sb[0]), np.maximum(region[1], sb[1])])
    info = {
        "deviation": deviation(shape, prims),
        "family": hand.name,
        "object_body": "object",
        "object_geoms": obj_names,
        "hand_geoms": hand_names,
        "soft_geoms": soft_names,
        "anchor_bodies": [a["name"] for a in anchors],
        "anchor_closed": np.array([a["pos"] for a in anchors], np.float64),
        "anchor_open": np.array([a["open"] for a in anchors], np.float64),
        "finger_open": np.array([f["open"] for f in fingers], np.float64),
        "actuators": actuators,
        "qpos_object": qpos_object,
        "qpos_anchor": qpos_anchor,
        "qpos_finger": qpos_finger,
        "qvel_object": qvel_object,
        "qpos0": qpos0,
        "object_body_id": int(mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "object")),
        "object_pose": np.array([x0, y0, th0]),
        "mass": mp["mass"],
        "weight": weight,
        "region": region,
        "floor": floor,
        "soft_thickness": float(layout["soft_thickness"]),
        "circumradius": float(shape.circumradius()),
        "hold_tolerance": spec.hold_tolerance(float(layout["soft_thickness"]), float(shape.circumradius())),
        "thickness": t,
        "servo_hz": hz,
        "pad_stiffness": spec.pad_stiffness(soft_t),
        "pad_damping": spec.pad_damping * 2.0 * math.sqrt(spec.pad_stiffness(soft_t) * mp["mass"]),
        "pad_solref": pad_solrefs,
    }
    tau = info["pad_damping"] / info["pad_stiffness"] if soft_names else 0.0
    info["soft_time_constant"] = tau
    info["recovery_time"] = spec.recovery(tau)
    return xml, info
