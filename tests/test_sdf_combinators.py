"""SDF combinators (union, intersection, difference, rigid transform) against NumPy geometry."""

import jax.numpy as jnp
import numpy as np
import pytest

from cagejax.geometry import sdf

RNG = np.random.default_rng(7)
P = RNG.uniform(-0.1, 0.1, (4000, 2)).astype(np.float32)


def disc_np(p, c, r):
    return np.linalg.norm(p - c, axis=1) - r


def test_union_intersection_difference_signs_and_values():
    a = disc_np(P, np.array([0.0, 0.0]), 0.05)
    b = disc_np(P, np.array([0.03, 0.0]), 0.04)
    ja, jb = jnp.asarray(a), jnp.asarray(b)
    u, i, d = (np.asarray(f) for f in (sdf.union(ja, jb), sdf.intersection(ja, jb), sdf.difference(ja, jb)))
    inside_a, inside_b = a < 0, b < 0
    assert np.array_equal(u < 0, inside_a | inside_b)
    assert np.array_equal(i < 0, inside_a & inside_b)
    assert np.array_equal(d < 0, inside_a & ~inside_b)
    # exact where the combinator is exact: the union outside, the intersection inside
    out = ~(inside_a | inside_b)
    assert np.allclose(u[out], np.minimum(a, b)[out])
    # bounds never overstate a distance: |union| <= distance to the union's boundary, sampled densely
    t = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    ring_a = np.stack([0.05 * np.cos(t), 0.05 * np.sin(t)], 1)
    ring_b = np.stack([0.03 + 0.04 * np.cos(t), 0.04 * np.sin(t)], 1)
    boundary = np.concatenate([ring_a[disc_np(ring_a, np.array([0.03, 0.0]), 0.04) >= 0],
                               ring_b[disc_np(ring_b, np.array([0.0, 0.0]), 0.05) >= 0]])
    sub = P[:500]
    dist = np.min(np.linalg.norm(sub[:, None] - boundary[None], axis=2), axis=1)
    assert np.all(np.abs(u[:500]) <= dist + 1e-5)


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
