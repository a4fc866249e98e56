"""3D SDF primitives, combinators and the hand-part container against brute-force references: dense
random clouds on each surface (k-d tree distances: the sign, never overstating, exactness to the
clouds' covering radius), the projection ``p − f ∇f`` onto the reference surface (exactness to
2e-5 m), analytic membership for the sign."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import surface3d as ref
from cagejax.geometry import sdf3d
from cagejax.geometry.parts3d import Parts3D

CLOUD = 150_000
COVER = 4e-4        # m: the random clouds' covering radius on these few-cm surfaces, with margin
F32 = 2e-6          # m: float32 rounding at these magnitudes


def _rot(seed):
    q = np.random.default_rng(seed).normal(size=4)
    q /= np.linalg.norm(q)
    return q, np.asarray(sdf3d.quat_to_matrix(jnp.asarray(q, jnp.float32)), np.float64)


def _queries(pieces, rng, n=300, margin=0.02):
    return ref.queries(pieces, rng, n, margin)


def _compare(values, pieces, pts, rng, fn=None, **kw):
    """Against the cloud; with ``fn`` (the SDF as a function) also exact to 2e-5 m by projection on the
    sides it is meant to be exact."""
    ref.compare_sdf(values, pieces, pts, rng, cloud_n=CLOUD, cover=COVER, f32=F32, **kw)
    if fn is not None and kw.get("factor") is None:
        ref.projection_check(fn, pieces, pts, sides=(kw.get("exact_outside", True), kw.get("exact_inside", True)))


def _p(pts):
    return jnp.asarray(pts, jnp.float32)


_parts_sdf = jax.jit(lambda parts, p: parts.sdf(p))          # one compilation instead of op-by-op
_parts_sdf_each = jax.jit(lambda parts, p: parts.sdf_each(p))


def test_sphere_and_box_exact():
    rng = np.random.default_rng(0)
    c, r = np.array([0.01, -0.02, 0.005]), 0.02
    pieces = [ref.sphere(c, r)]
    pts = _queries(pieces, rng)
    f = lambda x: sdf3d.sphere(x - _p(c), r)  # noqa: E731
    _compare(f(_p(pts)), pieces, pts, rng, fn=f)
    q, rot = _rot(1)
    h = np.array([0.02, 0.012, 0.006])
    pieces = [ref.box(c, h, rot)]
    pts = _queries(pieces, rng)
    f = lambda x: sdf3d.box(x, _p(h), _p(q), _p(c))  # noqa: E731
    _compare(f(_p(pts)), pieces, pts, rng, fn=f)


def test_capsule_cylinder_torus_exact():
    rng = np.random.default_rng(2)
    a, b = np.array([0.01, 0.0, -0.01]), np.array([-0.01, 0.02, 0.015])
    pieces = ref.capsule(a, b, 0.008)
    pts = _queries(pieces, rng)
    f = lambda x: sdf3d.capsule(x, _p(a), _p(b), 0.008)  # noqa: E731
    _compare(f(_p(pts)), pieces, pts, rng, fn=f)
    pieces = ref.cylinder(a, b, 0.012)
    pts = _queries(pieces, rng)
    f = lambda x: sdf3d.cylinder(x, _p(a), _p(b), 0.012)  # noqa: E731
    _compare(f(_p(pts)), pieces, pts, rng, fn=f)
    c, u = np.array([0.0, 0.01, 0.0]), ref.unit([0.3, -0.5, 0.8])
    pieces = [ref.torus(c, u, 0.02, 0.006)]
    pts = _queries(pieces, rng)
    f = lambda x: sdf3d.torus(x, 0.02, 0.006, _p(c), _p(u))  # noqa: E731
    _compare(f(_p(pts)), pieces, pts, rng, fn=f)
    pieces = [ref.torus(np.zeros(3), [0, 0, 1.0], 0.02, 0.006)]
    f = lambda x: sdf3d.torus(x, 0.02, 0.006)  # noqa: E731
    _compare(f(_p(pts - c)), pieces, pts - c, rng, fn=f)


def test_tube_exact():
    rng = np.random.default_rng(3)
    pieces = ref.tube([0, 0, -0.015], [0, 0, 0.015], 0.012, 0.02)
    pts = _queries(pieces, rng, n=400)
    f = lambda x: sdf3d.tube_z_xyz(x[..., 0], x[..., 1], x[..., 2], 0.012, 0.02, 0.015)  # noqa: E731
    _compare(f(_p(pts)), pieces, pts, rng, fn=f)


def test_ellipsoid_bound_never_overstates():
    rng = np.random.default_rng(4)
    radii = np.array([0.03, 0.015, 0.01])
    pieces = [ref.ellipsoid(radii)]
    pts = _queries(pieces, rng, n=500)
    v = sdf3d.ellipsoid_bound(_p(pts), _p(radii))
    _compare(v, pieces, pts, rng, factor=0.01 / 0.03)
    assert np.any(np.abs(np.asarray(v)) < 0.9 * ref.cloud_distance(
        ref.union_surface(pieces, 20_000, rng), pts) - COVER), "a bound, not exact, for this one"
    # exact for a sphere
    pieces = [ref.sphere(np.zeros(3), 0.02)]
    f = lambda x: sdf3d.ellipsoid_bound(x, _p([0.02, 0.02, 0.02]))  # noqa: E731
    _compare(f(_p(pts)), pieces, pts, rng, fn=f)


def test_combinators():
    """union exact outside, intersection and difference exact inside; bounds on the other side."""
    rng = np.random.default_rng(5)
    ca, cb, r = np.array([0.0, 0, 0]), np.array([0.015, 0.005, 0]), 0.012
    A, B = ref.sphere(ca, r), ref.sphere(cb, r)
    pts = _queries([A, B], rng, n=1500, margin=0.003)
    a, b = sdf3d.sphere(_p(pts - ca), r), sdf3d.sphere(_p(pts - cb), r)
    _compare(sdf3d.union(a, b), [A, B], pts, rng, exact_inside=False,
             fn=lambda x: sdf3d.union(sdf3d.sphere(x - _p(ca), r), sdf3d.sphere(x - _p(cb), r)))
    # intersection: the lens, whose surface is A's sphere inside B and B's inside A
    inter = ref.Piece(lambda g, n: np.concatenate([
        (s := A.sample(g, n))[B.inside(s)], (t := B.sample(g, n))[A.inside(t)]]),
        lambda p: A.inside(p) & B.inside(p), A.area)
    _compare(sdf3d.intersection(a, b), [inter], pts, rng, exact_outside=False,
             fn=lambda x: sdf3d.intersection(sdf3d.sphere(x - _p(ca), r), sdf3d.sphere(x - _p(cb), r)))
    diff = ref.Piece(lambda g, n: np.concatenate([
        (s := A.sample(g, n))[~B.inside(s)], (t := B.sample(g, n))[A.inside(t)]]),
        lambda p: A.inside(p) & ~B.inside(p), A.area)
    _compare(sdf3d.difference(a, b), [diff], pts, rng, exact_outside=False,
             fn=lambda x: sdf3d.difference(sdf3d.sphere(x - _p(ca), r), sdf3d.sphere(x - _p(cb), r)))


def _parts():
    q, _ = _rot(7)
    return Parts3D.make(
        boxes=[[0.0, 0.0, 0.0, 0.01, 0.02, 0.005, *q], [0.1, 0, 0, 0.0, 0.01, 0.01, 1, 0, 0, 0]],
        spheres=[[0.03, 0.01, 0.0, 0.01]],
        capsules=[[-0.02, 0.0, 0.01, -0.02, 0.03, 0.02, 0.006]],
        cylinders=[[0.0, -0.03, -0.01, 0.01, -0.03, 0.02, 0.008]],
        tori=[[0.0, 0.0, 0.03, 0.0, 1.0, 1.0, 0.015, 0.004]])


def _parts_pieces(parts):
    b, s, c, y, t = (np.asarray(getattr(parts, k), np.float64) for k in
                     ("boxes", "spheres", "capsules", "cylinders", "tori"))
    rot = np.asarray(sdf3d.quat_to_matrix(jnp.asarray(b[0, 6:10], jnp.float32)), np.float64)
    return ref.flatten(ref.box(b[0, :3], b[0, 3:6], rot), ref.sphere(s[0, :3], s[0, 3]),
                       ref.capsule(c[0, :3], c[0, 3:6], c[0, 6]), ref.cylinder(y[0, :3], y[0, 3:6], y[0, 6]),
                       ref.torus(t[0, :3], t[0, 3:6], t[0, 6], t[0, 7]))


def test_parts3d_sdf_union_and_inactive():
    parts = _parts()
    assert parts.count == 6 and parts.active().tolist() == [True, False, True, True, True, True]
    rng = np.random.default_rng(8)
    pieces = _parts_pieces(parts)
    pts = _queries(pieces, rng, n=600)
    each = _parts_sdf_each(parts, _p(pts))
    assert each.shape == (600, 6) and bool(jnp.all(jnp.isinf(each[:, 1])))
    _compare(_parts_sdf(parts, _p(pts)), pieces, pts, rng, exact_inside=False, fn=lambda x: parts.sdf(x))
    assert float(Parts3D.make().sdf(jnp.zeros(3))) == np.inf


def test_parts3d_reference_points_bounds_transform():
    parts = _parts()
    refs = parts.reference_points()
    assert refs.shape == (6, 8, 3)
    each = _parts_sdf_each(parts, refs)                              # [6, 8, 6]
    own = np.asarray(jnp.stack([each[k, :, k] for k in range(6)]))
    act = np.asarray(parts.active())
    assert np.all(np.abs(own[act]) <= F32), "reference points lie on their part"
    # bounds: exact box of the active parts (against their dense surface cloud)
    rng = np.random.default_rng(9)
    cloud = ref.union_surface(_parts_pieces(parts), 40_000, rng)
    bb = parts.bounds()
    assert bb.dtype == np.float64
    assert np.all(cloud.min(0) >= bb[0] - F32) and np.all(cloud.max(0) <= bb[1] + F32)
    assert np.all(cloud.min(0) <= bb[0] + 1e-3) and np.all(cloud.max(0) >= bb[1] - 1e-3)
    # transformed: same values at moved points; bounds with a pose = bounds of the moved cloud
    pos, (q, rot) = np.array([0.1, -0.2, 0.05]), _rot(10)
    moved = parts.transformed(pos, q)
    pts = rng.uniform(-0.05, 0.05, size=(200, 3))
    np.testing.assert_allclose(_parts_sdf(moved, _p(pts @ rot.T + pos)), _parts_sdf(parts, _p(pts)),
                               atol=2e-6)
    bbm = parts.bounds((pos, q))
    mc = cloud @ rot.T + pos
    assert np.all(mc.min(0) >= bbm[0] - 1e-5) and np.all(mc.max(0) <= bbm[1] + 1e-5)
    assert np.all(mc.min(0) <= bbm[0] + 1e-3) and np.all(mc.max(0) >= bbm[1] - 1e-3)
    both = Parts3D.concat(parts, Parts3D.make(spheres=[[1.0, 0, 0, 0.1]]))
    assert both.count == 7 and both.spheres.shape == (2, 4)
    np.testing.assert_array_equal(_parts_sdf(both, _p(pts)), _parts_sdf(parts, _p(pts)))
    assert Parts3D.make().bounds().shape == (2, 3)


def test_lipschitz_and_finite_gradients():
    parts = _parts()
    rng = np.random.default_rng(11)
    p = rng.uniform(-0.05, 0.05, size=(2000, 3))
    dq = rng.normal(size=(2000, 3)) * 1e-3
    fns = {
        "parts": lambda x: parts.sdf(x),
        "ellipsoid": lambda x: sdf3d.ellipsoid_bound(x, jnp.array([0.03, 0.015, 0.01])),
        "tube": lambda x: sdf3d.tube_z_xyz(x[..., 0], x[..., 1], x[..., 2], 0.01, 0.02, 0.01),
    }
    fns = {k: jax.jit(f) for k, f in fns.items()}
    for name, f in fns.items():
        lhs = np.abs(np.asarray(f(_p(p + dq)), np.float64) - np.asarray(f(_p(p)), np.float64))
        assert np.all(lhs <= np.linalg.norm(dq, axis=1) * (1 + 1e-3) + F32), name
    # gradients at generic points and at the singular ones (centres, axes): finite, norm <= 1
    special = np.array([[0.03, 0.01, 0.0], [-0.02, 0.0, 0.015], [0.005, -0.03, 0.0], [0, 0, 0.03],
                        [0, 0, 0]], np.float32)
    x = np.concatenate([p[:200], special]).astype(np.float32)
    for name, f in fns.items():
        g = np.asarray(jax.jit(jax.vmap(jax.grad(f)))(jnp.asarray(x)))
        assert np.all(np.isfinite(g)), name
        assert np.all(np.linalg.norm(g, axis=1) <= 1 + 1e-4), name
    g0 = jax.grad(lambda v: sdf3d.sphere(v, 0.01))(jnp.zeros(3))
    assert np.all(np.isfinite(np.asarray(g0)))


def test_parts3d_traceable_by_vmap():
    """Radii traced by jit/vmap; a zero radius switches its part off (same array shapes)."""
    def sdf_at(radius):
        rows = jnp.array([[0.0, 0, 0, 0], [0.1, 0, 0, 0]]).at[:, 3].set(radius)
        return Parts3D.make(spheres=rows).sdf(jnp.array([0.05, 0.0, 0.0]))
    v = jax.jit(jax.vmap(sdf_at))(jnp.array([0.01, 0.02, 0.0]))
    np.testing.assert_allclose(np.asarray(v), [0.04, 0.03, np.inf], atol=1e-7)


@pytest.mark.parametrize("q", [[1.0, 0, 0, 0], [0.5, 0.5, 0.5, 0.5], [0.2, -0.3, 0.9, 0.1]])
def test_quaternion_helpers(q):
    q = sdf3d.quat_normalize(jnp.asarray(q, jnp.float32))
    r = np.asarray(sdf3d.quat_to_matrix(q), np.float64)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-6)
    assert abs(np.linalg.det(r) - 1) < 1e-6
    v = jnp.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(sdf3d.quat_rotate_inverse(q, sdf3d.quat_rotate(q, v)), v, atol=1e-6)
    q2 = sdf3d.quat_normalize(jnp.array([0.1, 0.7, -0.2, 0.3]))
    np.testing.assert_allclose(sdf3d.quat_rotate(sdf3d.quat_multiply(q, q2), v),
                               sdf3d.quat_rotate(q, sdf3d.quat_rotate(q2, v)), atol=1e-6)


def test_make_traced_equals_concrete():
    """``make`` takes a NumPy path on concrete input and a jnp path under jit: same parts."""
    p = _parts()
    rows = {k: getattr(p, k) for k in ("boxes", "spheres", "capsules", "cylinders", "tori")}
    rows["boxes"] = rows["boxes"].at[0, 6:10].multiply(3.0)          # un-normalised quaternion
    rows["tori"] = rows["tori"].at[0, 3:6].multiply(0.5)             # un-normalised axis
    eager = Parts3D.make(**rows)
    traced = jax.jit(lambda r: Parts3D.make(**r))(rows)
    for a, b in zip(jax.tree_util.tree_leaves(eager), jax.tree_util.tree_leaves(traced)):
        np.testing.assert_allclose(np.asarray(a, np.float64), np.asarray(b, np.float64), atol=1e-7)
    np.testing.assert_allclose(eager.boxes, p.boxes, atol=1e-7)
    np.testing.assert_allclose(eager.tori, p.tori, atol=1e-7)
