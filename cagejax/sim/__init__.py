"""Physics verification of caging-based grasps (docs/physics.md): MJCF models from the same parameters as the
SDFs, a drop / push / shake / transport (2D) / move (3D U grippers) protocol, and batched backends (MJX,
classic MuJoCo). :func:`verify` takes 2D scenes (:class:`cagejax.caging.Scene`) or 3D ones
(:class:`cagejax.caging3d.Scene3D`, models from :func:`cagejax.sim.model3d.build_model_3d`).

Public API: :class:`VerifySpec`, :func:`parse_verify`, :func:`build_model`, :func:`verify`,
:func:`confusion`. Plots live in :mod:`cagejax.sim.plots`.
"""

from .model import build_model, deviation
from .spec import BACKENDS, TESTS, VerifySpec, parse_verify, resolve_backend
from .verify import agreement, candidate_outcomes, confusion, verify

__all__ = ["VerifySpec", "parse_verify", "build_model", "deviation", "verify", "confusion", "agreement",
           "candidate_outcomes", "resolve_backend", "TESTS", "BACKENDS"]
