"""Regenerate docs/fig4.png (README picture): `python docs/make_figure.py`."""

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import cagejax  # noqa: E402
from cagejax import plot  # noqa: E402
from cagejax.config import load_scene  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
scene = load_scene(os.path.join(here, "..", "configs", "fig4_cross_parallel_gripper.yaml"))
result = cagejax.check(scene)
fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
plot.draw_scene(scene, ax=axes[0], title=f"{scene.name}: {result.verdict}")
plot.cspace_slice(result, ax=axes[1])
fig.tight_layout()
fig.savefig(os.path.join(here, "fig4.png"), dpi=80)
