"""``bottleneck_fill`` against references: ``scipy.ndimage.label`` for connectivity (face neighbours,
periodic axes merged across the wrap) and a NumPy widest-path Dijkstra for the max-min values.
Array shapes are fixed per test group to keep compilations few."""

from __future__ import annotations

import heapq
import itertools

import jax.numpy as jnp
import numpy as np
import pytest
from scipy import ndimage

from cagejax.cspace.topology import bottleneck_fill, seeded
from cagejax.cspace.topology import widest_path as witness_path

SHAPE_2D = (24, 24)
SHAPE_3D = (10, 10, 8)
SPIRAL = (63, 63)


def fill(c, start, periodic, stop=None, stop_above=np.inf):
    c = jnp.asarray(c, jnp.float32)
    stop = jnp.zeros(c.shape, bool) if stop is None else jnp.asarray(stop)
    w, passes, converged = bottleneck_fill(c, jnp.asarray(start, jnp.float32), stop, jnp.float32(stop_above),
                                           periodic=tuple(periodic))
    return np.asarray(w), int(passes), bool(converged)


# --- references ------------------------------------------------------------------------------

def label_periodic(mask, periodic):
    """Face-connected components of ``mask`` with the periodic axes wrapped (scipy + union-find)."""
    labels, n = ndimage.label(mask)
    parent = list(range(n + 1))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for ax, per in enumerate(periodic):
        if not per:
            continue
        first = np.take(labels, 0, axis=ax)
        last = np.take(labels, -1, axis=ax)
        for a, b in zip(first.ravel(), last.ravel()):
            if a and b:
                ra, rb = find(a), find(b)
                if ra != rb:
                    parent[ra] = rb
    roots = np.array([find(i) for i in range(n + 1)])
    return roots[labels]


def component_of(mask, seeds, periodic):
    lab = label_periodic(mask, periodic)
    ids = set(lab[seeds & mask].ravel()) - {0}
    return np.isin(lab, list(ids)) & mask


def widest_path(c, seeds, periodic):
    """Max over face-connected paths from a seed of the min of ``c`` along the path (Dijkstra)."""
    best = np.full(c.shape, -np.inf)
    heap = []
    for idx in zip(*np.nonzero(seeds)):
        best[idx] = c[idx]
        heap.append((-c[idx], idx))
    heapq.heapify(heap)
    while heap:
        negv, u = heapq.heappop(heap)
        if -negv < best[u]:
            continue
        for ax in range(c.ndim):
            for step in (-1, 1):
                v = list(u)
                v[ax] += step
                if periodic[ax]:
                    v[ax] %= c.shape[ax]
                elif not 0 <= v[ax] < c.shape[ax]:
                    continue
                v = tuple(v)
                val = min(-negv, c[v])
                if val > best[v]:
                    best[v] = val
                    heapq.heappush(heap, (-val, v))
    return best


def random_mask(rng, shape, p_free):
    return rng.random(shape) < p_free


def random_seeds(rng, mask, k):
    free = np.argwhere(mask)
    seeds = np.zeros(mask.shape, bool)
    for i in rng.choice(len(free), size=min(k, len(free)), replace=False):
        seeds[tuple(free[i])] = True
    return seeds


# --- connectivity against scipy.ndimage.label -----------------------------------------------------

CONNECTIVITY_CASES = [(shape, per, seed) for shape, per in (
    (SHAPE_2D, (False, False)), (SHAPE_2D, (False, True)),
    (SHAPE_3D, (False, False, False)), (SHAPE_3D, (False, False, True)))
    for seed in range(4)]


@pytest.mark.parametrize("shape, periodic, seed", CONNECTIVITY_CASES)
def test_flood_fill_matches_scipy_label(shape, periodic, seed):
    rng = np.random.default_rng(seed)
    p_free = 0.55 if len(shape) == 2 else 0.35       # near percolation: large, winding components
    mask = random_mask(rng, shape, p_free)
    seeds = random_seeds(rng, mask, seed % 3)
    lab, _ = ndimage.label(mask)
    seeds[tuple(np.argwhere(lab == np.argmax(np.bincount(lab.ravel())[1:]) + 1)[0])] = True  # the largest one
    c = np.where(mask, 1.0, -1.0)
    w, passes, converged = fill(c, seeded(jnp.asarray(c, jnp.float32), jnp.asarray(seeds)), periodic)
    assert converged
    np.testing.assert_array_equal(w >= 0, component_of(mask, seeds, periodic))
    # the component holds its value; every other cell is reached only through a blocked one
    comp = component_of(mask, seeds, periodic)
    assert np.all(w[comp] == 1.0)
    assert np.all(w[~comp] == -1.0)


@pytest.mark.parametrize("seed", range(3))
def test_periodic_axis_equals_tiled_grid(seed):
    """A periodic last axis connects like a grid tiled twice along it (then folded back)."""
    rng = np.random.default_rng(10 + seed)
    mask = random_mask(rng, SHAPE_2D, 0.55)
    seeds = random_seeds(rng, mask, 1)
    c = np.where(mask, 1.0, -1.0)
    w, _, _ = fill(c, seeded(jnp.asarray(c, jnp.float32), jnp.asarray(seeds)), (False, True))
    n = SHAPE_2D[1]
    tiled = np.concatenate([mask, mask, mask], axis=1)
    tseeds = np.concatenate([np.zeros_like(seeds), seeds, np.zeros_like(seeds)], axis=1)
    # every cell reachable through the wrap is reachable within three copies (the middle one seeded),
    # as long as a path needs to wind around at most once: check the fold is contained in the fill
    lab, _ = ndimage.label(tiled)
    comp = np.isin(lab, list(set(lab[tseeds].ravel()) - {0}))
    folded = comp[:, :n] | comp[:, n:2 * n] | comp[:, 2 * n:]
    assert np.all(folded <= (w >= 0))
    np.testing.assert_array_equal(w >= 0, component_of(mask, seeds, (False, True)))


@pytest.mark.parametrize("shape, periodic", [(SHAPE_2D, (False, False)), (SHAPE_3D, (False, False, True))])
@pytest.mark.parametrize("seed", range(2))
def test_thresholded_fill_is_component(shape, periodic, seed):
    """``fill >= τ`` is the set reachable from the seeds through cells with ``c >= τ``."""
    rng = np.random.default_rng(20 + seed)
    c = rng.normal(size=shape).astype(np.float32)
    seeds = np.zeros(shape, bool)
    seeds[tuple(np.asarray(shape) // 2)] = True
    c[seeds] = 3.0
    w, _, converged = fill(c, seeded(jnp.asarray(c), jnp.asarray(seeds)), periodic)
    assert converged
    for tau in (-1.0, -0.5, -0.1, 0.0, 0.3, 0.8):
        np.testing.assert_array_equal(w >= tau, component_of(c >= tau, seeds, periodic), err_msg=f"tau={tau}")


# --- max-min values against a Dijkstra reference ---------------------------------------------------

@pytest.mark.parametrize("shape, periodic", [(SHAPE_2D, (False, False)), (SHAPE_2D, (False, True)),
                                             (SHAPE_3D, (False, False, True))])
@pytest.mark.parametrize("seed", range(2))
def test_bottleneck_values_match_dijkstra(shape, periodic, seed):
    rng = np.random.default_rng(30 + seed)
    c = rng.normal(size=shape).astype(np.float32)
    c[rng.random(shape) < 0.2] = -np.inf                 # some walls
    seeds = random_seeds(rng, np.isfinite(c), 2)
    w, _, converged = fill(c, seeded(jnp.asarray(c), jnp.asarray(seeds)), periodic)
    assert converged
    ref = widest_path(c.astype(np.float64), seeds, periodic)
    np.testing.assert_array_equal(np.isneginf(w), np.isneginf(ref))
    fin = np.isfinite(ref)
    np.testing.assert_allclose(w[fin], ref[fin], rtol=0, atol=0)   # min/max are exact in float32


def test_warm_start_converges_to_same_fill():
    """A start between the seeded array and the true fill gives the same fill."""
    rng = np.random.default_rng(40)
    c = rng.normal(size=SHAPE_2D).astype(np.float32)
    seeds = np.zeros(SHAPE_2D, bool)
    seeds[3, 4] = True
    cold, _, _ = fill(c, seeded(jnp.asarray(c), jnp.asarray(seeds)), (False, False))
    pick = rng.random(SHAPE_2D) < 0.3
    warm_start = np.where(seeds, c, np.where(pick & np.isfinite(cold), cold - rng.random(SHAPE_2D), -np.inf))
    warm, _, _ = fill(c, warm_start, (False, False))
    np.testing.assert_array_equal(warm, cold)


def test_stop_ends_early_with_the_answer():
    rng = np.random.default_rng(41)
    mask = random_mask(rng, SHAPE_2D, 0.62)
    seeds = random_seeds(rng, mask, 1)
    c = np.where(mask, 1.0, -1.0)
    comp = component_of(mask, seeds, (False, False))
    target = comp & ~seeds
    assert target.any()
    stop = np.zeros(SHAPE_2D, bool)
    stop[tuple(np.argwhere(target)[-1])] = True
    start = seeded(jnp.asarray(c, jnp.float32), jnp.asarray(seeds))
    w, passes, _ = fill(c, start, (False, False), stop=stop, stop_above=0.0)
    assert np.all(w[stop] > 0)
    w_full, passes_full, converged = fill(c, start, (False, False))
    assert converged and passes <= passes_full
    assert np.all((w >= 0) <= (w_full >= 0))
    # a stop that can never be met: runs to convergence
    unreachable = ~comp & ~mask
    w2, passes2, conv2 = fill(c, start, (False, False), stop=unreachable, stop_above=0.0)
    assert conv2 and passes2 == passes_full
    np.testing.assert_array_equal(w2, w_full)


# --- long corridors: never a fixed number of passes ---------------------------------------------------

def spiral_mask(n):
    """A one-cell-wide square spiral corridor (walls one cell thick) from the centre outwards."""
    m = np.zeros((n, n), bool)
    x = y = n // 2
    m[x, y] = True
    dirs = itertools.cycle([(0, 1), (1, 0), (0, -1), (-1, 0)])
    length = 2
    while True:
        for _ in range(2):
            dx, dy = next(dirs)
            for _ in range(length):
                x, y = x + dx, y + dy
                if not (0 <= x < n and 0 <= y < n):
                    return m, (x - dx, y - dy)
                m[x, y] = True
        length += 2


def test_spiral_corridor_converges():
    mask, end = spiral_mask(SPIRAL[0])
    assert ndimage.label(mask)[1] == 1                  # one corridor
    # the corridor is long and winds: its cells are far apart along the path
    centre = (SPIRAL[0] // 2, SPIRAL[1] // 2)
    seeds = np.zeros(SPIRAL, bool)
    seeds[centre] = True
    c = np.where(mask, 1.0, -1.0).astype(np.float32)
    w, passes, converged = fill(c, seeded(jnp.asarray(c), jnp.asarray(seeds)), (False, False))
    assert converged
    np.testing.assert_array_equal(w >= 0, mask)
    assert w[end] == 1.0
    assert passes > 10                                 # many more than a handful of sweeps were needed
    # bottleneck along the corridor: one narrow cell halfway cuts the value beyond it
    cells = np.argwhere(mask)
    dist = widest_path(np.where(mask, 1.0, -np.inf), seeds, (False, False))
    assert np.all(dist[mask] == 1.0)
    c2 = c.copy()
    mid = tuple(cells[len(cells) // 2])
    c2[mid] = 0.25
    w2, _, conv2 = fill(c2, seeded(jnp.asarray(c2), jnp.asarray(seeds)), (False, False))
    ref = widest_path(c2.astype(np.float64), seeds, (False, False))
    assert conv2
    np.testing.assert_array_equal(w2, ref.astype(np.float32))
    assert np.count_nonzero(w2 == 0.25) > 100


# --- the witness path of a fill --------------------------------------------------------------------

def _outer(shape, periodic):
    ring = np.zeros(shape, bool)
    for ax, per in enumerate(periodic):
        if not per:
            ring[(slice(None),) * ax + (0,)] = ring[(slice(None),) * ax + (-1,)] = True
    return ring


@pytest.mark.parametrize("shape, periodic", [(SHAPE_2D, (False, False)), (SHAPE_3D, (False, False, True))])
@pytest.mark.parametrize("seed", range(3))
def test_witness_path_attains_the_bottleneck(shape, periodic, seed):
    """The path starts at a seed, ends on the goal, steps between face neighbours (wrapping on
    periodic axes) and its smallest ``c`` is the fill's best value on the goal (= Dijkstra's)."""
    rng = np.random.default_rng(60 + seed)
    c = rng.normal(size=shape).astype(np.float32)
    c[rng.random(shape) < 0.15] = -np.inf
    seeds = random_seeds(rng, np.isfinite(c), 1)
    w, _, _ = fill(c, seeded(jnp.asarray(c), jnp.asarray(seeds)), periodic)
    goal = _outer(shape, periodic)
    cells, value = witness_path(c, w, seeds, goal, periodic)
    ref = widest_path(c.astype(np.float64), seeds, periodic)
    assert value == np.max(ref[goal])
    assert seeds[tuple(cells[0])] and goal[tuple(cells[-1])]
    assert min(c[tuple(i)] for i in cells) == value
    for a, b in zip(cells[:-1], cells[1:]):
        d = np.abs(a - b)
        for ax, per in enumerate(periodic):
            if per:
                d[ax] = min(d[ax], shape[ax] - d[ax])
        assert d.sum() == 1


def test_witness_path_is_none_when_the_goal_is_unreachable():
    c = np.ones((8, 8), np.float32)
    c[2, 1:7] = c[5, 1:7] = c[2:6, 1] = c[2:6, 6] = -np.inf      # a closed wall around the middle
    seeds = np.zeros(c.shape, bool)
    seeds[3, 3] = True
    w, _, _ = fill(c, seeded(jnp.asarray(c), jnp.asarray(seeds)), (False, False))
    cells, value = witness_path(c, w, seeds, _outer(c.shape, (False, False)), (False, False))
    assert cells is None and value == -np.inf
