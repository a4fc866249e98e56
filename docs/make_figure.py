"""Regenerate docs/fig4.png (README picture): `python docs/make_figure.py`."""

import os

import matplotlib

matplotlib.use("Agg")

import cagejax  # noqa: E402
from cagejax import plot  # noqa: E402
from cagejax.config import load_scene  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
scene = load_scene(os.path.join(here, "..", "configs", "fig4_cross_parallel_gripper.yaml"))
result = cagejax.check(scene)
fig = plot.check_figure(scene, result)
fig.savefig(os.path.join(here, "fig4.png"), dpi=80)
