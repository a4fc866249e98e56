"""Batched checks: scenes of one structure checked together agree with single checks."""

import numpy as np
import pytest

import cagejax
from cagejax.caging import GridSpec, Scene
from cagejax.hands import HANDS
from cagejax.shapes import SHAPES

GRID = GridSpec(resolution=(64, 64, 32), coarse_levels=2, max_refinements=1)


def gripper_scene(width, pose=(0.0, 0.027, 0.0), shape=None):
    shape = shape or SHAPES["disc"].from_params({"radius": 0.02})
    hand = HANDS["parallel_gripper"].from_params({"width": width})
    return Scene(shape=shape, pose=pose, hand=hand, grid=GRID)


def test_identical_scenes_give_the_single_result():
    single = cagejax.check(gripper_scene(0.045))
    batch = cagejax.check_many([gripper_scene(0.045)] * 3)
    for r in batch:
        assert r.verdict == single.verdict == "grasp"
        assert r.escape_clearance == pytest.approx(single.escape_clearance, abs=1e-7)
        assert r.deformation_depth == pytest.approx(single.deformation_depth, abs=1e-7)
        assert r.stats["cells_evaluated"] == single.stats["cells_evaluated"]
        assert r.stats["batch_size"] == 3


def test_a_width_sweep_matches_the_closed_form_and_single_checks():
    # docs/oracles.md B, R = 0.02, t = 0.008, p = 0.005: interference < 0.040 < grasp < 0.050 <= cage_only
    # < 0.056 < not_caged; points away from the thresholds
    widths = [0.036, 0.044, 0.047, 0.053, 0.062]
    expected = ["interference", "grasp", "grasp", "cage_only", "not_caged"]
    batch = cagejax.check_many([gripper_scene(w) for w in widths])
    # the shared grid covers the widest hand, so its cells are coarser than a single check's: an
    # answer may stay unknown, but a certain answer is never wrong and agrees with the single check
    assert sum(r.verdict != "unknown" for r in batch) >= 4
    for w, want, r in zip(widths, expected, batch):
        assert r.verdict in (want, "unknown")
        single = cagejax.check(gripper_scene(w), keep_fields=False)
        assert single.verdict == want
        assert r.verdict in (single.verdict, "unknown")


def test_object_poses_may_differ_within_a_batch():
    cross = SHAPES["cross"].from_params({"size": 0.04, "thickness": 0.012})
    hand = HANDS["parallel_gripper"].from_params({"width": 0.044, "pad_thickness": 0.006})
    scenes = [Scene(shape=cross, pose=(0.0, y, 0.0), hand=hand, grid=GRID) for y in (0.027, 0.03)]
    scenes.append(Scene(shape=cross, pose=(0.0, 0.1, 0.0), hand=hand, grid=GRID))   # above the hand
    res = cagejax.check_many(scenes)
    assert [r.verdict for r in res[:2]] == ["grasp", "grasp"]
    assert res[2].verdict == "not_caged"


def test_scenes_of_different_structure_are_refused():
    other = Scene(shape=SHAPES["disc"].from_params({"radius": 0.021}), pose=(0.0, 0.027, 0.0),
                  hand=HANDS["parallel_gripper"].from_params({"width": 0.045}), grid=GRID)
    with pytest.raises(ValueError, match="share the object"):
        cagejax.check_many([gripper_scene(0.045), other])


def test_batched_kernel_matches_per_hand_kernel():
    """raw_clearance with one hand per configuration equals the single-hand evaluation."""
    import jax.numpy as jnp
    from cagejax.caging import prepare, prepare_many
    from cagejax.cspace import clearance as cl

    scenes = [gripper_scene(w) for w in (0.042, 0.05, 0.058)]
    many = prepare_many(scenes)
    rng = np.random.default_rng(3)
    cfg = rng.uniform([-0.03, 0.0, -1.0], [0.03, 0.06, 1.0], (300, 3))
    which = rng.integers(0, 3, 300)
    batched = cl.evaluate(many.geom, cfg, which)
    for b, s in enumerate(scenes):
        one = prepare(s).geom
        one = type(one)(**{**one.__dict__, "samples": many.geom.samples, "spacing": many.geom.spacing})
        ref = cl.evaluate(one, cfg[which == b])
        assert np.allclose(batched[:, which == b], ref, atol=1e-6)
    assert jnp.asarray(batched).shape == (6, 300)
