"""Certified 3D checks of shapes whose rotations matter (docs/engine3d.md): the adjacency of the cells
of translations x rotation cells against independent constructions, the rotation measures, and scenes
where the answer is known: an object above a bare palm escapes (docs/oracles.md: nothing above the
palm is held by upright parts), a rod leaves a box through a hole only by turning its axis into the
hole's, and the invariances (q vs -q, a symmetry rotation of the object, moving hand and object)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cagejax
from cagejax.caging3d import PoseSpace3D
from cagejax.config import scene_from_dict
from cagejax.cspace.sparse import _Tree
from cagejax.poses import SymmetryZones, cuboid_symmetry, rotation_distance
from test_caging3d import _box, shell_config      # the tests folder is on sys.path

KINDS = [("directions", False), ("directions", True), ("rotations", False)]
SPACES = [(k, f, False) for k, f in KINDS] + [("rotations", False, True)]     # the last: SO(3)/D2


def _space(kind, flip, base, levels, t_root=(1, 1, 1), t_levels=2, half_turns=False):
    sp = PoseSpace3D(kind, flip, [0, 0, 0], [1, 1, 1], t_root, t_levels, 0.1, base, levels, half_turns)
    return sp, _Tree(sp.tree_space)


D2 = SymmetryZones.of(cuboid_symmetry((0.03, 0.02, 0.01)))   # the half turns about x, y, z


def _uniform(kind, flip, base, levels, level, half_turns):
    """A tree whose rotation cells are all at ``level`` and each cell's set of joined other cells."""
    sp, t = _space(kind, flip, base, levels, half_turns=half_turns)
    ids = np.arange(t.n)
    for _ in range(level):
        ids = _split_rotations(sp, t, ids)
    src, dst = sp.neighbours(t, ids)
    got = {}
    for a, b in zip(src, dst):
        if a != b:
            got.setdefault(int(a), set()).add(int(b))
    return sp, t, ids, got


def _folded(sp, level, cells):
    """The cells of face 0 that hold the images of ``cells`` under the half turns (the identity without
    them): SymmetryZones.fold, i.e. centre -> canonical rotation -> locate, independent of the probes."""
    cells = np.atleast_2d(cells)
    return D2.fold(sp.rot, level, cells) if sp.half_turns else cells


def _split_rotations(sp, tree, ids):
    axes = np.zeros((len(ids), 3 + sp.k), bool)
    axes[:, 3:] = True
    return tree.split(ids, axes)


@pytest.mark.parametrize("kind, flip, half_turns", SPACES)
@pytest.mark.parametrize("base, level", [(1, 0), (1, 2), (2, 1), (3, 1)])
def test_rotation_adjacency_matches_the_cube_gluing(kind, flip, half_turns, base, level):
    # uniform level: the engine's probes find exactly the facet neighbours of CubeSurfaceCells, which its
    # corner-vertex construction (facet_sharing) confirms independently; with the half turns, those
    # neighbours folded onto face 0
    sp, t, ids, got = _uniform(kind, flip, base, 3, level, half_turns)
    cell = {int(i): tuple(sp.rot_cells(level, t.index[i:i + 1])[0]) for i in ids}
    back = {c: i for i, c in cell.items()}
    for i in ids:
        want = {back[tuple(c)] for c in _folded(sp, level, sp.rot.face_neighbours(level, np.array(cell[i])))}
        check = {back[tuple(c)] for c in _folded(sp, level, sp.rot.facet_sharing(level, np.array(cell[i])))}
        assert got.get(int(i), set()) == want - {int(i)} == check - {int(i)}
    if half_turns:
        assert len(ids) == sp.rot.count(level) // 4


@pytest.mark.parametrize("kind, flip, half_turns", SPACES)
def test_adjacency_across_levels_is_exact(kind, flip, half_turns):
    # leaves of mixed rotation levels: joined iff some of their finest-level pieces share a facet (with
    # the half turns: once folded onto face 0)
    rng = np.random.default_rng(3)
    top = 3 if kind == "directions" or half_turns else 2
    sp, t = _space(kind, flip, 1, top, half_turns=half_turns)
    for _ in range(top):
        leaves = np.flatnonzero(t.child[:t.n] < 0)
        pick = leaves[rng.random(len(leaves)) < 0.5]
        pick = pick[t.level[pick, 3] < top]
        if len(pick):
            _split_rotations(sp, t, pick)
    leaves = np.flatnonzero(t.child[:t.n] < 0)
    assert len(np.unique(t.level[leaves, 3])) > 1
    src, dst = sp.neighbours(t, leaves)
    got = {(int(a), int(b)) for a, b in zip(src, dst) if a != b}
    fine = {}
    for i in leaves:
        lv = int(t.level[i, 3])
        c = sp.rot_cells(lv, t.index[i:i + 1])
        while lv < top:
            c = sp.rot.children(lv, c).reshape(-1, sp.rot.dim)
            lv += 1
        fine.update({tuple(x): int(i) for x in c})
    want = {(i, fine[tuple(y)]) for x, i in fine.items()
            for y in _folded(sp, top, sp.rot.face_neighbours(top, np.array(x))) if fine[tuple(y)] != i}
    assert got == want


def test_descent_finds_what_the_tree_finds():
    # the tree's overlap search (descending only into overlapping children) against brute force,
    # on a tree split along random axes
    rng = np.random.default_rng(1)
    sp, t = _space("rotations", False, 2, 3, t_root=(2, 3, 2), t_levels=4)
    for _ in range(3):
        leaves = np.flatnonzero(t.child[:t.n] < 0)
        pick = rng.choice(leaves, size=len(leaves) // 8, replace=False)
        axes = rng.random((len(pick), 6)) < 0.5
        axes[:, 3:] = axes[:, 3:4]
        axes &= t.level[pick] < np.array([4] * 3 + [3] * 3)
        ok = axes.any(1)
        t.split(pick[ok], axes[ok])
    leaves = np.flatnonzero(t.child[:t.n] < 0)
    lo, hi = t.lo[leaves], t.hi[leaves]
    qlo = lo - rng.integers(0, 2, lo.shape)
    qlo = np.maximum(qlo, lo // np.array([16] * 3 + [8] * 3) * np.array([16] * 3 + [8] * 3))
    root = sp.roots(qlo)
    b = set(zip(*[v.tolist() for v in t.overlapping(qlo, hi, root)]))
    # brute force: every (query, leaf) pair whose boxes overlap (each query lies within its root cell)
    a = set()
    for s in range(0, len(qlo), 256):
        hit = np.all((lo[None] < hi[s:s + 256, None]) & (qlo[s:s + 256, None] < hi[None]), -1)
        qi, li = np.nonzero(hit)
        a |= set(zip((qi + s).tolist(), leaves[li].tolist()))
    assert a == b and len(a) > len(leaves)


@pytest.mark.parametrize("kind, flip, half_turns, total", [
    ("directions", False, False, 4 * math.pi), ("directions", True, False, 2 * math.pi),
    ("rotations", False, False, 1.0), ("rotations", False, True, 0.25)])
def test_rotation_measures_add_up(kind, flip, half_turns, total):
    sp, t = _space(kind, flip, 2, 3, half_turns=half_turns)
    ids = _split_rotations(sp, t, np.arange(t.n))
    m = sp.rotation_measure(t.level[ids], t.index[ids])
    assert np.all(m > 0) and m.sum() == pytest.approx(total, rel=1e-6)


@pytest.mark.parametrize("half_turns", [False, True])
def test_q_and_minus_q_give_the_same_seed_cells(half_turns):
    sp, t = _space("rotations", False, 2, 3, half_turns=half_turns)
    _split_rotations(sp, t, np.arange(t.n))
    q = np.array([0.3, -0.5, 0.1, 0.8])
    q /= np.linalg.norm(q)
    a = sp.containing(t, [0.5, 0.5, 0.5], q)
    assert len(a) >= 1 and np.array_equal(a, sp.containing(t, [0.5, 0.5, 0.5], -q))
    if half_turns:            # q·h for the half turns h = i, j, k: the same poses, the same cells
        for h in np.eye(4)[1:]:
            assert np.array_equal(a, sp.containing(t, [0.5, 0.5, 0.5], cagejax.poses.quaternion.multiply(q, h)))


def test_half_turn_chains_lift_to_touching_cells_of_so3():
    # random walks over the joined cells of SO(3)/D2 (uniform level): the lifted centres are the centres
    # of cells of the whole SO(3) that are facet neighbours there, one after the other, from the start
    rng = np.random.default_rng(5)
    level = 2
    sp, t, _, nbrs = _uniform("rotations", False, 1, level, level, True)
    nbrs = {a: sorted(b) for a, b in nbrs.items()}
    folds = 0
    for _ in range(20):
        q0 = rng.normal(size=4)
        q0 /= np.linalg.norm(q0)
        path = [int(sp.containing(t, [0.5, 0.5, 0.5], q0)[0])]
        for _ in range(12):
            path.append(int(rng.choice(nbrs[path[-1]])))
        lifted = sp.lift(t, np.array(path), q0)
        cells = sp.rot.locate(level, lifted)
        assert rotation_distance(lifted[0], q0) <= sp.rot.radius(level, cells[0]) + 1e-9
        for x, y, qa, qb in zip(cells[:-1], cells[1:], lifted[:-1], lifted[1:]):
            assert any(np.array_equal(y, n) for n in sp.rot.face_neighbours(level, x))
            assert np.dot(qa, qb) >= 0
        folds += int(np.any(cells[:, 0] != 0))
    assert folds > 0          # some walks crossed a folded facet


# ------------------------------------------------------------------------------------------------
# scenes


def palm_config(shape, params, quat=(1.0, 0.0, 0.0, 0.0), shift=(0.0, 0.0, 0.0)):
    """A bare palm plate (top face z = 0) and the object 2 cm above it."""
    return {"object": {"shape": shape, "params": params,
                       "pose": {"pos": [float(shift[0]), float(shift[1]), 0.02 + shift[2]], "quat": list(quat)}},
            "hand": {"type": "primitives",
                     "params": {"rigid": [_box(np.add((0, 0, -0.005), shift), (0.05, 0.05, 0.005))], "soft": []}},
            "grid": {"resolution": [32, 32, 32], "max_seconds": 60}}


def rod_config(a, r=0.005, length=0.045, w=0.01):
    """A rod (solid cylinder) lying along y at the centre of the closed box of tests/test_caging3d.py
    (inner half-size 0.03) with a square hole of side ``a`` in the wall x = 0.03 … 0.04."""
    cfg = shell_config(a, w=w)
    cfg["object"] = {"shape": "solid_cylinder", "params": {"radius": r, "height": length},
                     "pose": {"pos": [0.0, 0.0, 0.0], "quat": [math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0]}}
    # the time cap never binds (the check needs about 1 s warm): the verdict must not depend on the load
    cfg["grid"] = {"resolution": [32, 32, 32], "max_seconds": 600}
    return cfg


def _axis(quat):
    w, x, y, z = quat
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def test_cuboid_above_a_palm_escapes_and_the_invariances_hold():
    size = {"size": [0.03, 0.02, 0.01]}
    base = cagejax.check(scene_from_dict(palm_config("cuboid", size)))
    assert base.verdict == "not_caged" and base.caged is False and base.interference is False
    w = base.witness
    assert w.shape[1] == 7 and w[-1][2] > 0.02            # a chain of free cells, leaving upwards
    assert base.capture_measure is None and base.stats["capture_measure_unit"] == "m^3*SO(3) fraction"
    lo, hi = base.interference_clearance_bounds
    assert lo <= 0.015 <= hi                                # the cuboid's lowest face is 15 mm above the palm
    # q and -q, a symmetry rotation (half turn about z), the whole scene moved: the same verdict
    for cfg in (palm_config("cuboid", size, quat=(-1.0, 0.0, 0.0, 0.0)),
                palm_config("cuboid", size, quat=(0.0, 0.0, 0.0, 1.0)),
                palm_config("cuboid", size, shift=(0.011, -0.007, 0.003))):
        res = cagejax.check(scene_from_dict(cfg))
        assert res.verdict == "not_caged", res.to_json()
    neg = cagejax.check(scene_from_dict(palm_config("cuboid", size, quat=(-1.0, 0.0, 0.0, 0.0))))
    assert neg.interference_clearance_bounds == base.interference_clearance_bounds


def test_rod_leaves_the_box_only_by_turning():
    # the rod (45 mm long, 10 mm thick) lies along y; the hole (28 mm square, 39.6 mm across its diagonal)
    # is narrower than the rod is long, so no translation at this orientation gets it out; turned along x
    # it slides through
    scene = scene_from_dict(rod_config(0.028))
    res = cagejax.check(scene)
    assert res.verdict == "not_caged", res.to_json()
    w = res.witness
    assert abs(_axis(w[0][3:])[1]) > 0.9                    # starts along y
    in_hole = [p for p in w if 0.03 <= p[0] <= 0.04]
    assert in_hole and all(abs(_axis(p[3:])[0]) > 0.7 for p in in_hole)   # crosses the wall along x
    # every pose of the chain is free, seen without the engine: points all over the rod's surface
    # (sides and flat ends) lie outside every wall at each cell centre, by the walls' exact SDFs
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 96, endpoint=False), np.linspace(-0.0225, 0.0225, 91))
    side = np.stack([0.005 * np.cos(u), 0.005 * np.sin(u), v], -1).reshape(-1, 3)
    rr, u2 = np.meshgrid(np.linspace(0, 0.005, 6), np.linspace(0, 2 * np.pi, 48, endpoint=False))
    ends = [np.stack([rr * np.cos(u2), rr * np.sin(u2), np.full_like(rr, z)], -1).reshape(-1, 3) for z in (-0.0225, 0.0225)]
    pts = np.concatenate([side] + ends)
    walls = scene.hand.rigid_parts()
    for p in w:
        d = _axis(p[3:])                                     # the rod's axis (a body of revolution)
        e1 = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        frame = np.stack([e1, np.cross(d, e1), d], 1)
        placed = pts @ frame.T + p[:3]
        assert float(np.min(np.asarray(walls.sdf(placed)))) > 0, p
    assert res.stats["capture_measure_unit"] == "m^3*sr" and "S2" in res.stats["pose_space"]
