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


def _reachable(allowed, seed, periodic):
    """Cells joined to ``seed`` by face steps through ``allowed`` cells (periodic axes wrap):
    a plain flood by repeated shifts, independent of the engine's fills."""
    cur = seed & allowed
    while True:
        grown = cur.copy()
        for axis, wraps in enumerate(periodic):
            if wraps:
                grown |= np.roll(cur, 1, axis) | np.roll(cur, -1, axis)
            else:
                lo = [slice(None)] * cur.ndim
                hi = [slice(None)] * cur.ndim
                lo[axis], hi[axis] = slice(None, -1), slice(1, None)
                grown[tuple(hi)] |= cur[tuple(lo)]
                grown[tuple(lo)] |= cur[tuple(hi)]
        grown &= allowed
        if np.array_equal(grown, cur):
            return cur
        cur = grown


@pytest.mark.parametrize("width, verdict", [(0.044, "grasp"), (0.058, "not_caged")])
def test_escape_path_attains_the_escape_clearance(width, verdict):
    """The escape path drawn is the bottleneck path of the nominal clearance field painted from the
    final cells, checked here by plain floods: the outer ring is reachable from q_obj's cell
    through cells of clearance >= its value, and not through cells of clearance > it (negative for a
    grasp: the penetration of the rigid parts an escape needs; positive for a free escape); that
    value lies in the check's certified escape interval, as does the reported escape clearance. The
    witness runs from q_obj's cell to the outer ring, one cell step at a time, and its smallest
    clearance is that value."""
    res = cagejax.check(_scene(FIG4, f"hand.params.width={width}"))
    assert res.verdict == verdict
    cs = res.cspace
    g = cs.grid
    value = float(np.max(np.where(g.outer_ring(), cs.fill, -np.inf)))
    lo, hi = res.escape_clearance_bounds
    assert lo <= value <= hi and lo <= res.escape_clearance <= hi
    assert (value < 0) == (verdict == "grasp") == (res.escape_clearance < 0)
    field, seed, ring = cs.row("nominal"), g.cells_containing(cs.q_obj), g.outer_ring()
    # q_obj is free of the rigid parts for both verdicts: its own cell counts at clearance >= 0
    # (a cell centre's nominal value can be negative when q_obj itself is free)
    assert res.interference is False
    at_least = (field >= value) | (seed & (value <= 0))
    above = (field > value) | (seed & (value < 0))
    assert np.any(_reachable(at_least, seed, g.periodic) & ring)
    assert not np.any(_reachable(above, seed, g.periodic) & ring)
    path, _ = cs.escape_path()
    idx = np.floor((path - np.asarray(g.lower)) / np.asarray(g.cell_size)).astype(int) % np.asarray(g.shape)
    assert seed[tuple(idx[0])] and ring[tuple(idx[-1])]
    assert field[tuple(idx.T)].min() == pytest.approx(value, abs=0)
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
    grasp width (a synthetic Dataset: grasp iff 2R < w < 2R + 2p, docs/oracles.md B)."""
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


def test_verdict_map_contours_skip_unknown_points():
    """The two-parameter map draws escape-clearance contours only over points with a certain verdict: on a
    map whose upper rows are unknown, no contour vertex lies beyond the last certain row."""
    import xarray as xr
    from cagejax import plot
    from cagejax.caging import VERDICTS
    x, y = np.linspace(0, 1, 9), np.linspace(0, 1, 7)
    X, _ = np.meshgrid(x, y, indexing="ij")
    ver = np.where(X < 0.5, VERDICTS.index("grasp"), VERDICTS.index("not_caged"))
    ver[:, 4:] = VERDICTS.index("unknown")
    esc = (X - 0.5) * 0.002
    ds = xr.Dataset({"verdict": (("a", "b"), ver), "escape_clearance": (("a", "b"), esc),
                     "deformation_depth": (("a", "b"), esc)}, coords={"a": x, "b": y})
    ax = plot.sweep_map(ds)
    pts = np.concatenate([p.vertices for c in ax.collections if type(c).__name__ in ("QuadContourSet", "ContourSet")
                          for p in c.get_paths() if len(p.vertices)])
    assert len(pts) and pts[:, 1].max() <= y[3] + 1e-9


def test_filmstrip_refuses_a_3d_scene_before_simulating(monkeypatch):
    """The filmstrip draws planar scenes only: a 3D scene gets a ValueError naming it, and nothing is
    simulated first."""
    from cagejax.sim import VerifySpec, plots

    def fail(*a, **k):
        raise AssertionError("simulated a scene it cannot draw")

    monkeypatch.setattr(plots, "simulate_trajectory", fail)
    scene = _scene("configs/fig15_sphere_u_gripper.yaml")
    with pytest.raises(ValueError, match="3D"):
        plots.filmstrip(scene, VerifySpec(), "drop", 0)


def test_verdict_map_leaves_the_gaps_of_an_irregular_axis_blank():
    """On an irregular axis (theta1 at 0, 80, 89 and 97 degrees) each point is a cell of the smallest
    step and the stretch between 0 and 80 degrees stays blank (nothing was computed there); the escape
    clearance is written at each certain point instead of contoured across the gap."""
    import xarray as xr
    from cagejax import plot
    from cagejax.caging import VERDICTS
    t1, t2 = np.array([0.0, 1.4, 1.55, 1.7]), np.array([-0.3, 0.0, 0.3])
    ver = np.repeat([[VERDICTS.index(k)] for k in ("not_caged", "cage_only", "grasp", "interference")], 3, 1)
    esc = np.repeat([[0.0012], [-1e-6], [-2e-6], [np.nan]], 3, 1)
    ds = xr.Dataset({"verdict": (("theta1", "theta2"), ver), "escape_clearance": (("theta1", "theta2"), esc),
                     "deformation_depth": (("theta1", "theta2"), esc)}, coords={"theta1": t1, "theta2": t2})
    ds["theta1"].attrs["units"] = ds["theta2"].attrs["units"] = "rad"
    ax = plot.sweep_map(ds)
    mesh = next(c for c in ax.collections if type(c).__name__ == "QuadMesh")
    cells = mesh.get_array()
    assert cells.shape == (5, 7)                           # 3 x 4 points with masked gaps between them
    assert np.ma.getmaskarray(cells)[:, 1].all() and not np.ma.getmaskarray(cells)[::2, ::2].any()
    half = 0.5 * np.degrees(0.15)                          # half the smallest step, 4.3 degrees
    assert ax.get_xlim() == pytest.approx((-half, np.degrees(1.7) + half))
    assert not [c for c in ax.collections if type(c).__name__ in ("QuadContourSet", "ContourSet")]
    labels = sorted(t.get_text() for t in ax.texts)
    assert labels == sorted(["1.2"] * 3 + ["-0.0"] * 6)
