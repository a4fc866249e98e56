"""Certified clearance bounds against a brute-force NumPy reference.

The reference is built from docs/contracts.md alone (not from the package's geometry): every object is a
dense set of boundary and interior points in its own frame, every hand part an exact box / disc SDF
written here in NumPy. For random placements near the hand:

- brute force finds overlap        ⇒ ``lower <= 0`` (never certified free);
- brute force finds separation     ⇒ ``upper >= 0`` (never certified blocked);
- both apart                       ⇒ nominal clearance ≈ brute-force distance (within h/2).

Cell certificates: cells certified free contain only brute-force-free configurations, cells
certified blocked only overlapping ones. Also: SDF primitives against NumPy, the ellipse bound's
contract, the shapes' outlines, boundary samples and circumradii against docs/contracts.md.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from matplotlib.path import Path

from cagejax import GridSpec, Scene
from cagejax.caging import prepare, to_world
from cagejax.cspace import clearance
from cagejax.geometry import sdf
from cagejax.hands import HANDS
from cagejax.shapes import SHAPES

N_CONFIGS = 256          # one jitted chunk of the clearance kernel
F32 = 1e-7               # slack for float32 SDF primitives against NumPy (m); certificates use the engine's
                         # own rounding allowance (geom.rounding), nothing looser


# --- independent geometry (docs/contracts.md) -------------------------------------------------------------

def np_box_sdf(p, lo, hi):
    """Exact SDF of the axis-aligned box [lo, hi] at points p[..., 2]."""
    c, h = (np.asarray(lo) + hi) / 2, (np.asarray(hi) - lo) / 2
    q = np.abs(p - c) - h
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(np.max(q, -1), 0)


def np_disc_sdf(p, centre, r):
    return np.linalg.norm(p - np.asarray(centre), axis=-1) - r


def gripper_parts(width, finger_length=0.06, finger_thickness=0.01, palm_thickness=0.01, tip_length=0.008,
                  tip_thickness=0.006, pad_thickness=0.005, palm_pad_thickness=0.0):
    """(rigid, rigid + soft) as lists of ('box', lo, hi) / ('disc', c, r), hand frame."""
    w2, L, ft = width / 2, finger_length, finger_thickness
    rigid = [("box", (-w2 - ft, -palm_thickness), (w2 + ft, 0.0)),
             ("box", (w2, 0.0), (w2 + ft, L)), ("box", (-w2 - ft, 0.0), (-w2, L))]
    if tip_length > 0:
        rigid += [("box", (w2 - tip_length, L - tip_thickness), (w2, L)),
                  ("box", (-w2, L - tip_thickness), (-w2 + tip_length, L))]
    soft = []
    if pad_thickness > 0:
        soft += [("box", (w2 - pad_thickness, 0.0), (w2, L - tip_thickness)),
                 ("box", (-w2, 0.0), (-w2 + pad_thickness, L - tip_thickness))]
    if palm_pad_thickness > 0:
        soft += [("box", (-w2, 0.0), (w2, palm_pad_thickness))]
    return rigid, rigid + soft


def robots_parts(count, robot_radius, soft_thickness, spread, phase=math.pi / 2):
    phi = phase + 2 * math.pi * np.arange(count) / count
    centres = spread * np.stack([np.cos(phi), np.sin(phi)], 1)
    rigid = [("disc", c, robot_radius) for c in centres]
    soft = [("disc", c, robot_radius + soft_thickness) for c in centres] if soft_thickness > 0 else []
    return rigid, rigid + soft


def hand_sdf(parts, p_world, hand_pose):
    """Exact SDF of the union of ``parts`` (hand frame) placed at ``hand_pose``, at world points."""
    x, y, phi = hand_pose
    c, s = math.cos(phi), math.sin(phi)
    d = p_world - np.array([x, y])
    p = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)
    out = np.full(p.shape[:-1], np.inf)
    for kind, a, b in parts:
        out = np.minimum(out, np_box_sdf(p, a, b) if kind == "box" else np_disc_sdf(p, a, b))
    return out


def _segments(vertices, spacing):
    v = np.asarray(vertices, float)
    pts = []
    for a, b in zip(v, np.roll(v, -1, 0)):
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.arange(n)[:, None] / n
        pts.append(a + t * (b - a))
    return np.concatenate(pts)


def _grid_points(lo, hi, spacing):
    xs = np.arange(lo[0] + spacing / 2, hi[0], spacing)
    ys = np.arange(lo[1] + spacing / 2, hi[1], spacing)
    return np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)


def _bar_boxes(kind, s, t):
    a, b = s / 2, t / 2
    left, right = ((-a, -a), (-a + t, a)), ((a - t, -a), (a, a))
    bottom = ((-a, -a), (a, -a + t))
    return {"cross": [((-a, -b), (a, b)), ((-b, -a), (b, a))],
            "H": [left, right, ((-a, -b), (a, b))],
            "T": [((-a, a - t), (a, a)), ((-b, -a), (b, a))],
            "L": [left, bottom],
            "U": [left, right, bottom]}[kind]


class RefShape:
    """Dense boundary and interior points of a shape from docs/contracts.md, object frame, plus membership."""

    def __init__(self, name, params):
        self.name, self.params = name, params
        if name == "disc":
            R = params["radius"]
            self.size = 2 * R
            self.contains = lambda p: np.linalg.norm(p, axis=-1) <= R
            self._boundary = lambda h: _ellipse_points(R, R, h)
            self.box = ((-R, -R), (R, R))
        elif name == "ellipse":
            a, b = params["a"], params["b"]
            self.size = 2 * max(a, b)
            self.contains = lambda p: (p[..., 0] / a) ** 2 + (p[..., 1] / b) ** 2 <= 1
            self._boundary = lambda h: _ellipse_points(a, b, h)
            self.box = ((-a, -b), (a, b))
        elif name in ("triangle", "polygon"):
            if name == "triangle":
                r = params["side"] / math.sqrt(3)
                ang = math.pi / 2 + 2 * math.pi * np.arange(3) / 3
                v = r * np.stack([np.cos(ang), np.sin(ang)], 1)
            else:
                v = np.asarray(params["vertices"], float)
            self.vertices = v
            path = Path(v)
            self.contains = lambda p: path.contains_points(p.reshape(-1, 2), radius=0.0).reshape(p.shape[:-1])
            self._boundary = lambda h: _segments(v, h)
            self.size = float(np.max(np.ptp(v, 0)))
            self.box = (v.min(0), v.max(0))
        else:
            boxes = _bar_boxes(name, params["size"], params["thickness"])
            self.boxes = boxes
            self.size = params["size"]
            self.contains = lambda p: np.any([np_box_sdf(p, lo, hi) <= 0 for lo, hi in boxes], 0)

            def boundary(h):
                pts = np.concatenate([_segments([lo, (hi[0], lo[1]), hi, (lo[0], hi[1])], h) for lo, hi in boxes])
                inner = np.any([np_box_sdf(pts, lo, hi) < -1e-12 for lo, hi in boxes], 0)
                return pts[~inner]

            self._boundary = boundary
            a = params["size"] / 2
            self.box = ((-a, -a), (a, a))
        self.boundary_spacing = self.size / 800
        self.boundary = self._boundary(self.boundary_spacing)
        g = self.interior_spacing = self.size / 100
        pts = _grid_points(self.box[0], self.box[1], g)
        self.interior = pts[self.contains(pts)]
        self.points = np.concatenate([self.boundary, self.interior])

    def shape(self):
        return SHAPES[self.name].from_params(self.params)


def _ellipse_points(a, b, spacing):
    n = int(math.ceil(2 * math.pi * max(a, b) / spacing))
    t = 2 * math.pi * np.arange(n) / n
    return np.stack([a * np.cos(t), b * np.sin(t)], 1)


def place(points, q):
    c, s = math.cos(q[2]), math.sin(q[2])
    return np.stack([c * points[:, 0] - s * points[:, 1] + q[0], s * points[:, 0] + c * points[:, 1] + q[1]], 1)


def brute_force(ref: RefShape, parts, hand_pose, q):
    """(min hand SDF over all object points, min over boundary points) for the object at hand-frame
    ``q`` (the engine's frame), the hand placed at ``hand_pose``: the object is placed in the world by
    the same rigid motion (float64), so the world SDF is that of the hand frame."""
    nb = len(ref.boundary)
    d = hand_sdf(parts, place(ref.points, to_world(hand_pose, q)), hand_pose)
    return float(d.min()), float(d[:nb].min())


# --- scenes --------------------------------------------------------------------------------------

GRIPPER = dict(width=0.05)
ROBOTS = dict(count=3, robot_radius=0.1, soft_thickness=0.02, spread=0.19)
ROBOT_POSE = (0.05, -0.02, 0.4)

# a simple, non-convex hexagon, its bounding box centred on the origin
CONCAVE = [[-0.015, -0.013], [0.015, -0.011], [0.005, 0.0], [0.015, 0.013], [-0.01, 0.012], [-0.004, 0.001]]


def shape_params(name, scale):
    return {
        "disc": {"radius": 0.015 * scale},
        "ellipse": {"a": 0.02 * scale, "b": 0.011 * scale},
        "triangle": {"side": 0.03 * scale},
        "polygon": {"vertices": (np.asarray(CONCAVE) * scale).tolist()},
        "cross": {"size": 0.03 * scale, "thickness": 0.009 * scale},
        "U": {"size": 0.03 * scale, "thickness": 0.008 * scale},
    }[name]


SHAPE_NAMES = ["disc", "ellipse", "triangle", "polygon", "cross", "U"]


def make_case(shape_name, hand_name):
    if hand_name == "parallel_gripper":
        scale, hand_pose = 1.0, (0.0, 0.0, 0.0)
        rigid, allp = gripper_parts(**GRIPPER)
        hand = HANDS["parallel_gripper"].from_params(GRIPPER)
        box = np.array([[-0.05, -0.03], [0.05, 0.08]])
        spacing = 0.001
    else:
        scale, hand_pose = 3.0, ROBOT_POSE
        rigid, allp = robots_parts(**ROBOTS)
        hand = HANDS["disc_robots"].from_params(ROBOTS)
        box = np.array([[-0.35, -0.35], [0.35, 0.35]])      # hand frame
        spacing = 0.003
    ref = RefShape(shape_name, shape_params(shape_name, scale))
    scene = Scene(shape=ref.shape(), pose=(0.0, 0.0, 0.0), hand=hand, hand_pose=hand_pose,
                  grid=GridSpec((64, 64, 32), coarse_levels=1, sample_spacing=spacing))
    return ref, scene, rigid, allp, box


def random_configs(rng, box, n):
    xy = rng.uniform(box[0], box[1], size=(n, 2))
    th = rng.uniform(-math.pi, math.pi, size=(n, 1))
    return np.concatenate([xy, th], 1)


CASES = [(s, h) for h in ("parallel_gripper", "disc_robots") for s in SHAPE_NAMES]


# --- point bounds -----------------------------------------------------------------------------------

@pytest.mark.parametrize("shape_name, hand_name", CASES)
def test_point_bounds_against_brute_force(shape_name, hand_name):
    ref, scene, rigid, allp, box = make_case(shape_name, hand_name)
    geom = prepare(scene).geom
    rng = np.random.default_rng(CASES.index((shape_name, hand_name)))
    q = random_configs(rng, box, N_CONFIGS)
    raw = clearance.evaluate(geom, q)
    assert raw.shape == (6, N_CONFIGS)
    b = clearance.bounds(geom, raw, q, np.zeros(3), 0.0)
    assert b.shape == (6, N_CONFIGS)
    h = geom.spacing
    eps = geom.rounding                      # the engine's float32 allowance: the only slack a bound gets
    tol_sep = ref.boundary_spacing + eps
    counts = dict(overlap=0, apart=0)
    for row, parts in ((0, rigid), (3, allp)):
        lower, nominal, upper = b[row], b[row + 1], b[row + 2]
        # lower and upper bound the clearance only where it decides a sign (lower has a floor of -ρ
        # from the bounding-box term): they never claim free and blocked at once
        assert not np.any((lower > 0) & (upper < 0))
        for i in range(N_CONFIGS):
            d_all, d_bnd = brute_force(ref, parts, scene.hand_pose, q[i])
            if d_all < -1e-9:
                counts["overlap"] += 1
                assert lower[i] <= 0, (row, q[i], d_all, lower[i])
            elif d_bnd > tol_sep:
                counts["apart"] += 1
                assert upper[i] >= 0, (row, q[i], d_bnd, upper[i])
                # nominal ≈ the distance: min over samples of an exact hand SDF overestimates by < h/2;
                # the ellipse's SDF is only a bound (its `out` term may be smaller)
                assert nominal[i] <= d_bnd + h / 2 + eps, (row, q[i], d_bnd, nominal[i])
                if shape_name != "ellipse":
                    assert nominal[i] >= d_bnd - ref.boundary_spacing - eps, (row, q[i], d_bnd, nominal[i])
    # the random placements exercise both sides
    assert counts["overlap"] >= 20 and counts["apart"] >= 20, counts


@pytest.mark.parametrize("shape_name, hand_name", CASES)
def test_cell_certificates_against_brute_force(shape_name, hand_name):
    ref, scene, rigid, allp, box = make_case(shape_name, hand_name)
    prep = prepare(scene)
    geom, grid = prep.geom, prep.target.coarsened(1)
    rng = np.random.default_rng(100 + CASES.index((shape_name, hand_name)))
    # random cells whose centres lie near the hand
    pts = random_configs(rng, box, N_CONFIGS)[:, :grid.ndim]
    idx = np.floor((grid.wrap(pts) - np.asarray(grid.lower)) / grid.cell_size).astype(int)
    idx = np.clip(idx, 0, np.asarray(grid.shape) - 1)
    centres = grid.centres(idx)
    cfg = centres if grid.ndim == 3 else np.concatenate([centres, np.zeros((len(centres), 1))], 1)
    raw = clearance.evaluate(geom, cfg)
    hw = grid.half_widths()
    delta = grid.motion_bound(geom.radius)
    b = clearance.bounds(geom, raw, centres, hw, delta)
    hw3 = hw if grid.ndim == 3 else np.concatenate([hw, [math.pi]])   # a disc: any orientation
    eps = geom.rounding                      # the engine's float32 allowance: the only slack a certificate gets
    checked = dict(free=0, blocked=0)
    for row, parts in ((0, rigid), (3, allp)):
        lower, upper = b[row], b[row + 2]
        assert not np.any((lower > 0) & (upper < 0))
        for kind, cells in (("free", np.nonzero(lower > 0)[0][:12]), ("blocked", np.nonzero(upper < 0)[0][:12])):
            for i in cells:
                inside = cfg[i] + rng.uniform(-1, 1, size=(4, 3)) * hw3
                corners = cfg[i] + np.array([[1, 1, 1], [-1, -1, -1], [1, -1, 1], [-1, 1, -1]]) * hw3
                for qq in np.concatenate([inside, corners]):
                    d_all, d_bnd = brute_force(ref, parts, scene.hand_pose, qq)
                    if kind == "free":
                        assert d_all > -eps, (row, cfg[i], qq, d_all, lower[i])
                    else:
                        # an object boundary point lies at least -upper deep inside a part, or a
                        # part's reference point as deep inside the object
                        assert d_all <= ref.boundary_spacing / 2 + eps, (row, cfg[i], qq, d_all, upper[i])
                        if upper[i] < -(ref.boundary_spacing + 2 * ref.interior_spacing):
                            assert d_all < 0, (row, cfg[i], qq, d_all, upper[i])
                checked[kind] += 1
    assert checked["free"] >= 5 and checked["blocked"] >= 5, checked


def test_hand_parts_match_design():
    """The package's parts (rigid, rigid ∪ soft) have the SDF of the docs/contracts.md geometry outside."""
    rng = np.random.default_rng(7)
    for hand_name, params, (rigid, allp) in (
            ("parallel_gripper", dict(width=0.05, palm_pad_thickness=0.004), gripper_parts(0.05, palm_pad_thickness=0.004)),
            ("disc_robots", ROBOTS, robots_parts(**ROBOTS))):
        hand = HANDS[hand_name].from_params(params)
        scale = 0.1 if hand_name == "parallel_gripper" else 0.5
        p = rng.uniform(-scale, scale, size=(4000, 2))
        for parts_pkg, parts_ref in ((hand.rigid_parts(), rigid),
                                     (None, allp)):
            if parts_pkg is None:
                v = np.minimum(np.asarray(hand.rigid_parts().sdf(jnp.asarray(p, jnp.float32))),
                               np.asarray(hand.soft_parts().sdf(jnp.asarray(p, jnp.float32))))
            else:
                v = np.asarray(parts_pkg.sdf(jnp.asarray(p, jnp.float32)))
            ref = hand_sdf(parts_ref, p, (0.0, 0.0, 0.0))
            sure = np.abs(ref) > 1e-5
            assert np.all(np.sign(v[sure]) == np.sign(ref[sure]))
            out = ref > 0
            np.testing.assert_allclose(v[out], ref[out], atol=F32)


# --- SDF primitives ----------------------------------------------------------------------------------

def _np_polygon_sdf(p, v):
    d = np.full(len(p), np.inf)
    for a, b in zip(v, np.roll(v, -1, 0)):
        e = b - a
        t = np.clip(((p - a) @ e) / (e @ e), 0, 1)
        d = np.minimum(d, np.linalg.norm(p - (a + t[:, None] * e), axis=1))
    inside = Path(v).contains_points(p)
    return np.where(inside, -d, d)


def test_sdf_box_exact():
    rng = np.random.default_rng(0)
    for _ in range(5):
        half = rng.uniform(0.002, 0.05, size=2)
        p = rng.uniform(-0.1, 0.1, size=(2000, 2))
        got = np.asarray(sdf.box(jnp.asarray(p, jnp.float32), jnp.asarray(half, jnp.float32)))
        np.testing.assert_allclose(got, np_box_sdf(p, -half, half), atol=F32)


def test_sdf_disc_exact():
    rng = np.random.default_rng(1)
    p = rng.uniform(-0.1, 0.1, size=(2000, 2))
    for r in (0.001, 0.02, 0.07):
        got = np.asarray(sdf.disc(jnp.asarray(p, jnp.float32), jnp.float32(r)))
        np.testing.assert_allclose(got, np_disc_sdf(p, (0, 0), r), atol=F32)


def _star_polygon(rng, n):
    ang = np.sort(rng.uniform(0, 2 * math.pi, n))
    rad = rng.uniform(0.01, 0.04, n)
    return np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)


@pytest.mark.parametrize("n", [3, 5, 9, 16])
def test_sdf_polygon_exact(n):
    rng = np.random.default_rng(n)
    v = _star_polygon(rng, n)
    p = rng.uniform(-0.05, 0.05, size=(3000, 2))
    for verts in (v, v[::-1]):                       # either orientation
        got = np.asarray(sdf.polygon(jnp.asarray(p, jnp.float32), jnp.asarray(verts, jnp.float32)))
        ref = _np_polygon_sdf(p, verts)
        sure = np.abs(ref) > 1e-6
        np.testing.assert_allclose(got[sure], ref[sure], atol=F32)
        assert np.all(np.abs(got[~sure]) < 1e-5)


def _ellipse_distance(p, a, b, n=16000):
    """Unsigned distance to the ellipse boundary by dense sampling (never an underestimate; over by
    at most half the sample spacing, ~5e-6 m, and by ~1e-8 m away from the curve)."""
    bnd = _ellipse_points(a, b, 2 * math.pi * max(a, b) / n)
    out = np.empty(len(p))
    for s in range(0, len(p), 256):
        out[s:s + 256] = np.min(np.linalg.norm(p[s:s + 256, None] - bnd[None], axis=-1), 1)
    return out


@pytest.mark.parametrize("a, b", [(0.03, 0.01), (0.012, 0.025), (0.02, 0.02)])
def test_ellipse_bound_contract(a, b):
    rng = np.random.default_rng(int(a * 1e4 + b * 1e6))
    p = rng.uniform(-0.06, 0.06, size=(800, 2))
    p = np.concatenate([p, _ellipse_points(a, b, 0.003) * rng.uniform(0.8, 1.2, size=(1, 1))])
    got = np.asarray(sdf.ellipse_bound(jnp.asarray(p, jnp.float32), jnp.float32(a), jnp.float32(b)), float)
    level = (p[:, 0] / a) ** 2 + (p[:, 1] / b) ** 2 - 1
    exact = np.abs(np.linalg.norm(p, axis=1) - a) if a == b else _ellipse_distance(p, a, b)
    sure = np.abs(level) > 1e-4
    assert np.all(np.sign(got[sure]) == np.sign(level[sure]))           # right sign
    assert np.all(np.abs(got) <= exact + F32)                             # never overstates the distance
    if a == b:
        np.testing.assert_allclose(np.abs(got), exact, atol=F32)          # exact for a circle
    # 1-Lipschitz on random pairs (including close pairs)
    q = p + rng.normal(size=p.shape) * rng.choice([1e-4, 1e-3, 0.02], size=(len(p), 1))
    gq = np.asarray(sdf.ellipse_bound(jnp.asarray(q, jnp.float32), jnp.float32(a), jnp.float32(b)), float)
    assert np.all(np.abs(got - gq) <= np.linalg.norm(p - q, axis=1) * (1 + 1e-4) + F32)


@pytest.mark.parametrize("name", ["cross", "H", "T", "L", "U"])
def test_bar_outlines_match_design(name):
    """The bar shapes' SDF has the sign of union of bars of docs/contracts.md and, outside, its exact value."""
    params = {"size": 0.03, "thickness": 0.008}
    shape = SHAPES[name].from_params(params)
    boxes = _bar_boxes(name, 0.03, 0.008)
    rng = np.random.default_rng(3)
    p = rng.uniform(-0.025, 0.025, size=(4000, 2))
    ref = np.min([np_box_sdf(p, lo, hi) for lo, hi in boxes], 0)
    got = np.asarray(shape.sdf(jnp.asarray(p, jnp.float32)))
    sure = np.abs(ref) > 1e-6
    assert np.all(np.sign(got[sure]) == np.sign(ref[sure]))
    out = ref > 1e-6
    np.testing.assert_allclose(got[out], ref[out], atol=F32)
    # inside: exact or a bound, i.e. between minus the distance to the union's boundary and 0
    inside = ref < -1e-6
    bnd = RefShape(name, params).boundary
    depth = np.min(np.linalg.norm(p[inside][:, None] - bnd[None], axis=-1), 1)   # >= true depth
    assert np.all(got[inside] >= -depth - F32) and np.all(got[inside] <= F32)


@pytest.mark.parametrize("name", SHAPE_NAMES + ["H", "T", "L"])
def test_boundary_samples_and_circumradius(name):
    """Every boundary point lies within spacing/2 of a sample; no point lies beyond the circumradius;
    samples lie on the boundary."""
    params = shape_params(name, 1.0) if name in SHAPE_NAMES else {"size": 0.03, "thickness": 0.008}
    ref = RefShape(name, params)
    shape = ref.shape()
    for spacing in (0.004, 0.0013):
        s = np.asarray(shape.boundary_samples(spacing), float)
        d = np.empty(len(ref.boundary))
        for k in range(0, len(ref.boundary), 512):
            d[k:k + 512] = np.min(np.linalg.norm(ref.boundary[k:k + 512, None] - s[None], axis=-1), 1)
        assert d.max() <= spacing / 2 + 1e-7, (spacing, d.max())
        on = np.asarray(shape.sdf(jnp.asarray(s, jnp.float32)))
        assert np.all(np.abs(on) < 1e-6)
    rho = shape.circumradius()
    assert np.max(np.linalg.norm(ref.points, axis=1)) <= rho + 1e-7
    assert np.max(np.linalg.norm(ref.boundary, axis=1)) >= rho - ref.boundary_spacing


def test_mirror_pairs_give_the_clearance_of_every_part():
    """The sample kernel evaluates a mirror pair once at (|x|, y): the gripper's fingers, tips and
    pads pair up (the palm does not), and the raw terms equal those of every part evaluated plainly."""
    import dataclasses
    import jax
    scene = Scene(shape=SHAPES["cross"].from_params({"size": 0.04, "thickness": 0.012}), pose=(0.0, 0.027, 0.3),
                  hand=HANDS["parallel_gripper"].from_params({"width": 0.044, "palm_pad_thickness": 0.003}),
                  grid=GridSpec(resolution=(32, 32, 16)), hand_pose=(0.01, -0.02, 0.4))
    geom = prepare(scene).geom
    (rigid_plain, rigid_mirrored), (soft_plain, soft_mirrored) = geom.sampled[0]
    assert (rigid_plain.count, rigid_mirrored.count) == (1, 2)      # palm; fingers, tips
    assert (soft_plain.count, soft_mirrored.count) == (1, 1)        # palm pad; finger pads
    none = jax.tree.map(lambda a: a[:0], geom.rigid[0])
    plain = dataclasses.replace(geom, sampled=(((geom.rigid[0], none), (geom.soft[0], none)),))
    q = random_configs(np.random.default_rng(7), np.array([[-0.05, -0.05], [0.06, 0.08]]), N_CONFIGS)
    # equal up to float32 rounding of the two compiled kernels (far inside the certificates' EPS)
    assert np.allclose(clearance.evaluate(geom, q), clearance.evaluate(plain, q), rtol=0, atol=1e-8)
    lopsided = HANDS["parallel_gripper"].from_params({"width": 0.044}).rigid_parts()
    lopsided = dataclasses.replace(lopsided, boxes=lopsided.boxes.at[3, 0].add(1e-4))   # right tip moved
    assert clearance.mirror_pairs(lopsided)[1].count == 1                                # fingers only


# --- float32 rounding against the engine's allowance ---------------------------------------------

def _as_float64(tree):
    return jax.tree.map(lambda a: np.asarray(a, np.float64) if np.issubdtype(np.asarray(a).dtype, np.floating)
                        else np.asarray(a), tree)


@pytest.mark.parametrize("shape_name, hand_name", [("cross", "parallel_gripper"), ("polygon", "parallel_gripper"),
                                                   ("ellipse", "disc_robots"), ("U", "disc_robots")])
def test_float32_kernel_within_the_rounding_allowance(shape_name, hand_name):
    """The raw terms of the float32 kernel at cell centres all over the grid, against the same
    kernel traced in float64 on the same (float32-valued) parts, samples and shape and the exact
    (float64) centres: every difference is within the engine's rounding allowance, which is what each
    certified bound adds for it (``clearance.rounding_allowance``). Cell centres rounded to float32
    in a world frame only 100 m away err by ~4e-6 m, 20x the allowance: this test fails on that."""
    _, scene, _, _, _ = make_case(shape_name, hand_name)
    prep = prepare(scene)
    geom, grid = prep.geom, prep.target
    rng = np.random.default_rng(11)
    idx = rng.integers(0, np.asarray(grid.shape), size=(4 * N_CONFIGS, grid.ndim))
    centres = grid.centres(idx)
    got = clearance.evaluate(geom, centres)
    args = (geom.shape, geom.rigid[0], geom.soft[0], geom.sampled[0], geom.samples)
    with jax.enable_x64(True):
        ref = np.asarray(clearance.raw_clearance(*_as_float64(args), np.asarray(centres, np.float64)))
    assert ref.dtype == np.float64
    finite = np.isfinite(ref) & (np.abs(ref) < 1e3)          # inactive parts' stand-ins excluded
    err = np.abs(got.astype(np.float64) - ref)[finite]
    assert finite.sum() > N_CONFIGS
    assert err.max() <= geom.rounding, (err.max(), geom.rounding)
