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


def test_feasible_interval_of_a_width_by_pad_sweep():
    """The softness curve: per pad thickness, the band between the smallest and largest certified
    grasp width (a synthetic Dataset: grasp iff 2R < w < 2R + 2p, the ORACLES B rule)."""
    import xarray as xr

    from cagejax.caging import VERDICTS
    from cagejax.plot import feasible_interval
    w = np.linspace(0.036, 0.056, 21)
    p = np.array([0.002, 0.004, 0.006])
    grasp = (w[:, None] > 0.04) & (w[:, None] < 0.04 + 2 * p[None, :])
    codes = np.where(grasp, VERDICTS.index("grasp"), VERDICTS.index("cage_only"))
    ds = xr.Dataset({"verdict": (("width", "pad_thickness"), codes)}, coords={"width": w, "pad_thickness": p})
    ax = feasible_interval(ds, "width", "pad_thickness")
    lo, hi = ax.lines[-2].get_ydata(), ax.lines[-1].get_ydata()
    np.testing.assert_allclose(lo, [41, 41, 41])
    np.testing.assert_allclose(hi, [43, 47, 51])
    assert ax.get_xlabel() == "pad_thickness (mm)" and ax.get_ylabel() == "width (mm)"
