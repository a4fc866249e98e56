"""cagejax.poses.quaternion against independent references: SciPy's rotations (x y z w order, converted),
matrices against rotated vectors, products against matrix products, the shortest rotation between two
vectors (equal, generic, opposite), and the same values from NumPy and jax.numpy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cagejax.poses import quaternion as Q

RNG = np.random.default_rng(20261221)


def unit_quats(n, shape=()):
    q = RNG.normal(size=shape + (n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def unit_vectors(n):
    v = RNG.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def scipy_of(q):
    """SciPy rotation of ``w x y z`` quaternions (SciPy's order is ``x y z w``)."""
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])


def wxyz(r: Rotation) -> np.ndarray:
    return r.as_quat()[..., [3, 0, 1, 2]]


def same_rotation(p, q, atol=1e-12):
    """``p`` and ``q`` are the same rotations (``q ~ −q``)."""
    dot = np.abs(np.sum(np.asarray(p) * np.asarray(q), -1))
    np.testing.assert_allclose(dot, 1.0, atol=atol)


def test_rotate_and_matrix_match_scipy():
    q, v = unit_quats(200), RNG.normal(size=(200, 3))
    ref = scipy_of(q)
    np.testing.assert_allclose(Q.rotate(q, v), ref.apply(v), atol=1e-12)
    np.testing.assert_allclose(Q.to_matrix(q), ref.as_matrix(), atol=1e-12)
    # the matrix applied to a vector is the quaternion rotation of that vector, batched over [5, 40]
    qb, vb = unit_quats(40, (5,)), RNG.normal(size=(5, 40, 3))
    np.testing.assert_allclose(np.einsum("...ij,...j->...i", Q.to_matrix(qb), vb), Q.rotate(qb, vb), atol=1e-12)
    np.testing.assert_allclose(Q.to_matrix(q) @ np.swapaxes(Q.to_matrix(q), -1, -2), np.broadcast_to(np.eye(3), (200, 3, 3)),
                               atol=1e-12)


def test_multiply_is_composition_q_first():
    p, q, v = unit_quats(200), unit_quats(200), RNG.normal(size=(200, 3))
    pq = Q.multiply(p, q)
    same_rotation(pq, wxyz(scipy_of(p) * scipy_of(q)))     # SciPy's a * b applies b first
    np.testing.assert_allclose(Q.to_matrix(pq), Q.to_matrix(p) @ Q.to_matrix(q), atol=1e-12)
    np.testing.assert_allclose(Q.rotate(pq, v), Q.rotate(p, Q.rotate(q, v)), atol=1e-12)
    # the Hamilton units: i j = k, j i = −k, i i = −1
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    np.testing.assert_array_equal(Q.multiply(i, j), k)
    np.testing.assert_array_equal(Q.multiply(j, i), -k)
    np.testing.assert_array_equal(Q.multiply(i, i), -np.eye(4)[0])
    # broadcasting: [3, 1, 4] × [7, 4] -> [3, 7, 4]
    a, b = unit_quats(1, (3,)), unit_quats(7)
    np.testing.assert_allclose(Q.multiply(a, b)[2, 5], Q.multiply(a[2, 0], b[5]), atol=0)


def test_conjugate_inverts_and_normalize():
    q = unit_quats(100)
    np.testing.assert_allclose(Q.multiply(q, Q.conjugate(q)), np.broadcast_to([1.0, 0, 0, 0], q.shape), atol=1e-12)
    same_rotation(Q.conjugate(q), wxyz(scipy_of(q).inv()))
    raw = RNG.normal(size=(50, 4)) * 3.0
    np.testing.assert_allclose(np.linalg.norm(Q.normalize(raw), axis=-1), 1.0, atol=1e-12)
    same_rotation(Q.normalize(raw), raw / np.linalg.norm(raw, axis=-1, keepdims=True))
    np.testing.assert_array_equal(Q.normalize(np.zeros((2, 4))), [[1.0, 0, 0, 0], [1.0, 0, 0, 0]])


def test_axis_angle_and_rotation_vector_match_scipy():
    rv = RNG.normal(size=(200, 3)) * 1.5                      # rad
    same_rotation(Q.from_rotvec(rv), wxyz(Rotation.from_rotvec(rv)))
    angle = np.linalg.norm(rv, axis=-1)
    same_rotation(Q.from_axis_angle(rv * 7.0, angle), wxyz(Rotation.from_rotvec(rv)))   # the axis is normalised
    # a positive angle about z takes x towards y
    np.testing.assert_allclose(Q.rotate(Q.from_axis_angle([0.0, 0, 1], np.pi / 2), [1.0, 0, 0]), [0, 1, 0], atol=1e-15)
    # tiny and zero rotation vectors: the limit v / 2, the identity at 0
    tiny = np.array([[0.0, 0, 0], [1e-12, -2e-12, 3e-12]])
    np.testing.assert_array_equal(Q.from_rotvec(tiny)[0], [1.0, 0, 0, 0])
    np.testing.assert_allclose(Q.from_rotvec(tiny)[1], [1.0, 5e-13, -1e-12, 1.5e-12], rtol=1e-12)


def test_between_rotates_u_onto_v():
    u, v = unit_vectors(300), unit_vectors(300)
    v[:20] = u[:20]                                  # equal: the identity
    v[20:40] = -u[20:40]                             # opposite: a half turn about an axis ⟂ u
    v[40:60] = -u[40:60] + 1e-5 * unit_vectors(20)   # nearly opposite, within the default tolerance
    v[40:60] /= np.linalg.norm(v[40:60], axis=-1, keepdims=True)
    q = Q.between(u, v)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(Q.rotate(q[:40], u[:40]), v[:40], atol=1e-12)
    np.testing.assert_allclose(Q.rotate(q[40:60], u[40:60]), v[40:60], atol=2e-5)
    np.testing.assert_allclose(Q.rotate(q[60:], u[60:]), v[60:], atol=1e-12)
    np.testing.assert_allclose(q[:20], np.broadcast_to([1.0, 0, 0, 0], (20, 4)), atol=1e-15)
    np.testing.assert_allclose(q[20:60, 0], 0.0, atol=0)                                # half turns
    np.testing.assert_allclose(np.sum(q[20:60, 1:] * u[20:60], -1), 0.0, atol=1e-12)    # about axes ⟂ u
    # shortest: the angle of the generic rotations is the angle between u and v (SciPy's measure)
    angle = scipy_of(q[60:]).magnitude()
    np.testing.assert_allclose(angle, np.arccos(np.clip(np.sum(u[60:] * v[60:], -1), -1, 1)), atol=1e-7)
    # the opposite case's axis: the given one, or u × (the coordinate axis least aligned with u)
    z = np.array([0.0, 0, 1])
    np.testing.assert_array_equal(Q.between(z, -z), [0.0, 0, 1, 0])
    np.testing.assert_array_equal(Q.between(z, -z, half_turn_axis=[2.0, 0, 0]), [0.0, 1, 0, 0])
    # the tolerance: 1 + u·v ≈ 5e-9 is a generic rotation at tol 1e-9, a half turn at 1e-6
    w = np.array([1e-4, 0, -np.sqrt(1 - 1e-8)])
    np.testing.assert_allclose(Q.rotate(Q.between(z, w, tol=1e-9), z), w, atol=1e-12)
    assert Q.between(z, w)[0] == 0.0


def test_numpy_and_jax_agree():
    q, p, v = unit_quats(64), unit_quats(64), RNG.normal(size=(64, 3))
    u, w = unit_vectors(64), unit_vectors(64)
    w[:8] = -u[:8]
    cases = {
        "multiply": lambda xp: Q.multiply(xp.asarray(q), xp.asarray(p), xp),
        "conjugate": lambda xp: Q.conjugate(xp.asarray(q), xp),
        "normalize": lambda xp: Q.normalize(xp.asarray(np.concatenate([q * 3, np.zeros((1, 4))])), xp),
        "rotate": lambda xp: Q.rotate(xp.asarray(q), xp.asarray(v), xp),
        "to_matrix": lambda xp: Q.to_matrix(xp.asarray(q), xp),
        "from_axis_angle": lambda xp: Q.from_axis_angle(xp.asarray(v), xp.asarray(v[:, 0]), xp),
        "from_rotvec": lambda xp: Q.from_rotvec(xp.asarray(np.concatenate([v, np.zeros((1, 3))])), xp),
        "between": lambda xp: Q.between(xp.asarray(u), xp.asarray(w), xp),
    }
    with jax.enable_x64(True):
        for name, f in cases.items():
            ref = f(np)
            assert isinstance(ref, np.ndarray) and ref.dtype == np.float64, name      # host: NumPy float64
            got = f(jnp)
            assert isinstance(got, jax.Array) and got.dtype == jnp.float64, name
            np.testing.assert_allclose(np.asarray(got), ref, rtol=1e-14, atol=1e-15, err_msg=name)
            np.testing.assert_allclose(np.asarray(jax.jit(lambda: f(jnp))()), ref, rtol=1e-14, atol=1e-15, err_msg=name)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_dtype_follows_the_input(dtype):
    q, v = unit_quats(5).astype(dtype), RNG.normal(size=(5, 3)).astype(dtype)
    for out in (Q.multiply(q, q), Q.conjugate(q), Q.normalize(q), Q.rotate(q, v), Q.to_matrix(q),
                Q.from_rotvec(v), Q.between(v, v[::-1]), Q.from_axis_angle(v, v[:, 0])):
        assert out.dtype == dtype
