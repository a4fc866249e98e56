"""The sparse certified engine (:mod:`cagejax.cspace.sparse`, behind :func:`cagejax.check`): its cell
tree against brute force, its flood against ``scipy.ndimage.label``, its motion bound against sampled
motions, and its verdicts against the dense engine it replaced (``tests/dense_reference.py``) and the
closed-form oracles.

Properties checked on every scene: a certain sparse verdict never contradicts a certain dense one;
where the dense engine is certain the sparse one is too (both allowed the same finest level); a
certain verdict never contradicts a closed form; the certified intervals contain the closed-form
values. ``CAGEJAX_SPARSE_SCENES`` sets how many randomised scenes run (default 32: each of the 8 shape
kinds in the gripper twice and among 3 and among 4 robots once; more scenes repeat these with other
random sizes and poses).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import scipy.ndimage
import yaml

from cagejax import GridSpec, check
from cagejax.config import load_scene, scene_from_dict
from cagejax.cspace import sparse as sp
from cagejax.shapes import SHAPES
from dense_reference import check_dense
from test_oracles import (assert_consistent_booleans, oracle_disc_robots, oracle_gripper,
                          scene_disc_robots, scene_gripper)

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")


# --- the tree ----------------------------------------------------------------------------------

def _space(shape=(3, 4, 4), max_level=3):
    return sp.PlanarCells(lower=(-0.1, 0.2, 0.0), root_width=(0.05, 0.03, math.pi / 8), root_shape=shape,
                          periodic=(False, False, True), max_level=(max_level,) * len(shape), radius=0.04)


def _random_tree(seed, rounds=4):
    rng = np.random.default_rng(seed)
    space = _space()
    tree = sp._Tree(space)
    for _ in range(rounds):
        leaves = np.flatnonzero(tree.child[:tree.n] < 0)
        pick = rng.choice(leaves, size=max(1, len(leaves) // 3), replace=False)
        room = tree.level[pick] < np.asarray(space.max_level)
        axes = rng.random((len(pick), space.ndim)) < 0.5
        axes &= room
        ok = axes.any(1)
        tree.split(pick[ok], axes[ok])
    return space, tree


def _brute_adjacent(tree, space, leaves):
    """Pairs of leaves sharing a face of positive measure (periodic θ), by direct box comparison."""
    lo, hi = tree.box_units(leaves)
    total = space.total_units()
    pairs = set()
    for i in range(len(leaves)):
        for j in range(len(leaves)):
            if i == j:
                continue
            for a in range(space.ndim):
                touch = hi[i, a] == lo[j, a] or lo[i, a] == hi[j, a]
                if space.periodic[a]:
                    touch = touch or (hi[i, a] % total[a]) == lo[j, a] or (hi[j, a] % total[a]) == lo[i, a]
                others = all(lo[i, b] < hi[j, b] and lo[j, b] < hi[i, b] for b in range(space.ndim) if b != a)
                if touch and others:
                    pairs.add((int(leaves[i]), int(leaves[j])))
    return pairs


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_neighbours_match_brute_force(seed):
    space, tree = _random_tree(seed)
    leaves = np.flatnonzero(tree.child[:tree.n] < 0)
    src, dst = tree.neighbours(leaves)
    found = set(zip(src.tolist(), dst.tolist()))
    assert found == _brute_adjacent(tree, space, leaves)
    assert found == {(b, a) for a, b in found}          # symmetric


def test_leaves_tile_the_box():
    space, tree = _random_tree(3)
    leaves = np.flatnonzero(tree.child[:tree.n] < 0)
    lo, hi = tree.box_units(leaves)
    assert np.prod(hi - lo, 1).sum() == np.prod(space.total_units())
    vol = space.volume(tree.level[leaves]).sum()
    assert vol == pytest.approx(np.prod(np.asarray(space.root_width) * np.asarray(space.root_shape)))


def test_containing_matches_brute_force():
    space, tree = _random_tree(4)
    leaves = np.flatnonzero(tree.child[:tree.n] < 0)
    lo_u, hi_u = tree.box_units(leaves)
    unit = space.unit_size()
    rng = np.random.default_rng(0)
    total = space.total_units()
    # random points, and points on cell faces and corners (shared by several cells)
    pts = [np.asarray(space.lower) + rng.random(3) * total * unit for _ in range(30)]
    pts += [np.asarray(space.lower) + lo_u[k] * unit for k in rng.choice(len(leaves), 20)]
    for p in pts:
        u = (p - np.asarray(space.lower)) / unit
        inside = np.ones(len(leaves), bool)
        for a in range(3):
            ua = u[a]
            if space.periodic[a]:
                ok = np.zeros(len(leaves), bool)
                for shift in (-total[a], 0, total[a]):
                    ok |= (lo_u[:, a] - 1e-6 <= ua + shift) & (ua + shift <= hi_u[:, a] + 1e-6)
            else:
                ok = (lo_u[:, a] - 1e-6 <= ua) & (ua <= hi_u[:, a] + 1e-6)
            inside &= ok
        assert set(tree.containing(p).tolist()) == set(leaves[inside].tolist())


def test_motion_bound_covers_sampled_motions():
    """Every point within ρ of the object's origin moves by at most δ between a cell's centre and any
    configuration of the cell (random cells, configurations and points)."""
    space = _space(max_level=4)
    rng = np.random.default_rng(1)
    level = rng.integers(0, 5, (200, 3))
    level[:10, 2] = 0                      # wide θ cells too
    index = rng.integers(0, 4, (200, 3))
    centres = space.centres(level, index)
    hw = space.half_widths(level)
    trans, rot = space.motion_terms(level)
    delta = trans + rot
    for _ in range(20):
        q = centres + (2 * rng.random(centres.shape) - 1) * hw
        r = space.radius * np.sqrt(rng.random(200))
        phi = rng.random(200) * 2 * math.pi
        p = np.stack([r * np.cos(phi), r * np.sin(phi)], 1)

        def place(c):
            cs, sn = np.cos(c[:, 2]), np.sin(c[:, 2])
            return np.stack([cs * p[:, 0] - sn * p[:, 1] + c[:, 0], sn * p[:, 0] + cs * p[:, 1] + c[:, 1]], 1)
        moved = np.linalg.norm(place(q) - place(centres), axis=1)
        assert np.all(moved <= delta * (1 + 1e-12))
    # the rotation term is the chord, and stops growing at a half turn
    lv = np.array([[0, 0, 0]])
    assert space.motion_terms(lv)[1][0] == pytest.approx(2 * space.radius * math.sin(math.pi / 32))


def test_split_choice_follows_the_dominant_term():
    space = _space(max_level=3)
    # wide θ cell, fine translation: split θ only
    c = space.split_choice(np.array([[3, 3, 0]]), np.array([1e-6]), np.array([False]))
    assert c.tolist() == [[False, False, True, False]]
    # fine θ, coarse translation: split x and y (near-square root cells)
    c = space.split_choice(np.array([[0, 0, 3]]), np.array([1e-6]), np.array([False]))
    assert c.tolist() == [[True, True, False, False]]
    # h/2 dominating: halve the spacing only
    c = space.split_choice(np.array([[3, 3, 3]]), np.array([0.1]), np.array([False]))
    assert c.tolist() == [[False, False, False, True]]
    # nothing left to refine
    c = space.split_choice(np.array([[3, 3, 3]]), np.array([0.1]), np.array([True]))
    assert not c.any()


@pytest.mark.parametrize("seed", range(4))
def test_bottleneck_matches_threshold_search(seed):
    """The spanning-tree bottleneck equals the largest threshold at which a seed still reaches a
    goal through cells at or above it (connected components at every threshold)."""
    rng = np.random.default_rng(seed)
    shape = (9, 7, 4)
    n = int(np.prod(shape))
    idx = np.arange(n).reshape(shape)
    src = np.concatenate([idx[1:].ravel(), idx[:, 1:].ravel(), idx[..., 1:].ravel(), idx[..., 0].ravel()])
    dst = np.concatenate([idx[:-1].ravel(), idx[:, :-1].ravel(), idx[..., :-1].ravel(), idx[..., -1].ravel()])
    value = rng.normal(size=n)
    value[rng.random(n) < 0.1] = np.inf
    mask = rng.random(n) < 0.9
    g = sp._Graph(n, src, dst, mask)
    v = value[g.ids]
    seeds = np.array([0, 1])
    goals = np.zeros(g.m, bool)
    goals[-5:] = True
    best = -np.inf
    for tau in np.unique(v):
        if g.reached(v >= tau, seeds)[goals].any():
            best = max(best, tau)
    assert g.bottleneck(np.ones(g.m, bool), v, seeds, goals) == best


@pytest.mark.parametrize("seed", range(3))
def test_paths_are_fewest_hops_and_avoid_each_other(seed):
    """Each of the successive paths runs between a seed and a goal through joined cells of the mask
    left by those before it (their inner cells taken out), with as few hops as a breadth-first search
    of that mask (``scipy.ndimage`` distance layers, independent of the graph code) allows; the next
    path exists exactly while that search still reaches a goal."""
    rng = np.random.default_rng(seed)
    shape = (12, 10, 3)
    n = int(np.prod(shape))
    idx = np.arange(n).reshape(shape)
    src = np.concatenate([idx[1:].ravel(), idx[:, 1:].ravel(), idx[..., 1:].ravel()])
    dst = np.concatenate([idx[:-1].ravel(), idx[:, :-1].ravel(), idx[..., :-1].ravel()])
    mask = rng.random(n) < 0.8
    seeds_all = idx[0, :2].ravel()
    mask[seeds_all] = True
    g = sp._Graph(n, src, dst, np.ones(n, bool))
    goals = np.zeros(n, bool)
    goals[idx[-1].ravel()] = True
    found = g.paths(mask, seeds_all, goals, 6)
    room = mask.copy()
    edges = set(zip(g.a.tolist(), g.b.tolist()))
    for k in range(7):
        # hop distances from the seeds inside room, layer by layer with a 3D cross
        grid = room.reshape(shape)
        dist = np.full(shape, np.inf)
        front = np.zeros(shape, bool)
        front.flat[seeds_all[room[seeds_all]]] = True
        step = 0
        while front.any():
            dist[front] = step
            front = scipy.ndimage.binary_dilation(front, iterations=1) & grid & np.isinf(dist)
            step += 1
        best = np.min(dist.ravel()[goals], initial=np.inf)
        if k == len(found):
            assert not np.isfinite(best)            # no path left once the search has none
            break
        p = found[k]
        assert len(p) - 1 == best and p[0] in seeds_all and goals[p[-1]] and room[p].all()
        assert all((min(u, v), max(u, v)) in edges for u, v in zip(p[:-1], p[1:]))
        room[p[1:-1]] = False
    assert len(found) >= 2


def _periodic_label(mask):
    """Connected components of ``mask`` (face connectivity) with the last axis periodic, by
    ``scipy.ndimage.label`` plus merging the labels across the wrap."""
    lab, n = scipy.ndimage.label(mask)
    parent = list(range(n + 1))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x
    a, b = lab[..., 0], lab[..., -1]
    for x, y in zip(a[(a > 0) & (b > 0)], b[(a > 0) & (b > 0)]):
        parent[find(x)] = find(y)
    return np.vectorize(lambda v: find(v) if v else 0)(lab)


@pytest.mark.parametrize("seed", [0, 1])
def test_flood_matches_ndimage_label(seed, monkeypatch):
    """The lazy flood of ``K⁺`` on root cells with a synthetic field equals the labelled component
    of the seed, and evaluates only that component and the cells next to it."""
    rng = np.random.default_rng(seed)
    shape = (12, 10, 6)
    blocked = rng.random(shape) < 0.45
    scene = load_scene(os.path.join(CONFIGS, "fig4_cross_parallel_gripper.yaml"))
    from cagejax.caging import prepare
    prep = prepare(scene)
    root = prep.target
    root = type(root)(root.lower, root.upper, shape, root.periodic, root.translation_axes)
    prep = type(prep)(prep.geom, root, prep.q, prep.period)
    eng = sp._Engine(prep, 0, GridSpec(coarse_levels=0, max_refinements=0))
    eng.tree.distant[:] = False
    eng.tree.evaluated[:] = False
    evaluated = []

    def fake(ids):
        t = eng.tree
        v = np.where(blocked.ravel()[ids], -1.0, 1.0)
        t.bounds[ids] = np.stack([v - 2, v, v] * 2, 1)
        t.evaluated[ids] = True
        evaluated.extend(ids.tolist())
    monkeypatch.setattr(eng, "evaluate", fake)
    q_cell = np.unravel_index(np.flatnonzero(~blocked.ravel())[0], shape)
    eng.q = root.centres(np.array(q_cell))
    seeds, k_over, reached, complete = eng.flood(math.inf)
    assert complete
    lab = _periodic_label(~blocked)
    want = (lab == lab[q_cell]).ravel()
    assert np.array_equal(k_over[:blocked.size], want)
    dilated = want.reshape(shape) | scipy.ndimage.binary_dilation(want.reshape(shape), iterations=1)
    dilated |= np.roll(want.reshape(shape), 1, 2) | np.roll(want.reshape(shape), -1, 2)
    assert set(evaluated) <= set(np.flatnonzero(dilated.ravel()).tolist())


# --- against the dense engine and the closed forms ---------------------------------------------

# a time cap no run reaches: "dense certain -> sparse certain" must not depend on the machine's load
GRID_SMALL = {"resolution": [32, 32, 16], "coarse_levels": 1, "max_refinements": 1, "max_seconds": 600}


def _dense_and_sparse(scene):
    """``(check_dense(scene), check(scene))``, the dense reference on a second thread: each compiles
    its own kernels (mostly on one core), so the two overlap on a 2-core machine."""
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(1) as pool:
        dense = pool.submit(check_dense, scene, keep_fields=False)
        res = check(scene, keep_fields=False)
        return dense.result(), res


def _agree(dense, sparse, where):
    """Both certain → the same verdict and booleans; dense certain → sparse certain."""
    assert_consistent_booleans(sparse)
    if dense.verdict != "unknown":
        assert sparse.verdict == dense.verdict, (where, dense.verdict, sparse.verdict, sparse.stats)
    if sparse.verdict != "unknown" and dense.verdict != "unknown":
        for k in ("interference", "caged", "grasp"):
            a, b = getattr(dense, k), getattr(sparse, k)
            assert a is None or b is None or a == b, (where, k, a, b)


def _bounds_consistent(res):
    lo, hi = res.interference_clearance_bounds
    assert lo <= hi
    if res.interference is not None:
        assert res.interference == (hi < 0)
    if res.verdict == "interference":
        return
    lo, hi = res.escape_clearance_bounds
    assert lo <= hi
    if res.caged is True:
        assert hi < 0
    if res.caged is False:
        assert lo > 0 and res.witness is not None
    lo, hi = res.deformation_depth_bounds
    assert lo <= hi
    if res.caged is True and res.soft_deformation is not None:
        assert res.soft_deformation == (lo > 0)


CONFIG_FILES = sorted(f for f in os.listdir(CONFIGS) if f.endswith(".yaml")
                      and yaml.safe_load(open(os.path.join(CONFIGS, f)))["object"]["shape"] in SHAPES)  # 2D only


@pytest.mark.parametrize("name", CONFIG_FILES)
def test_paper_configs_agree_with_dense(name):
    overrides = [f"grid.resolution=[{','.join(map(str, GRID_SMALL['resolution']))}]",
                 f"grid.coarse_levels={GRID_SMALL['coarse_levels']}",
                 f"grid.max_refinements={GRID_SMALL['max_refinements']}",
                 f"grid.max_seconds={GRID_SMALL['max_seconds']}"]
    scene = load_scene(os.path.join(CONFIGS, name), overrides)
    dense, res = _dense_and_sparse(scene)
    _agree(dense, res, name)
    _bounds_consistent(res)


SHAPE_KINDS = [("disc", lambda s: {"radius": 0.5 * s}),
               ("rectangle", lambda s: {"width": s, "height": 0.6 * s}),
               ("triangle", lambda s: {"side": 1.1 * s}),
               ("cross", lambda s: {"size": s, "thickness": 0.3 * s}),
               ("H", lambda s: {"size": s, "thickness": 0.25 * s}),
               ("L", lambda s: {"size": s, "thickness": 0.3 * s}),
               ("T", lambda s: {"size": s, "thickness": 0.3 * s}),
               ("U", lambda s: {"size": s, "thickness": 0.25 * s})]


def random_scene(k: int):
    """Scene ``k`` of the randomised set: a shape kind and hand in turn, random sizes, hand
    parameters and object pose, placed so that caged, escaping and interfering scenes all occur (the
    gripper a little wider than the object's extent across it, the robots' free circle a little
    wider or narrower than the object's circumradius), a small grid. Sample spacings scale with the
    object so each kind keeps its sample counts (few compiled kernels)."""
    from cagejax.shapes import SHAPES
    rng = np.random.default_rng(1000 + k)
    kind, params = SHAPE_KINDS[k % len(SHAPE_KINDS)]
    if (k // len(SHAPE_KINDS)) % 2 == 0:
        size = rng.uniform(0.025, 0.04)
        theta = float(rng.uniform(-0.2, 0.2))
        shape = SHAPES[kind].from_params(params(size))
        outline = np.asarray(shape.boundary_samples(size / 50), np.float64)
        c, s = math.cos(theta), math.sin(theta)
        x = c * outline[:, 0] - s * outline[:, 1]
        y = s * outline[:, 0] + c * outline[:, 1]
        w = rng.uniform(0.98, 1.5) * 2 * np.max(np.abs(x))
        hand = {"type": "parallel_gripper",
                "params": {"width": float(w), "finger_length": 0.06, "pad_thickness": float(rng.uniform(0.002, 0.006)),
                           "tip_length": float(rng.uniform(0.004, 0.01))}}
        pose = [float(rng.normal(0, 0.001)), float(-np.min(y) + rng.uniform(0.0, 0.012)), theta]
    else:
        size = rng.uniform(0.25, 0.4)
        shape = SHAPES[kind].from_params(params(size))
        count = 3 + (k // (2 * len(SHAPE_KINDS))) % 2
        spread = 0.17 + shape.circumradius() * rng.uniform(0.9, 1.6)
        hand = {"type": "disc_robots",
                "params": {"count": count, "robot_radius": 0.17, "soft_thickness": 0.03, "spread": float(spread),
                           "phase": float(rng.uniform(0, 0.5))}}
        pose = [float(rng.normal(0, 0.01)), float(rng.normal(0, 0.01)), float(rng.uniform(0, math.pi))]
    grid = dict(GRID_SMALL, sample_spacing=float(size / 12))
    data = {"object": {"shape": kind, "params": params(size), "pose": pose}, "hand": hand, "grid": grid}
    return scene_from_dict(data, source=f"<random scene {k}>")


N_RANDOM = int(os.environ.get("CAGEJAX_SPARSE_SCENES", "32"))


@pytest.mark.parametrize("k", range(N_RANDOM))
def test_random_scenes_agree_with_dense(k):
    scene = random_scene(k)
    dense, res = _dense_and_sparse(scene)        # the same finest level in both engines
    _agree(dense, res, k)
    _bounds_consistent(res)


ORACLE_GRID = GridSpec(resolution=(32, 32, 16), coarse_levels=1, max_refinements=6)


@pytest.mark.parametrize("n, rho", [(3, 0.1470), (3, 0.1520), (3, 0.160), (3, 0.1680), (3, 0.1715),
                                    (3, 0.1740), (3, 0.185), (4, 0.1685), (4, 0.190), (4, 0.2070),
                                    (4, 0.2140), (4, 0.230)])
def test_disc_robots_oracle(n, rho):
    scene = scene_disc_robots(n, rho, grid=ORACLE_GRID)
    orc = oracle_disc_robots(n, rho)
    res = check(scene, keep_fields=False)
    _oracle_sound(res, orc)


@pytest.mark.parametrize("w", [0.0395, 0.041, 0.045, 0.0495, 0.0505, 0.052, 0.0555, 0.0565, 0.06])
def test_gripper_oracle(w):
    scene = scene_gripper(w, grid=ORACLE_GRID)
    orc = oracle_gripper(w)
    res = check(scene, keep_fields=False)
    _oracle_sound(res, orc)


# points 0.5 mm (gripper, a 4 cm disc) and 1 mm (robots, a 10 cm disc among 0.2 m robots) from
# each threshold: the sparse engine decides them all with its default settings
DECISIVE = [("gripper", t + d) for t in (0.040, 0.050, 0.056) for d in (-5e-4, 5e-4)] + \
           [("robots", t + d) for t in (0.15, 0.17, 0.15 / math.sin(math.pi / 3)) for d in (-1e-3, 1e-3)]


@pytest.mark.parametrize("hand, x", DECISIVE)
def test_decisive_away_from_thresholds(hand, x):
    if hand == "gripper":
        scene, orc = scene_gripper(x, grid=ORACLE_GRID), oracle_gripper(x)
    else:
        scene, orc = scene_disc_robots(3, x, grid=ORACLE_GRID), oracle_disc_robots(3, x)
    res = check(scene, keep_fields=False)
    _oracle_sound(res, orc)
    assert res.verdict == orc["verdict"], (res.verdict, orc["verdict"], res.to_json())


def _oracle_sound(res, orc):
    """Never a wrong certain answer; decisive unless within the interval's reach of a threshold; the
    certified intervals hold the closed-form values."""
    assert_consistent_booleans(res)
    _bounds_consistent(res)
    assert res.verdict == orc["verdict"] or res.verdict == "unknown", (res.verdict, orc)
    for k, o in (("interference", "interference"), ("caged", "caged"), ("grasp", "grasp")):
        v = getattr(res, k)
        assert v is None or v == orc[o], (k, v, orc)
    if res.verdict == "unknown":
        assert orc["near"], (res.undecided, res.to_json(), orc)
    if orc["escape"] is not None and res.caged is not None and res.verdict != "interference":
        lo, hi = res.escape_clearance_bounds
        assert lo - 1e-6 <= orc["escape"] <= hi + 1e-6, (lo, orc["escape"], hi)
    if orc["caged"] and orc["depth"] is not None and res.caged is True:
        lo, hi = res.deformation_depth_bounds
        assert lo - 1e-6 <= orc["depth"] <= hi + 1e-6, (lo, orc["depth"], hi)


def test_fig4_near_threshold_is_decided():
    """The cross in the gripper opened to 50 and 51 mm: the dense engine at the shipped settings
    leaves 50 mm unknown (a free passage about 0.47 mm wide); the sparse one certifies the escape."""
    for w in (0.051, 0.050):
        scene = load_scene(os.path.join(CONFIGS, "fig4_cross_parallel_gripper.yaml"), [f"hand.params.width={w}"])
        res = check(scene, keep_fields=False)
        assert res.verdict == "not_caged", (w, res.to_json())
        assert res.escape_clearance_bounds[0] > 0 and len(res.witness) > 1


@pytest.mark.parametrize("root, max_level, exact", [((3, 2, 5), (6, 6, 6), True),
                                                    ((2,) * 6, (30,) * 6, False)])
def test_find_returns_each_cell_and_nothing_else(root, max_level, exact):
    # the key of (level, index): exact bit packing where it fits in 63 bits, else a checked hash; either
    # way find gives every cell of a randomly split tree its own id and -1 for cells the tree lacks
    d = len(root)
    space = sp.PlanarCells((0.0,) * d, (1.0,) * d, root, (False,) * d, max_level, 0.1, min(d, 3))
    tree = sp._Tree(space)
    assert tree._exact is exact
    rng = np.random.default_rng(7)
    for _ in range(3):
        leaves = np.flatnonzero(tree.child[:tree.n] < 0)
        pick = rng.choice(leaves, size=max(1, len(leaves) // 5), replace=False)
        axes = rng.random((len(pick), d)) < 0.5
        axes[np.arange(len(pick)), rng.integers(0, d, len(pick))] = True
        tree.split(pick, axes)
    ids = np.arange(tree.n)
    level, index = tree.level[ids].astype(np.int64), tree.index[ids]
    assert np.array_equal(tree.find(level, index), ids)
    # the children a leaf would have along axis 0 (in range at their level, not in the tree): none found
    leaf = ids[(tree.child[ids] < 0) & (level[:, 0] < max_level[0])]
    finer, child = level[leaf].copy(), index[leaf].copy()
    finer[:, 0] += 1
    child[:, 0] *= 2
    assert len(leaf) and np.all(tree.find(finer, child) == -1)
    assert np.all(tree.find(finer, child + np.eye(d, dtype=np.int64)[0]) == -1)
