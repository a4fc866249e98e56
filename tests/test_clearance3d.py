"""The 3D clearance kernel and its certified cell bounds, against independent NumPy evaluations and
closed forms: raw terms, soundness of the bounds at poses sampled inside cells, skeleton against
boundary samples, invariances, and checks that the h/2 and the hand-in-object terms are needed."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from cagejax.cspace import clearance3d as c3
from cagejax.geometry.parts3d import Parts3D
from cagejax.hands3d import Primitives3D
from cagejax.shapes3d import Cuboid, Dumbbell, Ellipsoid, SolidCylinder, Sphere, Torus

# --- NumPy float64 references --------------------------------------------------------------------


def quat_matrix(q):
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def quat_mul(p, q):
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw], -1)


def box_sdf(local, half):
    q = np.abs(local) - half
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(np.max(q, -1), 0)


def axial(p, a, b):
    length = np.linalg.norm(b - a)
    u = (b - a) / length
    d = p - 0.5 * (a + b)
    z = d @ u
    return np.linalg.norm(d - z[..., None] * u, axis=-1), z, length


def parts_sdf_np(parts: Parts3D, p):
    """Union SDF of the active parts at ``p[..., 3]`` (float64, each primitive's exact SDF)."""
    p = np.asarray(p, np.float64)
    vals = [np.full(p.shape[:-1], np.inf)]
    f = lambda name: np.asarray(getattr(parts, name), np.float64)  # noqa: E731
    for row, on in zip(f("boxes"), np.asarray(parts.box_active)):
        if on:
            vals.append(box_sdf((p - row[0:3]) @ quat_matrix(row[6:10]), row[3:6]))
    for row, on in zip(f("spheres"), np.asarray(parts.sphere_active)):
        if on:
            vals.append(np.linalg.norm(p - row[0:3], axis=-1) - row[3])
    for row, on in zip(f("capsules"), np.asarray(parts.capsule_active)):
        if on:
            a, b = row[0:3], row[3:6]
            t = np.clip((p - a) @ (b - a) / max((b - a) @ (b - a), 1e-300), 0, 1)
            vals.append(np.linalg.norm(p - a - t[..., None] * (b - a), axis=-1) - row[6])
    for row, on in zip(f("cylinders"), np.asarray(parts.cylinder_active)):
        if on:
            rho, z, length = axial(p, row[0:3], row[3:6])
            d = np.stack([rho - row[6], np.abs(z) - length / 2], -1)
            vals.append(np.minimum(np.max(d, -1), 0) + np.linalg.norm(np.maximum(d, 0), axis=-1))
    for row, on in zip(f("tori"), np.asarray(parts.torus_active)):
        if on:
            u = row[3:6] / np.linalg.norm(row[3:6])
            d = p - row[0:3]
            z = d @ u
            rho = np.linalg.norm(d - z[..., None] * u, axis=-1)
            vals.append(np.hypot(rho - row[6], z) - row[7])
    return np.min(np.stack(vals), 0)


def shape_sdf_np(shape, p):
    p = np.asarray(p, np.float64)
    if isinstance(shape, Sphere):
        return np.linalg.norm(p, axis=-1) - float(shape.radius)
    if isinstance(shape, Cuboid):
        return box_sdf(p, np.asarray(shape.half_size, np.float64))
    if isinstance(shape, Torus):
        return np.hypot(np.hypot(p[..., 0], p[..., 1]) - float(shape.major_radius), p[..., 2]) - float(
            shape.minor_radius)
    if isinstance(shape, SolidCylinder):
        d = np.stack([np.hypot(p[..., 0], p[..., 1]) - float(shape.radius),
                      np.abs(p[..., 2]) - 0.5 * float(shape.height)], -1)
        return np.minimum(np.max(d, -1), 0) + np.linalg.norm(np.maximum(d, 0), axis=-1)
    raise TypeError(shape)


def raw_np(geom, pos, quat):
    """The six raw terms by dense float64 evaluation of the module's definitions."""
    rot = quat_matrix(quat)                                              # [N, 3, 3]
    s = np.asarray(geom.samples, np.float64)[:geom.sample_count]
    world = np.einsum("nij,mj->nmi", rot, s[:, :3]) + pos[:, None]        # [N, M, 3]
    rows = []
    for parts_list in ([geom.rigid], [geom.rigid, geom.soft]):
        obj = np.min([np.min(parts_sdf_np(p, world) - s[:, 3], 1) for p in parts_list], 0)
        his, los = [np.full(len(pos), np.inf)], [np.full(len(pos), np.inf)]
        for parts in parts_list:
            refs = np.asarray(parts.reference_points(), np.float64)      # [P, 8, 3]
            act = np.asarray(parts.active())
            for k in range(len(refs)):
                if act[k]:
                    local = np.einsum("nji,nmj->nmi", rot, refs[k][None] - pos[:, None])
                    v = shape_sdf_np(geom.shape, local)
                    his.append(v.max(1))
                    los.append(v.min(1))
        rows += [obj, np.min(his, 0), np.min(los, 0)]
    return np.stack(rows)


# --- random scenes -------------------------------------------------------------------------------


def random_quat(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def random_hand(rng, scale=0.04):
    """A primitives hand of fixed structure (one compiled shape) and random geometry (m)."""
    u = lambda lo, hi, n=None: np.asarray(rng.uniform(lo, hi, n)).tolist()  # noqa: E731
    centre = lambda: u(-scale, scale, 3)  # noqa: E731
    rigid = [{"box": {"center": centre(), "half_size": u(0.003, 0.02, 3), "quat": random_quat(rng, 1)[0].tolist()}},
             {"sphere": {"center": centre(), "radius": u(0.002, 0.015)}},
             {"capsule": {"from": centre(), "to": centre(), "radius": u(0.002, 0.01)}},
             {"cylinder": {"from": centre(), "to": centre(), "radius": u(0.002, 0.01)}},
             {"torus": {"center": centre(), "axis": u(-1, 1, 3), "major_radius": u(0.01, 0.03),
                        "minor_radius": u(0.002, 0.008)}}]
    soft = [{"box": {"center": centre(), "half_size": u(0.002, 0.01, 3)}},
            {"capsule": {"from": centre(), "to": centre(), "radius": u(0.001, 0.006)}}]
    hand = Primitives3D.from_params({"rigid": rigid, "soft": soft})
    return hand.rigid_parts(), hand.soft_parts()


def random_poses(rng, n, reach=0.04):
    return rng.uniform(-reach, reach, (n, 3)), random_quat(rng, n)


def poses_in_cell(rng, centre_pos, centre_quat, hw, alpha, n):
    """``n`` poses of the cell: translations in the box, rotations ``R_c R(axis, φ)`` with ``φ <= α``
    (a quarter of them at ``φ = α`` and on box corners, where the bound is tightest)."""
    t = centre_pos + rng.uniform(-1, 1, (n, 3)) * hw
    phi = rng.uniform(0, alpha, n)
    k = n // 4
    t[:k] = centre_pos + rng.choice([-1.0, 1.0], (k, 3)) * hw
    phi[:k] = alpha
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    dq = np.concatenate([np.cos(phi / 2)[:, None], np.sin(phi / 2)[:, None] * axis], 1)
    return t, quat_mul(np.broadcast_to(centre_quat, dq.shape), dq)


RAW_SHAPES = [(Cuboid.build([0.03, 0.02, 0.012]), 0.004), (Torus.build(0.025, 0.006), 0.002),
              (SolidCylinder.build(0.012, 0.03), 0.004), (Sphere.build(0.015), 0.002)]


@pytest.mark.parametrize("shape,spacing", RAW_SHAPES,
                         ids=lambda v: type(v).__name__ if not isinstance(v, float) else "")
def test_raw_terms_match_dense_numpy(shape, spacing):
    """obj/out/in for rigid and rigid ∪ soft equal a float64 evaluation of their definitions, to within
    the rounding allowance (which this also checks is not too small)."""
    rng = np.random.default_rng(7)
    for _ in range(2):
        rigid, soft = random_hand(rng)
        geom = c3.geometry(shape, rigid, soft, spacing)
        pos, quat = random_poses(rng, 96)
        raw, ref = c3.evaluate(geom, pos, quat), raw_np(geom, pos, quat)
        assert np.all(np.isfinite(raw))
        np.testing.assert_array_less(np.abs(raw - ref), geom.rounding)
        assert np.any(ref[2] < 0) and np.any(ref[0] < 0) and np.any(ref[0] > 0)   # the scenes touch


def check_sound(geom, cells, rng, truth, raw_hook=None, per_cell=24, both=True):
    """Sample poses in each cell ``(pos, quat, hw, α)``; return the count of poses where the exact
    ``(overlap, distance) = truth(pos, quat)`` contradicts the bounds: apart at distance ``d`` needs
    ``lower <= d <= upper``, overlapping needs ``lower <= 0`` (both rigid and rigid ∪ soft)."""
    bad = 0
    checked = np.zeros(2, int)
    for cp, cq, hw, alpha in cells:
        raw = c3.evaluate(geom, cp[None], cq[None])
        if raw_hook is not None:
            raw = raw_hook(raw)
        forms = [c3.bounds(geom, raw, cp[None], hw, alpha)[:, 0]]
        if raw_hook is None:         # the engine's per-point form too, never looser than the common-δ one
            cell = c3.evaluate(geom, cp[None], cq[None], cells=(hw, alpha))[:, 0]
            tiny = 1e-7
            assert np.all(cell[[0, 3]] >= forms[0][[0, 3]] - tiny) and np.all(cell[[2, 5]] <= forms[0][[2, 5]] + tiny)
            forms.append(cell)
        t, q = poses_in_cell(rng, cp, cq, hw, alpha, per_cell)
        for b in forms:
            for which, (lo, up) in enumerate(((b[0], b[2]), (b[3], b[5]))):
                overlap, d = truth(t, q, which)
                tiny = 1e-9
                bad += int(np.sum(overlap & (lo > tiny)))
                bad += int(np.sum(~overlap & ((d < lo - tiny) | (d > up + tiny))))
                checked += [int(np.sum(overlap)), int(np.sum(~overlap))]
    assert checked.min() > 0 or not both, checked       # both cases occur
    return bad


def random_cells(rng, n, reach, hw_max, alpha_max):
    pos, quat = random_poses(rng, n, reach)
    hw = rng.uniform(0, hw_max, (n, 3))
    alpha = rng.uniform(0, alpha_max, n)
    return list(zip(pos, quat, hw, alpha))


def sphere_truth(rigid, soft, radius):
    def truth(t, q, which):
        v = parts_sdf_np(rigid, t)
        if which:
            v = np.minimum(v, parts_sdf_np(soft, t))
        return v < radius, v - radius            # exact: the ball is apart iff its centre is r away
    return truth


@pytest.mark.parametrize("use_skeleton", [True, False], ids=["skeleton", "surface"])
def test_bounds_sound_sphere_object(use_skeleton):
    """A ball against random primitive hands: at every pose sampled in random cells (far ones included)
    the exact distance lies within [lower, upper]; an overlap never has lower > 0."""
    rng = np.random.default_rng(11)
    shape = Sphere.build(0.012)
    for _ in range(2):
        rigid, soft = random_hand(rng)
        geom = c3.geometry(shape, rigid, soft, 0.01, translation_box=[[-0.15] * 3, [0.15] * 3],
                           use_skeleton=use_skeleton)
        cells = random_cells(rng, 40, 0.05, 0.004, 0.5) + random_cells(rng, 8, 0.1, 0.02, 3.0)
        assert check_sound(geom, cells, rng, sphere_truth(rigid, soft, 0.012)) == 0


def spheres_hand(rng, n=6):
    centres = rng.uniform(-0.025, 0.025, (n, 3))
    radii = rng.uniform(0.001, 0.008, n)
    rows = np.concatenate([centres, radii[:, None]], 1)
    rows[0] = [0.0, 0.0, 0.0, 0.002]           # a small ball the cuboid swallows near the origin
    return Parts3D.make(spheres=rows[:4]), Parts3D.make(spheres=rows[4:])


def cuboid_truth(shape, rigid, soft):
    half = np.asarray(shape.half_size, np.float64)

    def truth(t, q, which):
        rows = [np.asarray(rigid.spheres, np.float64)] + ([np.asarray(soft.spheres, np.float64)] if which else [])
        rows = np.concatenate(rows)
        rot = quat_matrix(q)
        local = np.einsum("nji,nkj->nki", rot, rows[None, :, :3] - t[:, None])   # sphere centres, object frame
        d = np.min(box_sdf(local, half) - rows[:, 3], 1)   # exact: box SDF at a centre minus the radius
        return d < 0, d
    return truth


def cuboid_scene(rng, hand_skeleton=False):
    shape = Cuboid.build([0.04, 0.025, 0.015])
    rigid, soft = spheres_hand(rng)
    geom = c3.geometry(shape, rigid, soft, 0.012, translation_box=[[-0.15] * 3, [0.15] * 3],
                       use_hand_skeleton=hand_skeleton)
    return shape, rigid, soft, geom


@pytest.mark.parametrize("hand_skeleton", [False, True], ids=["samples", "hand-skeleton"])
def test_bounds_sound_cuboid_with_rotations(hand_skeleton):
    """A cuboid (coarse boundary samples, or the hand's balls seen through their centres) against balls
    that it can swallow, in cells with rotations up to 0.6 rad: the exact distance lies within the
    bounds at every sampled pose."""
    rng = np.random.default_rng(5)
    for _ in range(3):
        shape, rigid, soft, geom = cuboid_scene(rng, hand_skeleton)
        assert (geom.sampled_rigid.count == 0) == hand_skeleton
        cells = random_cells(rng, 40, 0.03, 0.003, 0.6) + random_cells(rng, 10, 0.004, 0.001, 0.3)
        assert check_sound(geom, cells, rng, cuboid_truth(shape, rigid, soft)) == 0


def skeleton_truth(shape, rigid, soft):
    """Exact distance of a skeleton object (a union of balls, capsules, tori) to ball parts: the
    object's SDF is exact outside, so ``min_k sdf_O(c_k) − r_k`` over the parts' centres."""
    skel = shape.skeleton()

    def truth(t, q, which):
        rows = [np.asarray(rigid.spheres, np.float64)] + ([np.asarray(soft.spheres, np.float64)] if which else [])
        rows = np.concatenate(rows)
        local = np.einsum("nji,nkj->nki", quat_matrix(q), rows[None, :, :3] - t[:, None])
        d = np.min(parts_sdf_np(skel, local) - rows[:, 3], 1)
        return d < 0, d
    return truth


@pytest.mark.parametrize("shape", [Dumbbell.build(0.012, 0.004, 0.05), Torus.build(0.025, 0.006)],
                         ids=["dumbbell", "torus"])
def test_bounds_sound_skeleton_with_rotations(shape):
    """A skeleton object (each skeleton point moved by its own distance from the origin, not ρ) against
    balls, in cells with rotations up to 0.8 rad and centres off the hand's origin: the exact
    distance lies within the bounds at every sampled pose; the per-point form is strictly tighter
    than the common-δ one somewhere."""
    rng = np.random.default_rng(12)
    tighter = 0
    for _ in range(2):
        rigid, soft = spheres_hand(rng)
        geom = c3.geometry(shape, rigid, soft, 0.006, translation_box=[[-0.15] * 3, [0.15] * 3])
        assert geom.skeleton
        cells = random_cells(rng, 40, 0.03, 0.003, 0.8) + random_cells(rng, 10, 0.01, 0.001, 0.2)
        assert check_sound(geom, cells, rng, skeleton_truth(shape, rigid, soft)) == 0
        pos = np.array([c[0] for c in cells])
        quat = np.array([c[1] for c in cells])
        hw, alpha = np.array([c[2] for c in cells]), np.array([c[3] for c in cells])
        cell = c3.evaluate(geom, pos, quat, cells=(hw, alpha))
        common = c3.bounds(geom, c3.evaluate(geom, pos, quat), pos, hw, alpha)
        tighter += int(np.sum(cell[0] > common[0] + 1e-4))
    assert tighter > 0


def test_sample_error_term_is_needed():
    """Dropping the sampling error ``e`` (h/2) from ``lower`` gives unsound bounds on the same scenes."""
    rng = np.random.default_rng(5)
    bad = 0
    for _ in range(3):
        shape, rigid, soft, geom = cuboid_scene(rng)
        cells = random_cells(rng, 40, 0.03, 0.003, 0.6)
        bad += check_sound(dataclasses.replace(geom, sample_error=0.0), cells, rng, cuboid_truth(shape, rigid, soft))
    assert bad > 0


def test_hand_in_object_term_is_needed():
    """Dropping ``out`` (the hand's reference points tested against the object) from ``lower`` lets a
    swallowed ball pass as free: unsound on the same scenes."""
    rng = np.random.default_rng(5)

    def drop_out(raw):
        raw = raw.copy()
        raw[[1, 4]] = np.inf
        return raw
    shape = Cuboid.build([0.04, 0.025, 0.015])
    rigid = Parts3D.make(spheres=[[0.0, 0.0, 0.0, 0.002], [0.1, 0.0, 0.0, 0.005]])
    soft = Parts3D.make(spheres=[[0.0, 0.1, 0.0, 0.005]])
    geom = c3.geometry(shape, rigid, soft, 0.004, translation_box=[[-0.15] * 3, [0.15] * 3])
    cells = random_cells(rng, 20, 0.002, 0.0005, 0.05)
    assert check_sound(geom, cells, rng, cuboid_truth(shape, rigid, soft), both=False) == 0
    bad = check_sound(geom, cells, rng, cuboid_truth(shape, rigid, soft), raw_hook=drop_out, both=False)
    assert bad > 0


def box_shell(inner, wall):
    """Six slabs enclosing the cube ``|x|∞ <= inner`` (each slab covers its whole face)."""
    slabs = []
    for ax in range(3):
        for sg in (1.0, -1.0):
            c = np.zeros(3)
            c[ax] = sg * (inner + wall)
            hs = np.full(3, inner + 2 * wall)
            hs[ax] = wall
            slabs.append([*c, *hs])
    return Parts3D.make(boxes=slabs)


@pytest.mark.parametrize("use_skeleton", [True, False], ids=["skeleton", "surface"])
def test_sphere_in_box_shell_closed_form(use_skeleton):
    """A ball of radius R at ``c`` inside a cubic shell of inner half-size A: clearance
    ``A − R − max_i |c_i|``; the skeleton gives it exactly, boundary samples within ``e`` above it; the
    cell bounds enclose it at poses sampled in the cell."""
    big, radius, spacing = 0.05, 0.02, 0.004
    rigid, soft = box_shell(big, 0.005), Parts3D.make()
    geom = c3.geometry(Sphere.build(radius), rigid, soft, spacing, use_skeleton=use_skeleton)
    rng = np.random.default_rng(3)
    pos, quat = rng.uniform(-0.026, 0.026, (128, 3)), random_quat(rng, 128)   # apart from the shell
    exact = big - radius - np.max(np.abs(pos), 1)
    raw = c3.evaluate(geom, pos, quat)
    if use_skeleton:
        np.testing.assert_allclose(raw[0], exact, atol=geom.rounding)
    else:
        assert np.all(raw[0] >= exact - geom.rounding) and np.all(raw[0] <= exact + geom.sample_error)
    assert np.all(raw[1] > 0) and np.all(raw[2] > 0)          # the shell's corners are far outside the ball
    np.testing.assert_array_equal(raw[:3], raw[3:])           # no soft parts
    hw, alpha = np.array([0.002, 0.001, 0.003]), 0.2
    b = c3.evaluate(geom, pos[:16], quat[:16], cells=(hw, alpha))
    common = c3.bounds(geom, raw[:, :16], pos[:16], hw, alpha)
    if use_skeleton:   # the skeleton is the centre (|s| = 0): per-point motion drops the rotation term 2ρ sin(α/2)
        m = 2 * radius * np.sin(alpha / 2)
        np.testing.assert_allclose(b[[0, 2]], common[[0, 2]] + [[m], [-m]], atol=2e-6)
    assert np.all(b[0] >= common[0] - 1e-7) and np.all(b[2] <= common[2] + 1e-7)
    for i in range(16):
        t, _ = poses_in_cell(rng, pos[i], quat[i], hw, alpha, 32)
        d = big - radius - np.max(np.abs(t), 1)
        assert np.all(b[0, i] <= d) and np.all(d <= b[2, i])


@pytest.mark.parametrize("shape", [Torus.build(0.03, 0.007), Dumbbell.build(0.012, 0.005, 0.05)],
                         ids=["torus", "dumbbell"])
def test_skeleton_agrees_with_boundary_samples(shape):
    """Where the object is apart from the hand both forms bound the same distance ``d`` from above, the
    skeleton within its error ``e_s``, the samples within ``h/2``: they differ by at most the larger;
    the skeleton needs far fewer points."""
    rng = np.random.default_rng(2)
    rigid, soft = random_hand(rng, 0.05)
    skel = c3.geometry(shape, rigid, soft, 0.002)
    surf = c3.geometry(shape, rigid, soft, 0.002, use_skeleton=False)
    assert skel.skeleton and not surf.skeleton
    assert 10 * skel.sample_count < surf.sample_count
    assert c3.sdf_evaluations_per_config(skel) < c3.sdf_evaluations_per_config(surf) / 10
    pos, quat = random_poses(rng, 200, 0.05)
    a, b = c3.evaluate(skel, pos, quat), c3.evaluate(surf, pos, quat)
    apart = (a[0] > 0) & (b[0] > 0)
    assert apart.sum() > 50 and (~apart).sum() > 10
    tol = max(skel.sample_error, surf.sample_error) + 2e-6
    np.testing.assert_array_less(np.abs(a[0] - b[0])[apart], tol)
    np.testing.assert_array_equal(a[1:3], b[1:3])              # the object's SDF terms do not depend on it


def test_q_and_minus_q_identical():
    rng = np.random.default_rng(4)
    rigid, soft = random_hand(rng)
    geom = c3.geometry(*RAW_SHAPES[0][:1], rigid, soft, RAW_SHAPES[0][1])
    pos, quat = random_poses(rng, 64)
    np.testing.assert_array_equal(c3.evaluate(geom, pos, quat), c3.evaluate(geom, pos, -quat))


def test_rigid_motion_of_hand_and_object_together():
    """Moving the hand by ``(P, Q)`` and every object pose with it leaves ``obj`` unchanged, up to the
    rounding of the kernel and of the moved parts (a few allowances); ``out`` and ``in`` too where the
    reference points move with the parts (box corners; the other primitives pick theirs in fixed
    directions of the hand frame, equally valid but not equivariant)."""
    rng = np.random.default_rng(6)
    shape, spacing = RAW_SHAPES[0]
    box = [[-0.2] * 3, [0.2] * 3]
    move_p, move_q = np.array([0.03, -0.05, 0.02]), random_quat(rng, 1)[0]
    pos, quat = random_poses(rng, 64)
    pos2 = pos @ quat_matrix(move_q).T + move_p
    quat2 = quat_mul(np.broadcast_to(move_q, quat.shape), quat)
    boxes = Parts3D.make(boxes=[[*rng.uniform(-0.03, 0.03, 3), *rng.uniform(0.003, 0.02, 3), *random_quat(rng, 1)[0]]
                                for _ in range(3)])
    for (rigid, soft), rows in ((random_hand(rng), [0, 3]), ((boxes, Parts3D.make()), slice(None))):
        geom = c3.geometry(shape, rigid, soft, spacing, translation_box=box)
        moved = c3.geometry(shape, rigid.transformed(move_p, move_q), soft.transformed(move_p, move_q), spacing,
                            translation_box=box)
        a, b = c3.evaluate(geom, pos, quat), c3.evaluate(moved, pos2, quat2)
        np.testing.assert_array_less(np.abs(a - b)[rows], 4 * geom.rounding)


def test_far_cells_are_free_and_chunks_pad():
    """A huge cell far from the hand gets the box rule's bound, well above the one from the raw terms
    (its δ swamps them); more poses than a small chunk give the same values as one at a time."""
    rng = np.random.default_rng(8)
    rigid, soft = random_hand(rng)
    shape = Sphere.build(0.01)
    geom = c3.geometry(shape, rigid, soft, 0.004, translation_box=[[-1.0] * 3, [1.0] * 3])
    centre = np.array([[0.6, 0.0, 0.0]])
    hw = np.array([0.2, 0.2, 0.2])
    raw = c3.evaluate(geom, centre, [[1.0, 0, 0, 0]])
    b = c3.bounds(geom, raw, centre, hw, np.pi)
    for row, bbox in ((0, geom.bbox_rigid), (3, geom.bbox_all)):
        gap = np.maximum(np.maximum(bbox[0] - (centre + hw), (centre - hw) - bbox[1]), 0)
        far = np.linalg.norm(gap) - 0.01
        delta = np.linalg.norm(hw) + 2 * 0.01                  # α = π: any rotation
        assert far > min(raw[row, 0] - geom.sample_error, raw[row + 1, 0]) - delta + 0.1   # the box rule decides
        np.testing.assert_allclose(b[row, 0], far - geom.rounding, rtol=1e-5)
    pos, quat = random_poses(rng, c3.CHUNKS[0] + 5)
    whole = c3.evaluate(geom, pos, quat)
    np.testing.assert_array_equal(whole[:, c3.CHUNKS[0]:], c3.evaluate(geom, pos[c3.CHUNKS[0]:], quat[c3.CHUNKS[0]:]))
    with pytest.raises(ValueError, match="translation_box"):
        c3.evaluate(geom, [[2.0, 0, 0]], [[1.0, 0, 0, 0]])


def test_skeleton_samples_cover_their_primitives():
    """Every point of a segment and of a circle lies within the reported error of a sample of the same
    primitive (dense check), the error is at most spacing / 2, and each sample carries its radius."""
    skel = Parts3D.make(spheres=[[0.0, 0, 0.02, 0.01]], capsules=[[0.0, 0, -0.02, 0.01, 0.0, 0.03, 0.004]],
                        tori=[[0.01, 0, 0, 0.3, 0.4, 0.5, 0.03, 0.005]])
    spacing = 0.003
    s, err = c3.skeleton_samples(skel, spacing)
    assert err <= spacing / 2
    t = np.linspace(0, 1, 2001)[:, None]
    seg = np.array([0.0, 0, -0.02]) + t * np.array([0.01, 0.0, 0.05])
    caps = s[np.isclose(s[:, 3], 0.004, atol=1e-9)][:, :3]
    assert np.max(np.min(np.linalg.norm(seg[:, None] - caps[None], axis=-1), 1)) <= err + 1e-8
    u = np.array([0.3, 0.4, 0.5]) / np.linalg.norm([0.3, 0.4, 0.5])
    e1 = np.cross(u, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    phi = np.linspace(0, 2 * np.pi, 4001)[:, None]
    circle = np.array([0.01, 0, 0]) + 0.03 * (np.cos(phi) * e1 + np.sin(phi) * e2)
    ring = s[np.isclose(s[:, 3], 0.005, atol=1e-9)][:, :3]
    assert np.max(np.min(np.linalg.norm(circle[:, None] - ring[None], axis=-1), 1)) <= err + 1e-8
    np.testing.assert_allclose(np.linalg.norm(ring - [0.01, 0, 0], axis=1), 0.03, rtol=1e-6)
    assert np.sum(np.isclose(s[:, 3], 0.01, atol=1e-9)) == 1


def ellipsoid_distance_np(p, radii):
    """Exact distance (float64) from points ``p[..., 3]`` outside the ellipsoid to it: the closest point
    is ``a_i² p_i / (a_i² + t)`` with ``t >= 0`` the root of ``Σ (a_i p_i / (a_i² + t))² = 1`` (bisection;
    the sum is decreasing in ``t`` and at most 1 at ``t = max(a) |p|``)."""
    a2 = radii ** 2
    lo = np.zeros(p.shape[:-1])
    hi = np.max(radii) * np.linalg.norm(p, axis=-1)
    for _ in range(200):
        t = 0.5 * (lo + hi)
        f = np.sum((radii * p / (a2 + t[..., None])) ** 2, -1)
        lo, hi = np.where(f > 1, t, lo), np.where(f > 1, hi, t)
    x = a2 * p / (a2 + hi[..., None])
    return np.linalg.norm(p - x, axis=-1)


def ellipsoid_scene(rng, hand_skeleton=False):
    shape = Ellipsoid.build([0.03, 0.02, 0.012])
    rigid, soft = spheres_hand(rng)
    radii = np.asarray(shape.radii, np.float64)
    geom = c3.geometry(shape, rigid, soft, 0.006, translation_box=[[-0.15] * 3, [0.15] * 3],
                       use_hand_skeleton=hand_skeleton)

    def truth(t, q, which):
        rows = [np.asarray(rigid.spheres, np.float64)] + ([np.asarray(soft.spheres, np.float64)] if which else [])
        rows = np.concatenate(rows)
        local = np.einsum("nji,nkj->nki", quat_matrix(q), rows[None, :, :3] - t[:, None])
        inside = np.sum((local / radii) ** 2, -1) <= 1
        d = np.where(inside, -1.0, ellipsoid_distance_np(np.where(inside[..., None], 1.0, local), radii))
        d = np.min(d - rows[:, 3], 1)
        return d < 0, d
    return geom, truth


@pytest.mark.parametrize("hand_skeleton", [False, True], ids=["samples", "hand-skeleton"])
def test_bounds_sound_bound_sdf_object(hand_skeleton):
    """An ellipsoid, whose SDF only bounds the distance (by up to min/max of its radii): the bounds still
    enclose the exact distance, because a positive ``in`` is kept out of ``upper`` and a positive SDF at
    a hand-skeleton point enters it scaled by max/min of the radii; taking either as the distance (as
    for an SDF exact outside) makes ``upper`` fall below the true distance on the same scenes."""
    rng = np.random.default_rng(9)
    bad_if_used = 0
    for _ in range(2):
        geom, truth = ellipsoid_scene(rng, hand_skeleton)
        radii = np.asarray(geom.shape.radii, np.float64)
        assert geom.outside_factor == pytest.approx(radii.max() / radii.min()) and geom.outside_factor > 1.2
        cells = random_cells(rng, 40, 0.035, 0.002, 0.3)
        state = rng.bit_generator.state
        assert check_sound(geom, cells, rng, truth) == 0
        rng.bit_generator.state = state
        bad_if_used += check_sound(dataclasses.replace(geom, outside_factor=1.0), cells, rng, truth)
        if hand_skeleton:            # the factor is what gives the spheres' rows an upper bound apart
            pos, quat = np.stack([c[0] for c in cells]), np.stack([c[1] for c in cells])
            hw, alpha = np.stack([c[2] for c in cells]), np.array([c[3] for c in cells])
            finite = [np.isfinite(c3.evaluate(g, pos, quat, cells=(hw, alpha))[5]).sum()
                      for g in (geom, dataclasses.replace(geom, outside_factor=np.inf))]
            assert finite[0] > finite[1], finite
    assert bad_if_used > 0


def test_ellipsoid_outside_factor_bounds_the_distance():
    """Outside an ellipsoid the exact distance is at most max/min of the radii times its SDF bound."""
    rng = np.random.default_rng(4)
    for radii in ([0.03, 0.02, 0.012], [0.029, 0.029, 0.036]):
        shape = Ellipsoid.build(radii)
        r = np.asarray(shape.radii, np.float64)
        p = rng.normal(size=(4000, 3)) * r * rng.uniform(1.0, 3.0, (4000, 1))
        p = p[np.sum((p / r) ** 2, 1) > 1.0 + 1e-6]
        exact = ellipsoid_distance_np(p, r)
        bound = np.asarray(shape.sdf(jnp.asarray(p, jnp.float32)), np.float64)
        k = shape.sdf_outside_factor()
        assert np.all(bound <= exact + 1e-7) and np.all(exact <= k * bound + 1e-7)
        assert np.max(exact / bound) > 0.9 * k ** 0.5          # not vacuous: the factor is needed


# --- the hand-skeleton form against capsules, rods, tori and boxes ----------------------------------


def _part_points(parts: Parts3D, spacing):
    """Dense points of each active part for a reference distance: ``(points[P, 3], radius[P])`` whose
    balls make up the part's balls-swept primitives (spheres, capsules, tori: skeleton points and their
    radius) and cover the boundary of its boxes and cylinders (surface points, radius 0); every point
    of a skeleton or a boundary within ``spacing`` of one of them."""
    f = lambda name: np.asarray(getattr(parts, name), np.float64)  # noqa: E731
    pts, rad = [], []
    balls = Parts3D.make(spheres=f("spheres")[np.asarray(parts.sphere_active)],
                         capsules=f("capsules")[np.asarray(parts.capsule_active)],
                         tori=f("tori")[np.asarray(parts.torus_active)])
    if balls.count:
        s, _ = c3.skeleton_samples(balls, spacing)
        pts.append(s[:, :3])
        rad.append(s[:, 3])
    for row, on in zip(f("boxes"), np.asarray(parts.box_active)):
        if on:
            n = np.maximum(2, np.ceil(2 * row[3:6] / spacing).astype(int) + 1)
            axes = [np.linspace(-h, h, k) for h, k in zip(row[3:6], n)]
            for a in range(3):
                for side in (-1, 1):
                    grid = np.stack(np.meshgrid(*[axes[b] if b != a else [side * row[3 + a]] for b in range(3)],
                                                indexing="ij"), -1).reshape(-1, 3)
                    pts.append(row[0:3] + grid @ quat_matrix(row[6:10]).T)
                    rad.append(np.zeros(len(grid)))
    for row, on in zip(f("cylinders"), np.asarray(parts.cylinder_active)):
        if on:
            a, b, r = row[0:3], row[3:6], row[6]
            u = (b - a) / np.linalg.norm(b - a)
            e1 = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(u, e1)
            phi = np.linspace(0, 2 * np.pi, max(8, int(np.ceil(2 * np.pi * r / spacing))), endpoint=False)
            ring = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
            t = np.linspace(0, 1, max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1))
            lateral = (a + t[:, None, None] * (b - a) + r * ring[None]).reshape(-1, 3)
            rr = np.linspace(0, r, max(2, int(np.ceil(r / spacing)) + 1))
            disc = (rr[:, None, None] * ring[None]).reshape(-1, 3)
            pts += [lateral, a + disc, b + disc]
            rad += [np.zeros(len(lateral)), np.zeros(2 * len(disc))]
    return np.concatenate(pts), np.concatenate(rad)


def _cuboid_distance(pts, rad, half, t, q):
    """Distances of a cuboid (``half`` sizes) at poses ``t, q`` from the part points ``pts`` with radii
    ``rad``: at least the exact distance, by at most the points' spacing."""
    local = np.einsum("nji,nkj->nki", quat_matrix(q), pts[None] - t[:, None])
    return np.min(box_sdf(local, half) - rad, 1)


def _unsound(lo, up, d, eps):
    """``(bad, checked)`` over the poses of one cell with bounds ``lo, up`` and dense distances ``d``
    (at least the exact ones, by at most ``eps``): an overlapping pose must not get ``lo > 0``, an apart
    one needs ``lo <= d`` and ``up >= d - eps``."""
    apart, overlap = d - eps > 0, d < 0
    bad = int(np.sum(overlap & (lo > 1e-9))) + int(np.sum(apart & ((lo > d + 1e-9) | (up < d - eps - 1e-9))))
    return bad, int(np.sum(apart)) + int(np.sum(overlap))


def test_bounds_sound_hand_skeleton_capsules_rods_tori():
    """A cuboid seen by the hand-skeleton form (capsules, spheres, tori and rods through their axis
    points, a box and a wide cylinder through points of their surface), in cells with rotations up to 0.5 rad: the
    distance from dense points of every part (within 0.5 mm of each skeleton and surface) brackets the
    exact one, and the bounds never contradict it; the rods' flat ends are covered (outer capsule) and
    never overstated (inner balls)."""
    rng = np.random.default_rng(21)
    shape = Cuboid.build([0.04, 0.025, 0.015])
    half = np.asarray(shape.half_size, np.float64)
    eps = 5e-4
    rigid = Parts3D.make(capsules=[[-0.03, 0.02, 0.0, 0.03, 0.02, 0.0, 0.004]],
                         cylinders=[[0.0, -0.03, -0.02, 0.0, -0.03, 0.02, 0.004],      # a rod (r <= L/2)
                                    [0.03, 0.0, -0.012, 0.03, 0.0, -0.008, 0.006]],   # a disc: sampled
                         spheres=[[0.0, 0.0, 0.018, 0.003]],
                         boxes=[[-0.03, -0.01, 0.0, 0.004, 0.004, 0.008]])
    soft = Parts3D.make(tori=[[0.0, 0.0, -0.02, 0.0, 0.0, 1.0, 0.012, 0.003]],
                        cylinders=[[-0.02, 0.0, 0.015, 0.02, 0.0, 0.015, 0.003]])
    geom = c3.geometry(shape, rigid, soft, 0.004, translation_box=[[-0.15] * 3, [0.15] * 3], use_hand_skeleton=True)
    # every part is seen from the object: the box and the disc through points of their surface
    assert geom.sampled_rigid.count == 0 and geom.sampled_soft.count == 0 and geom.hand_error == 0.002
    dense = [_part_points(rigid, eps), _part_points(soft, eps)]

    def truth(t, q):
        out = []
        for which in (0, 1):
            pts = np.concatenate([dense[0][0]] + ([dense[1][0]] if which else []))
            rad = np.concatenate([dense[0][1]] + ([dense[1][1]] if which else []))
            out.append(_cuboid_distance(pts, rad, half, t, q))
        return out
    bad = checked = 0
    widths = []
    for cp, cq, hw, alpha in random_cells(rng, 36, 0.03, 0.003, 0.5) + random_cells(rng, 12, 0.01, 0.0005, 0.05):
        b = c3.evaluate(geom, cp[None], cq[None], cells=(hw, alpha))[:, 0]
        t, q = poses_in_cell(rng, cp, cq, hw, alpha, 24)
        for (lo, up), d in zip(((b[0], b[2]), (b[3], b[5])), truth(t, q)):
            n_bad, n = _unsound(lo, up, d, eps)
            bad, checked = bad + n_bad, checked + n
            if alpha <= 0.05 and np.all(d < 0.01):
                widths.append(up - lo)
    assert checked > 600 and bad == 0
    # not vacuous: small cells near the parts get intervals of a few millimetres at most
    assert len(widths) > 5 and np.median(widths) < 0.006, (len(widths), np.median(widths))


def test_surface_rows_cover_box_and_cylinder_boundaries():
    """Every boundary point of a turned box and of a cylinder lies within the stated error of a surface
    row (random boundary points, edges and rims included); a part the object could fit inside stays with
    the object's samples."""
    rng = np.random.default_rng(3)
    err = 0.0017
    box = np.array([0.01, -0.02, 0.005, 0.012, 0.004, 0.02, *random_quat(rng, 1)[0]])
    pts = c3.box_surface(box, err)
    local = rng.uniform(-1, 1, (4000, 3)) * box[3:6]
    face = rng.integers(0, 3, 4000)
    local[np.arange(4000), face] = np.sign(rng.uniform(-1, 1, 4000)) * box[3:6][face]
    local[:200] = np.sign(local[:200]) * box[3:6]                          # corners
    world = box[0:3] + local @ quat_matrix(box[6:10]).T
    assert np.max(np.min(np.linalg.norm(world[:, None] - pts[None], axis=-1), 1)) <= err + 1e-12
    cyl = np.array([0.0, 0.01, -0.01, 0.02, 0.01, 0.0, 0.03])
    pts = c3.cylinder_surface(cyl, err)
    a, b, r = cyl[0:3], cyl[3:6], cyl[6]
    u = (b - a) / np.linalg.norm(b - a)
    e1 = np.cross(u, [0, 0, 1.0]); e1 /= np.linalg.norm(e1); e2 = np.cross(u, e1)
    phi, t = rng.uniform(0, 2 * np.pi, 4000), rng.uniform(0, 1, 4000)
    rad = np.where(rng.uniform(size=4000) < 0.5, r, r * np.sqrt(rng.uniform(size=4000)))
    t = np.where(rad < r, np.round(t), t)                                  # inside radius: on a cap
    world = a + t[:, None] * (b - a) + rad[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    assert np.max(np.min(np.linalg.norm(world[:, None] - pts[None], axis=-1), 1)) <= err + 1e-12
    on = np.abs(np.hypot(*(np.stack([(pts - a) @ e1, (pts - a) @ e2])))) <= r + 1e-12
    assert on.all()                                                          # the rows lie on the part
    parts = Parts3D.make(boxes=[box], cylinders=[cyl])
    _, _, rest = c3.hand_rows(parts, 0.002, err, object_diameter=0.05, object_samples=10 ** 6)
    assert rest.count == 1 and rest.counts["cylinders"] == 1                # the 8.5 cm cylinder could hold it


def test_thin_parts_become_surface_rows_deep_and_sound():
    """A palm plate and a palm disc 10 mm thick under a 40 x 40 x 30 mm cuboid: the cuboid holds a ball
    30 mm across, so it never fits inside them, and they are seen through points of their surface even
    though those cost more than the cuboid's samples. Where the plate's top face runs through the
    cuboid's centre, the samples can only be 5 mm inside it (half its thickness) while its surface points
    lie 15 mm inside the cuboid: the upper bound proves 15 mm of penetration instead of 5. The bounds bracket the distance
    from dense points of the parts at random cells."""
    rng = np.random.default_rng(8)
    shape = Cuboid.build([0.04, 0.04, 0.03])
    half = np.asarray(shape.half_size, np.float64)
    plate = Parts3D.make(boxes=[[0.0, 0.0, -0.005, 0.06, 0.06, 0.005]])
    disc = Parts3D.make(cylinders=[[0.0, 0.0, -0.01, 0.0, 0.0, 0.0, 0.06]])
    box = [[-0.15] * 3, [0.15] * 3]
    eps = 5e-4
    for rigid in (plate, disc):
        geom = c3.geometry(shape, rigid, Parts3D.make(), 0.004, translation_box=box, use_hand_skeleton=True)
        assert geom.sampled_rigid.count == 0                        # rows, although dearer than the samples
        args = (0.001, geom.sample_error, 0.2, geom.sample_count)
        assert c3.hand_rows(rigid, *args)[2].count == 1             # not thin: left with the samples
        assert c3.hand_rows(rigid, *args, object_width=0.03)[2].count == 0
        samples_only = c3.geometry(shape, rigid, Parts3D.make(), 0.004, translation_box=box)
        middle = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0, 0.0]])  # the top face through its centre
        b_rows = c3.evaluate(geom, *middle, cells=(np.zeros((1, 3)), 0.0))[:, 0]
        b_samples = c3.evaluate(samples_only, *middle, cells=(np.zeros((1, 3)), 0.0))[:, 0]
        assert b_samples[2] > -0.0055 and b_rows[2] < -0.0145, (b_samples[2], b_rows[2])
        pts = _part_points(rigid, eps)[0]
        bad = checked = 0
        for cp, cq, hw, alpha in random_cells(rng, 30, 0.03, 0.003, 0.5):
            cp = cp + np.array([0.0, 0.0, 0.01])
            b = c3.evaluate(geom, cp[None], cq[None], cells=(hw, alpha))[:, 0]
            t, q = poses_in_cell(rng, cp, cq, hw, alpha, 24)
            n_bad, n = _unsound(b[0], b[2], _cuboid_distance(pts, 0.0, half, t, q), eps)
            bad, checked = bad + n_bad, checked + n
        assert checked > 300 and bad == 0


def test_hand_spacing_sets_the_rods_points_and_their_error():
    """The hand-skeleton spacing (``grid.hand_spacing``) sets how many points a rod gets and the error
    they carry; the bounds stay sound at a coarse spacing (the rows' error follows it)."""
    rng = np.random.default_rng(12)
    shape = Cuboid.build([0.04, 0.025, 0.015])
    rigid = Parts3D.make(cylinders=[[0.0, -0.03, -0.02, 0.0, -0.03, 0.02, 0.004]])
    box = [[-0.15] * 3, [0.15] * 3]
    fine, coarse = (c3.geometry(shape, rigid, Parts3D.make(), 0.004, translation_box=box, use_hand_skeleton=True,
                                hand_spacing=f) for f in (0.25, 1.0))
    assert coarse.hand_error == pytest.approx(4 * fine.hand_error)
    counts = [len(c3.hand_rows(rigid, f * 0.004)[0]) for f in (0.25, 1.0)]
    assert counts[1] < counts[0] / 3, counts
    half = np.asarray(shape.half_size, np.float64)
    pts = _part_points(rigid, 5e-4)
    bad = checked = 0
    for cp, cq, hw, alpha in random_cells(rng, 30, 0.03, 0.003, 0.5):
        b = c3.evaluate(coarse, cp[None], cq[None], cells=(hw, alpha))[:, 0]
        t, q = poses_in_cell(rng, cp, cq, hw, alpha, 24)
        n_bad, n = _unsound(b[0], b[2], _cuboid_distance(pts[0], pts[1], half, t, q), 5e-4)
        bad, checked = bad + n_bad, checked + n
    assert checked > 300 and bad == 0


def test_kernel_calls_on_threads_give_the_values_of_one_thread(monkeypatch):
    """``evaluate`` runs its kernel calls on the host's cores: large and small pieces, cell bounds and
    raw terms, bitwise the values of the same calls made one after another on one thread."""
    from cagejax import caging
    rng = np.random.default_rng(11)
    rigid, soft = random_hand(rng)
    geom = c3.geometry(Sphere.build(0.01), rigid, soft, 0.004, translation_box=[[-1.0] * 3, [1.0] * 3])
    small, big = c3.CHUNKS
    n = 2 * big + 3 * small + 7
    assert sorted({size for _, size in c3._pieces(n)}) == [small, big]
    pos, quat = random_poses(rng, n)
    hw, alpha = rng.uniform(0, 0.01, (n, 3)), rng.uniform(0, 0.3, n)
    monkeypatch.setattr(caging, "workers", lambda: 2)
    threaded = c3.evaluate(geom, pos, quat), c3.evaluate(geom, pos, quat, cells=(hw, alpha))
    monkeypatch.setattr(caging, "workers", lambda: 1)
    serial = c3.evaluate(geom, pos, quat), c3.evaluate(geom, pos, quat, cells=(hw, alpha))
    for a, b in zip(threaded, serial):
        assert a.shape[1] == n
        np.testing.assert_array_equal(a, b)
