"""Pictures of one configuration: the escape witness behind them, and every panel drawn."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import cagejax  # noqa: E402
from cagejax.config import load_scene  # noqa: E402
from cagejax.plot import check_figure, cspace_voxels  # noqa: E402

FIG4 = "configs/fig4_cross_parallel_gripper.yaml"


def _scene(path, *sets):
    import os
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return load_scene(os.path.join(root, path), ["grid.resolution=[48,48,32]", *sets])


@pytest.mark.parametrize("width, verdict", [(0.044, "grasp"), (0.058, "not_caged")])
def test_escape_path_attains_the_escape_clearance(width, verdict):
    """The witness runs from q_obj's cell to the outer ring, one cell step at a time, and its
    smallest nominal clearance is the reported escape clearance (negative for a grasp: the
    penetration of the rigid parts an escape needs; positive for a free escape)."""
    res = cagejax.check(_scene(FIG4, f"hand.params.width={width}"))
    assert res.verdict == verdict
    cs = res.cspace
    path, value = cs.escape_path()
    assert value == pytest.approx(res.escape_clearance, abs=0)
    assert (value < 0) == (verdict == "grasp")
    g = cs.grid
    idx = np.floor((path - np.asarray(g.lower)) / np.asarray(g.cell_size)).astype(int) % np.asarray(g.shape)
    assert g.cells_containing(cs.q_obj)[tuple(idx[0])] and g.outer_ring()[tuple(idx[-1])]
    assert cs.fields[1][tuple(idx.T)].min() == pytest.approx(value, abs=0)
    steps = np.abs(np.diff(idx, axis=0))
    steps[:, 2] = np.minimum(steps[:, 2], g.shape[2] - steps[:, 2])
    assert np.all(steps.sum(1) == 1)


def test_check_figure_has_every_panel():
    s = _scene(FIG4, "hand.params.width=0.044")
    fig = check_figure(s, cagejax.check(s))
    assert len(fig.axes) == 3 and fig.axes[2].name == "3d"
    assert any("escape path" in t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts())


def test_disc_has_no_voxel_view():
    s = _scene("configs/fig3a_ellipse_disc_robots.yaml", "object.shape=disc", "object.params={radius: 0.1}")
    res = cagejax.check(s)
    with pytest.raises(ValueError, match="no θ axis"):
        cspace_voxels(res)
    assert len(check_figure(s, res).axes) == 2
