"""The 3D shape library against independent NumPy references (surface3d): SDF exactness or bound,
covering boundary samples, skeletons, circumradius and bounds, symmetry groups, volumes, parameter
errors, and the MuJoCo decompositions' stated deviation."""

import math
import zlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import ConvexHull

import surface3d as ref
from cagejax.geometry import sdf3d
from cagejax.shapes3d import SHAPES_3D
from cagejax.shapes3d.base import box_symmetry
from cagejax.spec import ParamError

# a few-cm object of each kind (plausible real dimensions)
PARAMS = {
    "sphere": {"radius": 0.02},
    "cuboid": {"size": [0.04, 0.03, 0.02]},
    "ellipsoid": {"radii": [0.03, 0.02, 0.015]},
    "torus": {"major_radius": 0.025, "minor_radius": 0.007},
    "solid_cylinder": {"radius": 0.015, "height": 0.05},
    "hollow_cylinder": {"outer_radius": 0.02, "inner_radius": 0.014, "height": 0.04},
    "dumbbell": {"ball_radius": 0.012, "bar_radius": 0.005, "bar_length": 0.05},
    "bulb": {"ball_radius": 0.02, "neck_radius": 0.008, "neck_length": 0.015},
    "cup": {"outer_radius": 0.025, "wall_thickness": 0.004, "height": 0.05, "bottom_thickness": 0.006},
}
F32 = 2e-6


def reference(name, p):
    """Independent reference solid (a union of pieces) of each shape."""
    z = np.array([0, 0, 1.0])
    if name == "sphere":
        return [ref.sphere(np.zeros(3), p["radius"])]
    if name == "cuboid":
        return [ref.box(np.zeros(3), np.array(p["size"]) / 2)]
    if name == "ellipsoid":
        return [ref.ellipsoid(p["radii"])]
    if name == "torus":
        return [ref.torus(np.zeros(3), z, p["major_radius"], p["minor_radius"])]
    if name == "solid_cylinder":
        return ref.cylinder(-z * p["height"] / 2, z * p["height"] / 2, p["radius"])
    if name == "hollow_cylinder":
        return ref.tube(-z * p["height"] / 2, z * p["height"] / 2, p["inner_radius"], p["outer_radius"])
    if name == "dumbbell":
        h = p["bar_length"] / 2
        return ref.flatten(ref.sphere(z * h, p["ball_radius"]), ref.sphere(-z * h, p["ball_radius"]),
                           ref.cylinder(-z * h, z * h, p["bar_radius"]))
    if name == "bulb":
        big, ell = p["ball_radius"], p["neck_length"]
        return ref.flatten(ref.sphere(-z * ell / 2, big),
                           ref.cylinder(-z * ell / 2, z * (big + ell / 2), p["neck_radius"]))
    if name == "cup":
        big, h, b = p["outer_radius"], p["height"], p["bottom_thickness"]
        return ref.flatten(ref.cylinder(-z * h / 2, z * (-h / 2 + b), big),
                           ref.tube(-z * h / 2, z * h / 2, big - p["wall_thickness"], big))
    raise KeyError(name)


def shape(name):
    return SHAPES_3D[name].from_params(PARAMS[name])


def _p(x):
    return jnp.asarray(x, jnp.float32)


_JIT_SDF = {}


def _jit_sdf(s):
    """One jitted ``sdf`` per shape class, each under its own name. With a single jitted lambda for
    every class, two full suites (of five, each with a fresh compilation cache and two workers) ran one
    class's SDF for another class with the same leaf shapes (the torus evaluated as a solid cylinder
    of radius ``major_radius`` and height ``minor_radius``; the dumbbell as a shape without its half
    turn); no run of these tests alone, nor of the two classes in either order from a filled or
    empty cache, reproduced it."""
    cls = type(s)
    if cls not in _JIT_SDF:
        def f(sh, p):
            return sh.sdf(p)
        f.__name__ = f.__qualname__ = f"sdf_{cls.name}"
        _JIT_SDF[cls] = jax.jit(f)
    return _JIT_SDF[cls]


def sdf(s, pts):
    """``s.sdf`` at host points ``[N, 3]`` as float64, jitted with ``N`` padded to a power of two
    (few compilations instead of one per op and size)."""
    pts = np.asarray(pts, np.float32)
    n = max(1024, 1 << (len(pts) - 1).bit_length())
    padded = np.concatenate([pts, np.zeros((n - len(pts), 3), np.float32)])
    return np.asarray(_jit_sdf(s)(s, jnp.asarray(padded)), np.float64)[: len(pts)]


def test_registry_covers_the_library():
    assert set(SHAPES_3D) == set(PARAMS)
    for name, cls in SHAPES_3D.items():
        assert cls.name == name and all(spec.doc for spec in cls.PARAMS.values())
        assert cls.SDF_KIND in ("exact", "exact outside", "bound")


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_sdf_against_reference(name):
    s, pieces = shape(name), reference(name, PARAMS[name])
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    pts = ref.queries(pieces, rng, n=600, margin=0.01)
    kind = s.SDF_KIND
    factor = None
    if kind == "bound":
        r = np.asarray(PARAMS[name]["radii"])
        factor = r.min() / r.max()
    ref.compare_sdf(sdf(s, pts), pieces, pts, rng, cloud_n=150_000, cover=4e-4,
                    exact_inside=kind == "exact", factor=factor, f32=F32)
    if kind == "exact":
        _projection_check(s, pieces, pts)


def _projection_check(s, pieces, pts):
    ref.projection_check(lambda p: s.sdf(p), pieces, pts)


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_boundary_samples_cover(name):
    """Every surface point (independent random ones) within spacing/2 of a sample; samples lie on the
    surface."""
    s, pieces = shape(name), reference(name, PARAMS[name])
    rng = np.random.default_rng(1)
    for spacing in (0.004, 0.0015):
        samples = s.boundary_samples(spacing)
        assert samples.dtype == np.float64 and samples.shape[1] == 3
        assert np.max(np.abs(sdf(s, samples))) <= F32
        surf = ref.union_surface(pieces, 30_000, rng)
        d = ref.cloud_distance(samples, surf)
        assert d.max() <= spacing / 2 + 1e-12, f"{d.max():.3e} > {spacing / 2:.3e}"


def test_boundary_samples_cover_fails_when_too_sparse():
    """The covering check above has teeth: the torus sampled at twice the spacing leaves gaps."""
    s, pieces = shape("torus"), reference("torus", PARAMS["torus"])
    surf = ref.union_surface(pieces, 30_000, np.random.default_rng(2))
    assert ref.cloud_distance(s.boundary_samples(0.008), surf).max() > 0.004 / 2


@pytest.mark.parametrize("name", ["sphere", "torus", "dumbbell"])
def test_skeleton_is_the_shape(name):
    """The skeleton's union is the shape: the same distance outside, the same points inside; shapes
    without one return None."""
    s = shape(name)
    sk = s.skeleton()
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.3, 1.3, size=(3000, 3)) * s.bounds()[1]
    a = sdf(s, pts)
    b = np.asarray(jax.jit(lambda parts, p: parts.sdf(p))(sk, _p(pts)), np.float64)
    np.testing.assert_allclose(np.maximum(a, 0), np.maximum(b, 0), atol=F32)  # same distance outside
    clear = np.abs(a) > F32
    assert np.array_equal(a[clear] < 0, b[clear] < 0)                        # same inside
    assert (a < 0).sum() > 100
    assert all(SHAPES_3D[n].from_params(PARAMS[n]).skeleton() is None
               for n in PARAMS if n not in ("sphere", "torus", "dumbbell"))


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_circumradius_bounds_and_volume(name):
    s, pieces = shape(name), reference(name, PARAMS[name])
    rng = np.random.default_rng(4)
    surf = ref.union_surface(pieces, 100_000, rng)
    rad = np.linalg.norm(surf, axis=1).max()
    assert rad <= s.circumradius() + 1e-9 and rad >= s.circumradius() - 5e-4
    bb = s.bounds()
    np.testing.assert_allclose(bb[0], -bb[1], atol=1e-9)             # origin at the box's centre
    assert np.all(surf.min(0) >= bb[0] - 1e-9) and np.all(surf.max(0) <= bb[1] + 1e-9)
    assert np.all(surf.min(0) <= bb[0] + 5e-4) and np.all(surf.max(0) >= bb[1] - 5e-4)
    n = 400_000
    box = rng.uniform(bb[0], bb[1], size=(n, 3))
    frac = ref.union_inside(pieces, box).mean()
    mc = frac * np.prod(bb[1] - bb[0])
    sigma = math.sqrt(frac * (1 - frac) / n) * np.prod(bb[1] - bb[0])
    assert abs(s.volume() - mc) <= 4 * sigma + 1e-12, (s.volume(), mc, sigma)


def _quat_matrix(q):
    return np.asarray(sdf3d.quat_to_matrix(jnp.asarray(q, jnp.float32)), np.float64)


def _asymmetry(s, rot, pts):
    """``max |sdf(R p) − sdf(p)|`` over ``pts`` (m); ``inf`` where a value is not finite."""
    d = np.abs(sdf(s, pts @ rot.T) - sdf(s, pts))
    return float(np.max(np.where(np.isfinite(d), d, np.inf)))


def _invariant(s, rot, pts):
    return _asymmetry(s, rot, pts) <= 1e-6


def _assert_invariant(s, rot, pts):
    """``s`` is unchanged by ``rot``; on failure the message says by how much, and whether the same
    batch evaluated again gives the same answer (a deterministic defect or a flaky evaluation)."""
    err = _asymmetry(s, rot, pts)
    assert err <= 1e-6, (f"{s.name}: max |sdf(R p) - sdf(p)| = {err:.3g} m under R = {rot.round(6).tolist()}; "
                         f"evaluated again: {_asymmetry(s, rot, pts):.3g} m")


def _axis_rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    q = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
    return _quat_matrix(q)


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_symmetry_group(name):
    s = shape(name)
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1.2, 1.2, size=(2000, 3)) * s.bounds()[1]
    sym = s.symmetry()
    if sym == "all":
        for k in range(5):
            q = rng.normal(size=4)
            _assert_invariant(s, _quat_matrix(q / np.linalg.norm(q)), pts)
    elif sym[0] == "revolution":
        for ang in rng.uniform(0, 2 * np.pi, 5):
            _assert_invariant(s, _axis_rot([0, 0, 1], ang), pts)
        assert not _invariant(s, _axis_rot([1, 0, 0], 0.3), pts)         # z is the only axis
        half_turn = _axis_rot([1, 0, 0], np.pi)
        if sym[1]:
            _assert_invariant(s, half_turn, pts)
        else:
            assert not _invariant(s, half_turn, pts)
    else:
        for q in sym:
            _assert_invariant(s, _quat_matrix(q), pts)
        assert not _invariant(s, _axis_rot([0, 0, 1], np.pi / 2), pts)  # nothing more than the group
    expected = {"sphere": "all", "ellipsoid": 4, "cuboid": 4, "torus": True, "solid_cylinder": True,
                "hollow_cylinder": True, "dumbbell": True, "bulb": False, "cup": False}[name]
    if isinstance(expected, bool):
        assert sym == ("revolution", expected)
    elif isinstance(expected, int):
        assert len(sym) == expected
    else:
        assert sym == expected


@pytest.mark.parametrize("size,order,axis", [([0.04, 0.03, 0.02], 4, None), ([0.03, 0.03, 0.05], 8, 2),
                                             ([0.03, 0.05, 0.03], 8, 1), ([0.03, 0.03, 0.03], 24, None)])
def test_cuboid_group_orders(size, order, axis):
    s = SHAPES_3D["cuboid"].from_params({"size": size})
    sym = s.symmetry()
    assert len(sym) == order and np.allclose(sym[0], [1, 0, 0, 0])
    mats = [_quat_matrix(q) for q in sym]
    for a in mats:                                                # a group: closed under products
        for b in mats:
            assert any(np.allclose(a @ b, c, atol=1e-6) for c in mats)
    pts = np.random.default_rng(6).uniform(-0.04, 0.04, size=(1000, 3))
    for m in mats:
        _assert_invariant(s, m, pts)
    if axis is not None:                                          # the 4-fold axis is the odd side's
        e = np.eye(3)[axis]
        assert any(np.allclose(m, _axis_rot(e, np.pi / 2), atol=1e-6) for m in mats)


def test_ellipsoid_symmetry_cases():
    E = SHAPES_3D["ellipsoid"]
    assert E.from_params({"radii": [0.02, 0.02, 0.02]}).symmetry() == "all"
    assert E.from_params({"radii": [0.02, 0.02, 0.03]}).symmetry() == ("revolution", True)
    s = E.from_params({"radii": [0.02, 0.03, 0.02]})
    sym = s.symmetry()
    assert len(sym) == 8 and sym == box_symmetry([0.02, 0.03, 0.02])
    pts = np.random.default_rng(7).uniform(-0.04, 0.04, size=(1000, 3))
    assert all(_invariant(s, _quat_matrix(q), pts) for q in sym)


@pytest.mark.parametrize("name,params,key", [
    ("torus", {"major_radius": 0.02, "minor_radius": 0.02}, "minor_radius"),
    ("hollow_cylinder", {"outer_radius": 0.02, "inner_radius": 0.03, "height": 0.1}, "inner_radius"),
    ("dumbbell", {"ball_radius": 0.01, "bar_radius": 0.01, "bar_length": 0.05}, "bar_radius"),
    ("dumbbell", {"ball_radius": 0.01, "bar_radius": 0.005, "bar_length": 0.02}, "bar_length"),
    ("bulb", {"ball_radius": 0.01, "neck_radius": 0.012, "neck_length": 0.01}, "neck_radius"),
    ("cup", {"outer_radius": 0.02, "wall_thickness": 0.02, "height": 0.05, "bottom_thickness": 0.01},
     "wall_thickness"),
    ("cup", {"outer_radius": 0.02, "wall_thickness": 0.002, "height": 0.05, "bottom_thickness": 0.05},
     "bottom_thickness"),
    ("cuboid", {"size": [0.01, 0.02]}, "size"),
    ("cuboid", {"size": [0.01, -0.02, 0.01]}, "size"),
    ("ellipsoid", {"radii": "big"}, "radii"),
    ("sphere", {"radius": 0.0}, "radius"),
    ("sphere", {}, "radius"),
    ("sphere", {"radius": 0.01, "colour": 1}, "colour"),
])
def test_param_errors_name_the_key(name, params, key):
    with pytest.raises(ParamError) as err:
        SHAPES_3D[name].from_params(params, prefix="object.params.")
    assert err.value.key == "object.params." + key


# --- MuJoCo decompositions -------------------------------------------------------------------------

def _geom_pieces(geoms):
    out = []
    for g in geoms:
        t = g["type"]
        assert t in ("sphere", "capsule", "box", "mesh"), t      # what MJX collides with boxes
        if t == "sphere":
            out.append(ref.sphere(np.asarray(g["pos"]), g["size"][0]))
        elif t == "capsule":
            f = np.asarray(g["fromto"])
            out += ref.capsule(f[:3], f[3:], g["size"][0])
        elif t == "box":
            out.append(ref.box(np.asarray(g["pos"]), np.asarray(g["size"]), _quat_matrix(g["quat"])))
        else:
            out.append(_hull_piece(np.asarray(g["vertices"], float)))
    return out


def _hull_piece(v):
    hull = ConvexHull(v)
    tri = v[hull.simplices]                                          # [T, 3, 3]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    eq = np.unique(np.round(hull.equations, 12), axis=0)          # coplanar triangles: one plane
    lo, hi = v.min(0) - 1e-9, v.max(0) + 1e-9

    def inside(p):
        res = np.all((p >= lo) & (p <= hi), axis=1)
        idx = np.nonzero(res)[0]
        res[idx] = np.all(p[idx] @ eq[:, :3].T + eq[:, 3] <= 1e-12, axis=1)
        return res

    def sample(rng, n):
        k = rng.choice(len(tri), size=n, p=areas / areas.sum())
        u, w = rng.uniform(size=(2, n))
        flip = u + w > 1
        u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
        t = tri[k]
        return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + w[:, None] * (t[:, 2] - t[:, 0])

    return ref.Piece(sample, inside, areas.sum())


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_decomposition_deviation(name):
    """Measured both ways against the stated bound: the decomposition's surface against the shape's
    SDF, the shape's surface against a dense cloud on the decomposition's surface."""
    s = shape(name)
    tol = 1.5e-3
    dec = s.decomposition(tol)
    assert dec.deviation <= tol and dec.geoms == tuple(s.mujoco_primitives(tol))
    rng = np.random.default_rng(8)
    pieces = _geom_pieces(dec.geoms)
    surf = ref.union_surface(pieces, 300_000, rng)
    v = np.abs(sdf(s, surf))
    assert v.max() <= dec.deviation + F32, f"decomposition surface {v.max():.2e} m off, " \
                                           f"stated {dec.deviation:.2e}"
    shape_surf = ref.union_surface(reference(name, PARAMS[name]), 20_000, rng)
    d = ref.cloud_distance(surf, shape_surf)
    assert d.max() <= dec.deviation + 4e-4, f"shape surface {d.max():.2e} m off, stated {dec.deviation:.2e}"
    if dec.deviation > 0 and name != "ellipsoid":
        assert v.max() >= 0.7 * dec.deviation, "the stated bound is attained (polygon sagitta)"
    if name == "ellipsoid":
        assert v.max() >= 0.05 * dec.deviation


def test_decomposition_tightens_with_tolerance():
    for name in ("torus", "hollow_cylinder", "solid_cylinder", "cup", "bulb", "ellipsoid"):
        s = shape(name)
        coarse, fine = s.decomposition(2e-3), s.decomposition(2e-4)
        assert fine.deviation <= 2e-4 < coarse.deviation or coarse.deviation <= 2e-4
        assert fine.deviation < coarse.deviation


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_jit_pytree_and_finite_gradients(name):
    """A shape is a pytree (passes through jit, same values); gradients are finite with norm <= 1,
    also on the axis and at the origin (safe norms)."""
    s = shape(name)
    rng = np.random.default_rng(9)
    pts = np.concatenate([rng.uniform(-1.2, 1.2, size=(300, 3)) * s.bounds()[1],
                          [[0, 0, 0], [0, 0, 0.01], [0, 0, -0.02], [0.01, 0, 0]]])
    f = jax.jit(lambda sh, p: sh.sdf(p))
    np.testing.assert_allclose(np.asarray(f(s, _p(pts))), np.asarray(s.sdf(_p(pts))), atol=1e-7)
    g = np.asarray(jax.jit(jax.vmap(jax.grad(lambda p: s.sdf(p))))(_p(pts)))
    assert np.all(np.isfinite(g)) and np.all(np.linalg.norm(g, axis=1) <= 1 + 1e-4)


def test_bad_spacing_raises():
    s = shape("cup")
    for bad in (0.0, -0.001, float("nan")):
        with pytest.raises(ValueError, match="spacing"):
            s.boundary_samples(bad)
    assert len(s.boundary_samples(np.float32(0.004))) > 0


@pytest.mark.parametrize("name", ["dumbbell", "bulb", "cup"])
def test_exact_inside_at_the_junctions(name):
    """Where the pieces of a union meet (a ball's cap hidden in the bar or neck, the cup's inner
    corner), ``min`` of the pieces' SDFs would understate the depth; the SDF is exact there too."""
    p = PARAMS[name]
    if name == "dumbbell":
        s_ = math.sqrt(p["ball_radius"] ** 2 - p["bar_radius"] ** 2)
        centre = [0.0, 0.0, p["bar_length"] / 2 - p["ball_radius"]]
        size = p["ball_radius"] - s_ + 0.003
    elif name == "bulb":
        centre = [0.0, 0.0, -p["neck_length"] / 2 + p["ball_radius"]]
        size = 0.006
    else:
        centre = [p["outer_radius"] - p["wall_thickness"], 0.0, -p["height"] / 2 + p["bottom_thickness"]]
        size = 0.004
    rng = np.random.default_rng(10)
    pts = np.asarray(centre) + rng.uniform(-size, size, size=(1500, 3))
    s, pieces = shape(name), reference(name, p)
    ref.compare_sdf(sdf(s, pts), pieces, pts, rng, cloud_n=150_000, cover=4e-4, f32=F32)


def test_decompositions_compile_in_mujoco():
    """Every decomposition is valid MJCF: meshes from their vertex lists, geoms of MuJoCo's types; the
    compiled geoms stay within the shape's circumradius."""
    mujoco = pytest.importorskip("mujoco")

    def fmt(v):
        return " ".join(f"{float(c):.9g}" for c in np.ravel(v))

    for name in sorted(PARAMS):
        s = shape(name)
        assets, geoms = [], []
        for i, g in enumerate(s.mujoco_primitives(1e-3)):
            if g["type"] == "mesh":
                assets.append(f'<mesh name="m{i}" vertex="{fmt(g["vertices"])}"/>')
                geoms.append(f'<geom type="mesh" mesh="m{i}"/>')
            elif g["type"] == "capsule":
                geoms.append(f'<geom type="capsule" fromto="{fmt(g["fromto"])}" size="{fmt(g["size"])}"/>')
            elif g["type"] == "box":
                geoms.append(f'<geom type="box" pos="{fmt(g["pos"])}" size="{fmt(g["size"])}" '
                             f'quat="{fmt(g["quat"])}"/>')
            else:
                geoms.append(f'<geom type="{g["type"]}" pos="{fmt(g["pos"])}" size="{fmt(g["size"])}"/>')
        xml = (f'<mujoco><asset>{"".join(assets)}</asset><worldbody><body><freejoint/>{"".join(geoms)}'
               '</body></worldbody></mujoco>')
        model = mujoco.MjModel.from_xml_string(xml)
        assert model.ngeom == len(geoms), name
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        assert np.all(np.linalg.norm(data.geom_xpos - data.xpos[1], axis=1) <= s.circumradius() + 1e-6), name
        if name in ("solid_cylinder", "hollow_cylinder", "cuboid", "sphere"):   # geoms do not overlap
            volume = model.body_mass[1] / 1000.0                  # MuJoCo's default density, kg/m³
            n = sum(g["type"] == "mesh" for g in s.mujoco_primitives(1e-3))
            if name == "solid_cylinder":
                n = len(s.mujoco_primitives(1e-3)[0]["vertices"]) // 2
            polygon = n * math.sin(2 * math.pi / n) / (2 * math.pi) if n else 1.0   # N-gon / circle area
            assert abs(volume - polygon * s.volume()) <= 1e-5 * s.volume(), (name, volume, s.volume())


def _random_params(name, rng):
    u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    if name == "sphere":
        return {"radius": u(0.005, 0.04)}
    if name == "cuboid":
        return {"size": [u(0.002, 0.06) for _ in range(3)]}
    if name == "ellipsoid":
        return {"radii": [u(0.005, 0.04) for _ in range(3)]}
    if name == "torus":
        big = u(0.01, 0.04)
        return {"major_radius": big, "minor_radius": big * u(0.05, 0.98)}
    if name == "solid_cylinder":
        return {"radius": u(0.003, 0.03), "height": u(0.002, 0.08)}
    if name == "hollow_cylinder":
        ro = u(0.005, 0.03)
        return {"outer_radius": ro, "inner_radius": ro * u(0.05, 0.97), "height": u(0.002, 0.08)}
    if name == "dumbbell":
        big = u(0.005, 0.02)
        return {"ball_radius": big, "bar_radius": big * u(0.05, 0.98), "bar_length": big * u(2.02, 6)}
    if name == "bulb":
        big = u(0.005, 0.03)
        return {"ball_radius": big, "neck_radius": big * u(0.05, 0.98), "neck_length": u(0.001, 0.04)}
    big, h = u(0.01, 0.04), u(0.01, 0.08)
    return {"outer_radius": big, "wall_thickness": big * u(0.03, 0.97), "height": h,
            "bottom_thickness": h * u(0.03, 0.97)}


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_random_parameters(name):
    """Random valid parameters, thin walls and near-limit ratios included: samples on the surface and
    covering it, skeleton (if any) equal to the SDF outside, decomposition within its bound."""
    rng = np.random.default_rng(zlib.crc32(name.encode()) + 1)
    for _ in range(3):
        p = _random_params(name, rng)
        s, pieces = SHAPES_3D[name].from_params(p), reference(name, p)
        spacing = 0.004
        samples = s.boundary_samples(spacing)
        assert np.max(np.abs(sdf(s, samples))) <= F32, p
        surf = ref.union_surface(pieces, 20_000, rng)
        assert ref.cloud_distance(samples, surf).max() <= spacing / 2 + 1e-12, p
        assert np.max(np.abs(sdf(s, surf))) <= 1e-5, p     # reference surface: SDF 0
        dec = s.decomposition(2e-3)
        dsurf = ref.union_surface(_geom_pieces(dec.geoms), 40_000, rng)
        assert np.max(np.abs(sdf(s, dsurf))) <= dec.deviation + F32, p
