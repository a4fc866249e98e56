"""Every shipped 2D config checks to its documented verdict, and every registered shape and hand
family is exercised (jit, finite values, consistent geometry)."""

import glob
import os

import jax.numpy as jnp
import numpy as np
import pytest
import yaml

import cagejax
from cagejax.config import load_scene
from cagejax.hands import HANDS
from cagejax.shapes import SHAPES

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = sorted(p for p in glob.glob(os.path.join(ROOT, "configs", "*.yaml"))
                 if yaml.safe_load(open(p))["object"]["shape"] in SHAPES)     # 2D; 3D: test_configs3d.py
PAPER_2D = ["fig2_triangle_disc_robots", "fig3a_ellipse_disc_robots", "fig3b_rectangle_disc_robots",
            "fig4_cross_parallel_gripper", "fig5a_triangle_parallel_gripper", "fig5b_rectangle_parallel_gripper",
            "fig5c_H_parallel_gripper", "fig5d_L_parallel_gripper", "fig5e_T_parallel_gripper",
            "fig5f_U_parallel_gripper"]


def test_every_paper_scenario_has_a_config():
    names = {os.path.splitext(os.path.basename(p))[0] for p in CONFIGS}
    assert set(PAPER_2D) <= names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: os.path.basename(p))
def test_config_checks_to_documented_verdict(path):
    scene = load_scene(path)
    assert scene.expect is not None, "every shipped config documents its verdict (expect:)"
    res = cagejax.check(scene, keep_fields=False)
    assert res.verdict == scene.expect
    if res.verdict == "grasp":
        assert res.grasp is True and res.caged is True and res.soft_deformation is True
        assert res.interference is False
        assert res.escape_clearance < 0
        assert res.deformation_depth > 0
        assert res.capture_measure > 0


SHAPE_PARAMS = {
    "disc": {"radius": 0.02}, "ellipse": {"a": 0.03, "b": 0.02}, "rectangle": {"width": 0.04, "height": 0.02},
    "triangle": {"side": 0.04}, "polygon": {"vertices": [[0, 0], [0.03, 0], [0.03, 0.02], [0.01, 0.01], [0, 0.02]]},
    "cross": {"size": 0.04, "thickness": 0.01}, "H": {"size": 0.04, "thickness": 0.01},
    "L": {"size": 0.04, "thickness": 0.01}, "T": {"size": 0.04, "thickness": 0.01},
    "U": {"size": 0.04, "thickness": 0.01},
}


def test_every_registered_shape_is_covered():
    assert set(SHAPE_PARAMS) == set(SHAPES)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_shape_contract(name):
    shape = SHAPES[name].from_params(SHAPE_PARAMS[name])
    spacing = 0.001
    pts = shape.boundary_samples(spacing)
    assert pts.ndim == 2 and pts.shape[1] == 2 and len(pts) >= 8
    # samples lie on the boundary: the SDF vanishes there
    assert np.max(np.abs(np.asarray(shape.sdf(jnp.asarray(pts, jnp.float32))))) < 1e-6
    # consecutive outline samples are at most `spacing` apart (so every boundary point is within spacing/2)
    gaps = np.linalg.norm(np.diff(np.concatenate([pts, pts[:1]]), axis=0), axis=1)
    assert np.max(gaps) <= spacing * (1 + 1e-6)
    # the circumradius bounds every sample and is attained
    r = np.linalg.norm(pts, axis=1)
    assert np.max(r) <= shape.circumradius() + 1e-9
    assert np.max(r) >= shape.circumradius() - spacing
    # symmetry: rotating the boundary samples by 2π/k keeps them on the boundary
    k = shape.symmetry()
    if k != 1:
        a = 2 * np.pi / (k if k else 7.3)
        rot = pts @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        assert np.max(np.abs(np.asarray(shape.sdf(jnp.asarray(rot, jnp.float32))))) < 1e-6
    # the centre of the bounding box is inside every shape but the L, the U and this polygon
    if name not in ("L", "U", "polygon"):
        assert float(shape.sdf(jnp.zeros((1, 2)))[0]) < 0


PRIMITIVES = {"rigid": [{"box": {"center": [0.0, -0.005], "half_size": [0.03, 0.005]}},
                        {"disc": {"center": [0.025, 0.02], "radius": 0.005}}],
              "soft": [{"capsule": {"from": [-0.02, 0.0], "to": [-0.02, 0.03], "radius": 0.004}}]}
NAMED = [n for n in sorted(HANDS) if n != "primitives"]   # families of named scalar parameters


@pytest.mark.parametrize("name", sorted(HANDS))
def test_hand_contract(name):
    params = {"disc_robots": {"spread": 0.3}, "parallel_gripper": {"width": 0.05}, "primitives": PRIMITIVES}[name]
    hand = HANDS[name].from_params(params)
    for parts in (hand.rigid_parts(), hand.soft_parts()):
        assert parts.count > 0
        ref = np.asarray(parts.reference_points())
        assert np.all(np.isfinite(ref))
        # reference points belong to their part
        each = np.asarray(parts.sdf_each(jnp.asarray(ref.reshape(-1, 2))))
        own = each.reshape(parts.count, ref.shape[1], parts.count)
        act = np.asarray(parts.active())
        for k in np.nonzero(act)[0]:
            assert np.all(own[k, :, k] <= 1e-6)


def _part_box(parts, k) -> np.ndarray:
    """Bounding box ``[[xmin, ymin], [xmax, ymax]]`` of part ``k`` (boxes first, then discs), m."""
    nb = parts.boxes.shape[0]
    if k < nb:
        cx, cy, hx, hy = np.asarray(parts.boxes[k], np.float64)
    else:
        cx, cy, hx = np.asarray(parts.discs[k - nb], np.float64)
        hy = hx
    return np.array([[cx - hx, cy - hy], [cx + hx, cy + hy]])


@pytest.mark.parametrize("name", NAMED)
@pytest.mark.parametrize("scale", [1.0, 0.6])
def test_soft_parts_are_a_layer_of_the_soft_thickness_on_the_rigid_parts(name, scale):
    """``A'`` (rigid ∪ soft) adds to ``A`` a layer exactly the family's soft thickness deep: every
    soft part is glued to the rigid parts (it overlaps them), no point of it lies farther than the
    thickness from them, and that depth is reached (the pad's free face). At thickness 0 no soft
    part is present. Sampled on a grid of thickness/40 over each soft part."""
    params = {"disc_robots": {"spread": 0.3}, "parallel_gripper": {"width": 0.05}}[name]
    cls = HANDS[name]
    key = cls.SOFT_THICKNESS
    thickness = scale * cls.PARAMS[key].default
    hand = cls.from_params({**params, key: thickness})
    rigid, soft = hand.rigid_parts(), hand.soft_parts()
    active = np.nonzero(np.asarray(soft.active()))[0]
    assert len(active) >= 2
    step = thickness / 40
    for k in active:
        (x0, y0), (x1, y1) = _part_box(soft, k)
        xs, ys = np.arange(x0, x1 + step, step), np.arange(y0, y1 + step, step)
        pts = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
        pts = jnp.asarray(pts, jnp.float32)
        inside = np.asarray(soft.sdf_each(pts))[:, k] <= 0
        depth = np.asarray(rigid.sdf(pts))[inside]          # distance from the rigid parts (m)
        assert depth.min() < -step, f"soft part {k} is not glued to a rigid part"
        assert depth.max() <= thickness + 1e-6, f"soft part {k} reaches {depth.max():.6f} m > {thickness} m"
        assert depth.max() >= thickness - 1.5 * step, f"soft part {k} is only {depth.max():.6f} m deep"
    bare = cls.from_params({**params, key: 0.0})
    assert not np.any(np.asarray(bare.soft_parts().active()))


@pytest.mark.parametrize("name", NAMED)
def test_hand_is_traceable(name):
    """Hands are pytrees: jit and vmap over their float parameters work (the primitives hand's
    values: tests/test_hands3d.py)."""
    import jax
    params = {"disc_robots": {"spread": 0.3}, "parallel_gripper": {"width": 0.05}}[name]
    hand = HANDS[name].from_params(params)
    key = {"disc_robots": "spread", "parallel_gripper": "width"}[name]
    values = jnp.linspace(0.9, 1.1, 4) * getattr(hand, key)

    def boxes_and_discs(v):
        import dataclasses
        h = dataclasses.replace(hand, **{key: v})
        p = h.rigid_parts()
        return jnp.concatenate([p.boxes.ravel(), p.discs.ravel()])

    out = jax.jit(jax.vmap(boxes_and_discs))(values)
    assert out.shape[0] == 4 and bool(jnp.all(jnp.isfinite(out)))
    assert not bool(jnp.all(out[0] == out[-1]))
