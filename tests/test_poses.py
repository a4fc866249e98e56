"""Pose spaces: group axioms of SE(2)/SE(3), the motion bound, rotation and direction cells (exact radii,
gluing, point location, covering), the angle cells, and symmetry zones."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cagejax.poses import (
    RADIUS_MARGIN,
    SE2,
    SE3,
    AngleCells,
    SymmetryZones,
    cuboid_symmetry,
    direction_cells,
    motion_bound,
    quat_angle,
    quat_from_axis_angle,
    quat_multiply,
    rotation_between,
    rotation_cells,
    rotation_distance,
    rotation_from_z,
    uniform_covering_figure,
)

RNG = np.random.default_rng(20261215)


def random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def random_se2(rng, shape):
    xy, theta = rng.normal(size=shape + (2,)), rng.uniform(-7, 7, shape + (1,))
    return SE2.from_xytheta(jnp.asarray(np.concatenate([xy, theta], -1), jnp.float32))


def random_se3(rng, shape):
    pos, quat = rng.normal(size=shape + (3,)), rng.normal(size=shape + (4,))
    return SE3.from_pos_quat(pos.astype(np.float32), quat.astype(np.float32))


def close(a, b, tol=2e-5):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=tol, rtol=0)


# -- SE(2) and SE(3): group axioms -----------------------------------------------------------------


@pytest.mark.parametrize("random_pose,dim", [(random_se2, 2), (random_se3, 3)])
def test_group_axioms(random_pose, dim):
    rng = np.random.default_rng(1)
    a, b, c = random_pose(rng, (5,)), random_pose(rng, (5,)), random_pose(rng, (5,))
    ident = type(a).identity((5,))
    close((a @ ident).as_matrix(), a.as_matrix())
    close((ident @ a).as_matrix(), a.as_matrix())
    close((a @ a.inverse()).as_matrix(), ident.as_matrix())
    close((a.inverse() @ a).as_matrix(), ident.as_matrix())
    close(((a @ b) @ c).as_matrix(), (a @ (b @ c)).as_matrix())
    # compose is the matrix product, apply the matrix on homogeneous points
    close((a @ b).as_matrix(), a.as_matrix() @ b.as_matrix())
    p = rng.normal(size=(5, dim)).astype(np.float32)
    ph = np.concatenate([p, np.ones((5, 1), np.float32)], -1)
    close(a @ p, np.einsum("nij,nj->ni", np.asarray(a.as_matrix()), ph)[:, :dim])
    close(a.inverse() @ (a @ p), p)


@pytest.mark.parametrize("random_pose,dim", [(random_se2, 2), (random_se3, 3)])
def test_batch_axes_broadcast_and_transforms(random_pose, dim):
    rng = np.random.default_rng(2)
    a, b = random_pose(rng, (4, 1)), random_pose(rng, (3,))
    ab = a @ b
    assert ab.as_matrix().shape == (4, 3, dim + 1, dim + 1)
    one = jax.tree_util.tree_map(lambda x: x[2, 0], a) @ jax.tree_util.tree_map(lambda x: x[1], b)
    close(ab.as_matrix()[2, 1], one.as_matrix())
    close(ab.as_matrix(), np.asarray(a.as_matrix()) @ np.asarray(b.as_matrix()))
    pts = rng.normal(size=(7, 1, 1, dim)).astype(np.float32)  # broadcasts against the (4, 3) poses
    assert (ab @ pts).shape == (7, 4, 3, dim)
    # a pytree: jit and vmap see through it
    jitted = jax.jit(lambda t, q: (t @ q.inverse()).as_matrix())(a, b)
    close(jitted, (a @ b.inverse()).as_matrix())
    flat = random_pose(rng, (6,))
    close(jax.vmap(lambda t: t @ t)(flat).as_matrix(), (flat @ flat).as_matrix())


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=3, max_size=3), st.floats(-20, 20))
def test_se2_theta_wrap_is_the_same_motion(xy_theta, turns):
    x, y, th = xy_theta
    a = SE2.from_xytheta(x, y, th)
    b = SE2.from_xytheta(x, y, th + 2 * math.pi * round(turns))
    close(a.as_matrix(), b.as_matrix(), 1e-4)


def test_se3_q_and_minus_q_are_one_pose():
    rng = np.random.default_rng(3)
    pos, q = rng.normal(size=(8, 3)), random_quats(rng, 8)
    a, b = SE3.from_pos_quat(pos, q), SE3.from_pos_quat(pos, -q)
    close(a.as_matrix(), b.as_matrix())
    p = rng.normal(size=(8, 3))
    close(a @ p, b @ p)
    close(quat_angle(q, -q), np.zeros(8), 1e-3)
    close(a.normalize().quat, b.normalize().quat)
    assert np.all(np.asarray(a.normalize().quat[:, 0]) >= 0)
    # an unnormalised quaternion is normalised on construction
    close(SE3.from_pos_quat(pos, 3 * q).as_matrix(), a.as_matrix())


def test_quat_angle_matches_the_matrix_angle():
    rng = np.random.default_rng(4)
    p, q = random_quats(rng, 50), random_quats(rng, 50)
    r = np.asarray(SE3.from_pos_quat(np.zeros(3), p).rotation_matrix())
    s = np.asarray(SE3.from_pos_quat(np.zeros(3), q).rotation_matrix())
    tr = np.einsum("nji,nji->n", r, s)  # trace(rᵀ s)
    angle = np.arccos(np.clip((tr - 1) / 2, -1, 1))
    close(quat_angle(p, q), angle, 2e-3)
    close(rotation_distance(p, q), angle, 2e-3)


def test_gradients_finite_at_the_singular_points():
    q = jnp.array([[1.0, 0.0, 0.0, 0.0], [0.3, -0.1, 0.5, 0.8]])
    g = jax.grad(lambda x: jnp.sum(quat_angle(x, q)))(q)  # at distance 0
    assert np.all(np.isfinite(np.asarray(g)))
    g = jax.grad(lambda x: jnp.sum(SE3.from_pos_quat(jnp.zeros(3), x) @ jnp.ones(3)))(q)
    assert np.all(np.isfinite(np.asarray(g)))
    g = jax.grad(lambda t: jnp.sum(SE2.from_xytheta(t).inverse() @ jnp.ones(2)))(jnp.zeros(3))
    assert np.all(np.isfinite(np.asarray(g)))


def test_float64_stays_float64():
    with jax.enable_x64(True):
        rng = np.random.default_rng(5)
        q = random_quats(rng, 4)
        a = SE3.from_pos_quat(rng.normal(size=(4, 3)), q)
        assert a.pos_quat.dtype == jnp.float64
        m = a @ a.inverse()
        assert m.pos_quat.dtype == jnp.float64
        np.testing.assert_allclose(np.asarray(m.as_matrix()), np.broadcast_to(np.eye(4), (4, 4, 4)), atol=1e-13)
        b = SE2.from_xytheta(rng.normal(size=(4, 3)))
        assert (b @ b.inverse()).xytheta.dtype == jnp.float64
        eye = np.broadcast_to(np.eye(3), (4, 3, 3))
        np.testing.assert_allclose(np.asarray((b @ b.inverse()).as_matrix()), eye, atol=1e-13)
        p = rng.normal(size=(4, 3))
        assert (a @ p).dtype == jnp.float64


# -- the motion bound -------------------------------------------------------------------------------


def _points_within(rng, n, rho, dim):
    d = rng.normal(size=(n, dim))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * rho * rng.uniform(0.0, 1.0, (n, 1)) ** 0.25  # many near the sphere, some inside


def test_motion_bound_se2_sound():
    rng = np.random.default_rng(6)
    for _ in range(20):
        centre = np.array([rng.normal(), rng.normal(), rng.uniform(-4, 4)])
        half = np.array([rng.uniform(0, 0.1), rng.uniform(0, 0.1), rng.uniform(0, 1.6)])
        rho = rng.uniform(0.01, 2.0)
        delta = motion_bound(half[:2], half[2], rho)
        poses = centre + half * rng.uniform(-1, 1, (400, 3))
        poses[:8] = centre + half * np.array(np.meshgrid(*[[-1, 1]] * 3, indexing="ij")).reshape(3, -1).T
        pts = _points_within(rng, 300, rho, 2)
        with jax.enable_x64(True):
            moved = np.asarray(SE2.from_xytheta(poses[:, None, :]) @ pts)
            at_centre = np.asarray(SE2.from_xytheta(centre) @ pts)
        err = np.linalg.norm(moved - at_centre, axis=-1).max()
        assert err <= delta + 1e-12
        assert err >= 0.8 * delta  # the corners of the cell come close to it


def test_motion_bound_se3_sound_on_rotation_cells():
    rng = np.random.default_rng(7)
    cells = rotation_cells()
    for level in (0, 1, 2, 3):
        pick = cells.all_cells(level)[rng.choice(cells.count(level), min(6, cells.count(level)), replace=False)]
        for cell in pick:
            alpha = float(cells.radius(level, cell))
            half = rng.uniform(0, 0.05, 3)
            rho = rng.uniform(0.01, 1.0)
            delta = motion_bound(half, alpha, rho)
            qs = np.concatenate([cells.sample(level, cell, rng, 200), cells.corners(level, cell)])
            ts = half * rng.uniform(-1, 1, (len(qs), 3))
            pts = _points_within(rng, 200, rho, 3)
            with jax.enable_x64(True):
                moved = np.asarray(SE3.from_pos_quat(ts[:, None], qs[:, None]) @ pts)
                at_centre = np.asarray(SE3.from_pos_quat(np.zeros(3), cells.centre(level, cell)) @ pts)
            err = np.linalg.norm(moved - at_centre, axis=-1).max()
            assert err <= delta + 1e-12, (level, cell, err, delta)
    assert motion_bound(np.zeros(3), 10.0, 1.5) == pytest.approx(3.0)  # every rotation: the diameter
    assert motion_bound(np.array([0.3, 0.4]), 0.0, 9.0) == pytest.approx(0.5)


def test_motion_bound_in_a_kernel():
    f = jax.jit(lambda h, a, r: motion_bound(h, a, r))
    close(f(jnp.array([[0.3, 0.4, 0.0]]), jnp.array([0.2]), 2.0), [0.5 + 4.0 * math.sin(0.1)])


# -- rotation and direction cells -------------------------------------------------------------------

SPACES = {
    "so3": rotation_cells(),
    "so3_base3": rotation_cells(base=3),
    "so3_plain": rotation_cells(equiangular=False),
    "s2": direction_cells(),
    "s2_flip": direction_cells(flip=True),
}


@pytest.mark.parametrize("name", SPACES)
def test_cell_radius_sound_and_tight(name):
    cells = SPACES[name]
    rng = np.random.default_rng(8)
    for level in (0, 1, 2, 3):
        allc = cells.all_cells(level)
        pick = allc[rng.choice(len(allc), min(len(allc), 40), replace=False)]
        r = cells.radius(level, pick)
        c = cells.centre(level, pick)
        v = cells.sample(level, pick, rng, 300)
        d = cells.distance(c[:, None, :], v)
        assert np.all(d <= r[:, None]), name
        assert np.all(d.max(axis=1) >= 0.75 * r)  # random points come near it
        # the radius is attained: at a corner, exactly
        dc = cells.distance(c[:, None, :], cells.corners(level, pick)).max(axis=1)
        np.testing.assert_allclose(dc + RADIUS_MARGIN, r, rtol=0, atol=1e-12)
        # and no point of a dense lattice over the whole cell (faces included) is farther
        k = 9
        lattice = np.meshgrid(*[np.arange(k)] * (cells.dim - 1), indexing="ij")
        t = np.stack(lattice, -1).reshape(-1, cells.dim - 1) / (k - 1)
        lo, hi = cells.box(level, pick[:5])
        u = lo[:, None] + (hi - lo)[:, None] * t
        vec = cells._embed(np.broadcast_to(pick[:5, None, 0], u.shape[:-1]), u)
        vec /= np.linalg.norm(vec, axis=-1, keepdims=True)
        assert np.all(cells.distance(c[:5, None], vec) <= r[:5, None])


@pytest.mark.parametrize("name", SPACES)
def test_face_neighbours_symmetric_and_glued(name):
    cells = SPACES[name]
    rng = np.random.default_rng(14)
    for level in (0, 1, 2):
        allc = cells.all_cells(level)
        known = set(map(tuple, allc))
        nb = cells.face_neighbours(level, allc)
        assert nb.shape == (len(allc), 2 * (cells.dim - 1), cells.dim)
        pick = rng.choice(len(allc), min(len(allc), 300), replace=False)
        for c, ns in zip(allc[pick], nb[pick]):
            ns_set = set(map(tuple, ns))
            assert tuple(c) not in ns_set
            assert ns_set <= known
            for n in ns_set:  # a is a neighbour of b iff b of a
                assert tuple(c) in set(map(tuple, cells.face_neighbours(level, np.array(n))))
            # the explicit gluing agrees with the cells that share a facet's corners
            assert ns_set == set(map(tuple, cells.facet_sharing(level, c)))
            if cells.side(level) >= 3:
                assert len(ns_set) == 2 * (cells.dim - 1)


@pytest.mark.parametrize("name", SPACES)
def test_cells_around_a_vertex_are_face_connected(name):
    """Why a flood through face neighbours misses no path: the cells at any grid vertex (where cube
    faces meet too) form one face-connected group."""
    cells = SPACES[name]
    for level in (0,) if cells.base > 1 else (0, 1):
        n = cells.side(level)
        for c in cells.all_cells(level):
            for _, vertex in cells._corner_vertices(n, tuple(c)):
                star = cells._vertex_cells(n, vertex)
                seen = {min(star)}
                frontier = list(seen)
                while frontier:
                    step = {tuple(x) for f in frontier for x in cells.face_neighbours(level, np.array(f))}
                    frontier = [x for x in step if x in star and x not in seen]
                    seen |= set(frontier)
                assert seen == star, (c, vertex)


@pytest.mark.parametrize("name", SPACES)
def test_neighbours_cover_a_ball(name):
    """A point of a cell moved by less than the smallest cell's inradius lands in the cell or in a cell
    touching it; moved across the middle of a facet, in that facet's face neighbour."""
    cells = SPACES[name]
    rng = np.random.default_rng(9)
    level = 2
    allc = cells.all_cells(level)
    pick = allc[rng.choice(len(allc), min(len(allc), 30), replace=False)]
    eps = 0.2 * 2 * np.pi / 4 / cells.side(level) / 4  # well below any cell's inradius
    for c in pick:
        touching = set(map(tuple, cells.touching(level, c)))
        assert all(tuple(c) in set(map(tuple, cells.touching(level, np.array(t)))) for t in touching)
        v = cells.sample(level, c, rng, 200)
        w = v + rng.normal(size=v.shape) * eps / np.sqrt(cells.dim)
        w /= np.linalg.norm(w, axis=-1, keepdims=True)
        for x in map(tuple, cells.locate(level, w)):
            assert x == tuple(c) or x in touching
        # across each facet's middle
        nb = cells.face_neighbours(level, c)
        lo, hi = cells.box(level, c)
        mid = 0.5 * (lo + hi)
        slot = 0
        for k in range(cells.dim - 1):
            for side in (lo[k], hi[k]):
                u = mid.copy()
                u[k] = side
                p = cells._embed(c[0], u)
                p /= np.linalg.norm(p)
                centre = cells.centre(level, c)
                outward = p - centre
                outward -= np.dot(outward, p) * p
                q = p + outward / np.linalg.norm(outward) * 1e-7
                q /= np.linalg.norm(q)
                assert tuple(cells.locate(level, q)) == tuple(nb[slot]), (c, k, side)
                slot += 1


@pytest.mark.parametrize("name", SPACES)
def test_point_location(name):
    cells = SPACES[name]
    rng = np.random.default_rng(10)
    v = random_quats(rng, 3000)[:, : cells.dim] if cells.dim == 4 else rng.normal(size=(3000, cells.dim))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    for level in (0, 1, 2, 3):
        c = cells.locate(level, v)
        assert np.all(cells.contains(level, c, v))
        assert np.all(cells.distance(cells.centre(level, c), v) <= cells.radius(level, c))
        if cells.antipodal:
            np.testing.assert_array_equal(cells.locate(level, -v), c)
        # the child containing a point is a child of its cell
        child = cells.locate(level + 1, v)
        np.testing.assert_array_equal(cells.parent(level + 1, child), c)
        assert np.all(np.any(np.all(cells.children(level, c) == child[:, None, :], -1), -1))
    # a cell's own samples locate back to it
    allc = cells.all_cells(2)
    s = cells.sample(2, allc, rng, 5)
    assert np.all(cells.locate(2, s) == allc[:, None, :])


def test_rotation_cells_tile_so3_uniformly():
    cells = rotation_cells()
    rng = np.random.default_rng(11)
    counts = np.bincount(np.ravel_multi_index(cells.locate(1, random_quats(rng, 64000)).T, (4, 2, 2, 2)), minlength=32)
    assert cells.count(1) == 32 and np.all(counts > 0)
    assert counts.max() / counts.min() < 2.5  # the equi-angular cuts keep cell volumes within a small ratio


def test_covering_radii():
    """Largest cell radius of uniform levels (a covering radius of their centres) against the reference
    figures of good uniform rotation grids (28° at 576, 14° at 4608, 7° at 36864, ∝ N^(−1/3))."""
    cells = rotation_cells()
    for level in (2, 3, 4):
        n = cells.count(level)
        r = cells.max_radius(level)
        assert 0.9 <= r / uniform_covering_figure(n) <= 1.15, (level, math.degrees(r))
    assert abs(math.degrees(uniform_covering_figure(4608)) - 14.0) < 1e-9
    # plain Rodrigues cuts cover worse, ~1.25x the equi-angular radius
    plain = rotation_cells(equiangular=False)
    assert 1.15 < plain.max_radius(3) / cells.max_radius(3) < 1.35
    # counts nearest the reference grids: 4·(3·2^L)³ = 864, 6912 ...
    b3 = rotation_cells(base=3)
    assert 0.9 <= b3.max_radius(1) / uniform_covering_figure(b3.count(1)) <= 1.15
    # sampled covering: random rotations are within that radius of the centre of their cell
    rng = np.random.default_rng(12)
    q = random_quats(rng, 20000)
    c = cells.locate(3, q)
    assert rotation_distance(cells.centre(3, c), q).max() <= cells.max_radius(3)
    # directions: ≈ 46.5°/N_side for 12 N_side² cells, i.e. ≈ 65.8°/n for the cube-sphere's 6 n² cells
    s2 = direction_cells()
    for level in (2, 3, 4):
        ref = math.radians(46.5) * math.sqrt(12 / s2.count(level))
        assert 0.9 <= s2.max_radius(level) / ref <= 1.15
    flip = direction_cells(flip=True)
    assert flip.count(3) * 2 == s2.count(3)
    assert flip.max_radius(3) <= s2.max_radius(3) + 1e-12


# -- planar angle cells -----------------------------------------------------------------------------


def test_angle_cells():
    a = AngleCells(symmetry=1, base=4)
    assert a.count(2) == 16 and a.radius(2) == pytest.approx(math.pi / 16)
    np.testing.assert_array_equal(a.neighbours(2, [0, 15, 7]), [[15, 1], [14, 0], [6, 8]])
    theta = RNG.uniform(-20, 20, 500)
    i = a.locate(2, theta)
    assert np.all(a.distance(a.centre(2, i), theta) <= a.radius(2) + 1e-12)
    np.testing.assert_array_equal(a.locate(2, theta + 2 * math.pi * 3), i)
    np.testing.assert_array_equal(a.parent(3, a.locate(3, theta)), i)
    # 4-fold symmetry: the period is π/2 and angles a quarter turn apart are one cell
    s = AngleCells(symmetry=4, base=2)
    assert s.period == pytest.approx(math.pi / 2) and s.width(1) == pytest.approx(math.pi / 8)
    np.testing.assert_array_equal(s.locate(1, theta), s.locate(1, theta + math.pi / 2))
    np.testing.assert_allclose(s.canonical(theta + math.pi / 2), s.canonical(theta), atol=1e-12)
    assert np.all((s.canonical(theta) >= 0) & (s.canonical(theta) < math.pi / 2))
    # the wrap neighbours are symmetric
    for lvl in (0, 1, 3):
        n = s.count(lvl)
        nb = s.neighbours(lvl, np.arange(n))
        for j in range(n):
            for k in nb[j]:
                assert j in nb[k]
    # continuous symmetry: no rotation axis
    d = AngleCells(symmetry=0)
    assert d.count(5) == 1 and d.radius(5) == 0.0 and d.period == 0.0
    np.testing.assert_array_equal(d.locate(3, theta), 0)
    assert motion_bound(np.array([0.0, 0.0]), d.radius(0), 1.0) == 0.0


# -- symmetry zones ---------------------------------------------------------------------------------


@pytest.mark.parametrize("sides,order", [((0.1, 0.2, 0.3), 4), ((0.2, 0.2, 0.5), 8), ((0.3, 0.3, 0.3), 24)])
def test_symmetry_zones_partition(sides, order):
    group = cuboid_symmetry(sides)
    assert len(group) == order
    # a group: closed under products
    for g in group:
        for h in group:
            assert np.max(np.abs(np.abs(group @ np.asarray(quat_multiply(g, h), np.float64)))) > 1 - 1e-6
    zones = SymmetryZones.of(group)
    rng = np.random.default_rng(13)
    q = random_quats(rng, 4000)
    rep = zones.canonical(q)
    assert np.all(zones.in_zone(rep))
    assert np.all(rotation_distance(rep, q) <= math.pi + 1e-12)
    # each orbit has exactly one representative: every q·g maps to the same one
    for g in group:
        with jax.enable_x64(True):
            qg = np.asarray(quat_multiply(q, g))
        np.testing.assert_allclose(zones.canonical(qg), rep, atol=1e-9)
    # the zones share SO(3) evenly (volume 1/|G| each)
    share = np.bincount(zones.zone_index(q), minlength=order) / len(q)
    assert np.all(np.abs(share * order - 1) < 0.25)
    # cells: each gets exactly one zone; the zone's cells hold 1/|G| of the volume; their count is the
    # cell count / |G| exactly where the grid is invariant under G (signed permutations of q), close otherwise
    cells = rotation_cells()
    level = 4 if order > 4 else 3
    zone_cells = zones.zone_cells(cells, level)
    ratio = len(zone_cells) * order / cells.count(level)
    if order == 4:
        assert ratio == 1.0
    else:
        assert 0.6 < ratio <= 1.0  # the zone around the identity sits where the cells are largest
    located = zones.cell_zone(cells, level, cells.locate(level, q))
    assert abs(np.mean(located == 0) * order - 1) < 0.15
    # the conservative cover: every rotation of the zone lies in a cell that may meet the zone
    inside = rep
    assert np.all(zones.may_meet_zone(cells, level, cells.locate(level, inside)))
    assert np.mean(zones.may_meet_zone(cells, level, cells.all_cells(level))) * order < 2.0


def test_fold_is_exact_for_half_turn_groups():
    zones = SymmetryZones.of(cuboid_symmetry((0.1, 0.2, 0.3)))
    assert zones.preserves_grid and not SymmetryZones.of(cuboid_symmetry((0.2, 0.2, 0.3))).preserves_grid
    cells = rotation_cells()
    level = 2
    allc = cells.all_cells(level)
    folded = zones.fold(cells, level, allc)
    zone_set = set(map(tuple, zones.zone_cells(cells, level)))
    assert set(map(tuple, folded)) == zone_set
    np.testing.assert_array_equal(zones.fold(cells, level, folded), folded)
    # the folded cell is the image of the whole cell: its corners are the cell's corners times g
    j = zones.cell_zone(cells, level, allc)
    with jax.enable_x64(True):
        moved = np.asarray(quat_multiply(cells.corners(level, allc), zones.group[j][:, None, :]))
    target = cells.corners(level, folded)

    def canon(v):
        v = np.where(np.take_along_axis(v, np.argmax(np.abs(v) > 1e-9, -1)[..., None], -1) < 0, -v, v)
        return np.sort(np.round(v, 9).view([("", v.dtype)] * 4)[..., 0], axis=-1)

    np.testing.assert_array_equal(canon(moved), canon(target))


def test_ball_and_image_covers():
    cells = rotation_cells()
    rng = np.random.default_rng(15)
    level = 3
    for _ in range(4):
        centre = random_quats(rng, 1)[0]
        radius = rng.uniform(0.05, 0.5)
        cover = set(map(tuple, cells.cells_meeting_ball(level, centre, radius)))
        axis = rng.normal(size=(3000, 3))
        angle = radius * rng.uniform(0, 1, 3000) ** (1 / 3)
        with jax.enable_x64(True):
            q = np.asarray(quat_multiply(centre, quat_from_axis_angle(axis, angle)))
        assert rotation_distance(q, centre).max() <= radius + 1e-12
        assert set(map(tuple, cells.locate(level, q))) <= cover
        # not grossly more than the ball: a cover of cells of radius r holds at most ~((R + 2r)/r)^3 cells
        r = cells.max_radius(level)
        assert len(cover) <= 8 * ((radius + 2 * r) / (0.5 * r)) ** 3
    zones = SymmetryZones.of(cuboid_symmetry((0.3, 0.3, 0.3)))
    for cell in cells.all_cells(level)[rng.choice(cells.count(level), 5, replace=False)]:
        j = rng.integers(zones.order)
        cover = set(map(tuple, zones.image_cover(cells, level, cell, j)))
        with jax.enable_x64(True):
            images = np.asarray(quat_multiply(cells.sample(level, cell, rng, 500), zones.group[j]))
        assert set(map(tuple, cells.locate(level, images))) <= cover


def test_direction_cells_pose_a_body_of_revolution():
    """A body of revolution about z, its axis direction in a direction cell of radius β: each direction
    of the cell is reached from the centre's pose by a turn of at most β, so the motion bound with α = β
    holds for the poses of the whole cell."""
    cells = direction_cells()
    rng = np.random.default_rng(16)
    level = 2
    for cell in cells.all_cells(level)[rng.choice(cells.count(level), 8, replace=False)]:
        c = cells.centre(level, cell)
        beta = float(cells.radius(level, cell))
        v = np.concatenate([cells.sample(level, cell, rng, 200), cells.corners(level, cell)])
        rho = 0.7
        pts = _points_within(rng, 200, rho, 3)
        with jax.enable_x64(True):
            centre_pose = rotation_from_z(c)
            poses = quat_multiply(rotation_between(c, v), centre_pose)
            axis = np.asarray(SE3.from_pos_quat(np.zeros(3), poses) @ np.array([0.0, 0, 1]))
            np.testing.assert_allclose(axis, v, atol=1e-12)
            moved = np.asarray(SE3.from_pos_quat(np.zeros(3), poses[:, None]) @ pts)
            at_centre = np.asarray(SE3.from_pos_quat(np.zeros(3), centre_pose) @ pts)
        assert np.linalg.norm(moved - at_centre, axis=-1).max() <= motion_bound(np.zeros(3), beta, rho) + 1e-12
    with jax.enable_x64(True):
        for d in ([0.0, 0, 1], [0.0, 0, -1], [1.0, 0, 0], [0.3, -0.2, -0.9]):
            d = np.asarray(d) / np.linalg.norm(d)
            q = rotation_from_z(d)
            axis = np.asarray(SE3.from_pos_quat(np.zeros(3), q) @ np.array([0.0, 0, 1]))
            np.testing.assert_allclose(axis, d, atol=1e-12)
