"""The clearance ``c = min(obj, out)`` exists in two forms: the engine's fast kernel
(:func:`cagejax.cspace.clearance.raw_clearance`: a blocked scan with mirrored primitive pairs, host-side
pairing, not differentiable at the parts' boundaries) and the optax refinement's differentiable one
(:func:`cagejax.refinement.clearance`, traceable in the hand's parameters). They must be the same
function: at random poses of every paper shape in both 2D hands, rigid and rigid ∪ soft, they agree
within float32 rounding."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from cagejax import refinement
from cagejax.caging import prepare
from cagejax.cspace import clearance

from test_clearance import CASES, make_case, random_configs


@pytest.mark.parametrize("shape_name, hand_name", CASES)
def test_refinement_clearance_is_the_kernel_clearance(shape_name, hand_name):
    _, scene, _, _, box = make_case(shape_name, hand_name)
    geom = prepare(scene).geom
    rng = np.random.default_rng(3)
    q = random_configs(rng, box, 64)
    raw = clearance.evaluate(geom, q)
    samples = np.asarray(geom.samples)
    for soft, (obj, out) in ((False, (0, 1)), (True, (3, 4))):
        kernel = np.minimum(raw[obj], raw[out])
        diff = np.asarray(jax.jit(jax.vmap(lambda qi: refinement.clearance(scene, scene.hand, qi, samples, soft=soft)))(q))
        finite = np.isfinite(kernel) & (np.abs(kernel) < 1.0)
        assert finite.sum() > 32
        np.testing.assert_allclose(diff[finite], kernel[finite], atol=4 * geom.rounding + 1e-6)
