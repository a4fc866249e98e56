"""SDF combinators (union, intersection, difference, rigid transform) against NumPy geometry."""

import jax.numpy as jnp
import numpy as np
import pytest

from cagejax.geometry import sdf

RNG = np.random.default_rng(7)
P = RNG.uniform(-0.1, 0.1, (4000, 2)).astype(np.float32)


def disc_np(p, c, r):
    return np.linalg.norm(p - c, axis=1) - r


def _circle(c, r, n=20000):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)], 1)


def _distance(points, boundary):
    """Distance from each point to the nearest of dense boundary samples (m): the true distance to
    the boundary within half the sample spacing (< 8e-6 m here)."""
    from scipy.spatial import cKDTree
    return cKDTree(boundary).query(points)[0]


def test_union_intersection_difference_against_the_geometry_of_two_discs():
    """Signs and values against the geometry itself (the boundary of each combined shape sampled
    densely from its circles): the union is the exact distance outside and a bound inside, the
    intersection exact inside and a bound outside, the difference a bound everywhere."""
    ca, ra, cb, rb = np.array([0.0, 0.0]), 0.05, np.array([0.03, 0.0]), 0.04
    a, b = disc_np(P, ca, ra), disc_np(P, cb, rb)
    u, i, d = (np.asarray(f, np.float64) for f in (sdf.union(jnp.asarray(a), jnp.asarray(b)),
                                                    sdf.intersection(jnp.asarray(a), jnp.asarray(b)),
                                                    sdf.difference(jnp.asarray(a), jnp.asarray(b))))
    inside_a, inside_b = np.hypot(*(P - ca).T) < ra, np.hypot(*(P - cb).T) < rb    # from the points alone
    assert np.array_equal(u < 0, inside_a | inside_b)
    assert np.array_equal(i < 0, inside_a & inside_b)
    assert np.array_equal(d < 0, inside_a & ~inside_b)
    ring_a, ring_b = _circle(ca, ra), _circle(cb, rb)
    a_in_b, b_in_a = disc_np(ring_a, cb, rb) < 0, disc_np(ring_b, ca, ra) < 0
    union_edge = np.concatenate([ring_a[~a_in_b], ring_b[~b_in_a]])
    lens_edge = np.concatenate([ring_a[a_in_b], ring_b[b_in_a]])
    difference_edge = np.concatenate([ring_a[~a_in_b], ring_b[b_in_a]])
    tol = 1e-5
    to_union, to_lens, to_difference = (_distance(P, e) for e in (union_edge, lens_edge, difference_edge))
    out = u > 0
    assert out.sum() > 500 and (~out).sum() > 500
    np.testing.assert_allclose(u[out], to_union[out], atol=tol)                 # exact outside
    assert np.all(np.abs(u[~out]) <= to_union[~out] + tol)                       # a bound inside
    assert np.max(to_union[~out] - np.abs(u[~out])) > 0.005                      # (and not exact there)
    lens = i < 0
    assert lens.sum() > 200
    np.testing.assert_allclose(-i[lens], to_lens[lens], atol=tol)                # exact inside
    assert np.all(np.abs(i[~lens]) <= to_lens[~lens] + tol)                      # a bound outside
    assert np.all(np.abs(d) <= to_difference + tol)                              # a bound everywhere


def test_union_of_three_shapes_is_the_distance_to_their_union_outside():
    centres, radii = [np.array([0.0, 0.0]), np.array([0.05, 0.01]), np.array([-0.02, 0.05])], [0.03, 0.02, 0.025]
    u = np.asarray(sdf.union(*(jnp.asarray(disc_np(P, c, r)) for c, r in zip(centres, radii))), np.float64)
    rings = [_circle(c, r) for c, r in zip(centres, radii)]
    edge = np.concatenate([ring[np.all([np.hypot(*(ring - c).T) >= r for c, r in zip(centres, radii)
                                        if c is not centre], 0)]
                           for ring, centre in zip(rings, centres)])
    inside = np.any([np.hypot(*(P - c).T) < r for c, r in zip(centres, radii)], 0)
    assert np.array_equal(u < 0, inside)
    np.testing.assert_allclose(u[~inside], _distance(P[~inside], edge), atol=1e-5)


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (0.02, -0.01, 0.7), (-0.03, 0.04, -2.5)])
def test_transformed_box_is_the_moved_box(pose):
    half = jnp.array([0.03, 0.01])
    moved = sdf.transformed(lambda p: sdf.box(p, half), jnp.asarray(pose, jnp.float32))
    c, s = np.cos(pose[2]), np.sin(pose[2])
    local = (P - np.asarray(pose[:2])) @ np.array([[c, -s], [s, c]])     # world -> body: R^T (p - t)
    q = np.abs(local) - np.asarray(half)
    exact = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    assert np.allclose(np.asarray(moved(jnp.asarray(P))), exact, atol=1e-6)


def test_apply_pose_round_trip():
    pose = jnp.array([0.02, -0.03, 1.1])
    p = jnp.asarray(P[:50])
    assert np.allclose(np.asarray(sdf.apply_inverse_pose(pose, sdf.apply_pose(pose, p))), P[:50], atol=1e-6)
