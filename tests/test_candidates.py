"""cagejax.candidates.pick: negative controls with a certificate margin physics can resolve, on small
synthetic sweep Datasets (the variables and dims a sweep store has), and the ``candidates:`` config key."""

import pathlib

import numpy as np
import pytest
import xarray as xr
import yaml

from cagejax.caging import VERDICTS
from cagejax.candidates import DEFAULT_MARGIN, decisive, parse, pick
from cagejax.spec import ParamError

MM = 1e-3
CONFIGS = pathlib.Path(__file__).resolve().parents[1] / "configs"
FIG4_CONFIG = CONFIGS / "fig4_cross_parallel_gripper.yaml"
FIG15_CONFIG = CONFIGS / "fig15_sphere_u_gripper.yaml"


def dataset_1d(verdicts, esc_mm, lo_mm=None, step=0.001, start=0.038):
    """A one-axis sweep over ``width`` (m) like a store's Dataset: verdict codes and escape clearances."""
    n = len(verdicts)
    nan = np.full(n, np.nan)
    data = {"verdict": ("width", np.array([VERDICTS.index(v) for v in verdicts], np.int8)),
            "escape_clearance": ("width", np.asarray(esc_mm, float) * MM),
            "deformation_depth": ("width", nan), "pose_tolerance_translation": ("width", nan),
            "pose_tolerance_rotation": ("width", nan)}
    if lo_mm is not None:
        data["escape_clearance_lo"] = ("width", np.asarray(lo_mm, float) * MM)
    return xr.Dataset(data, coords={"width": start + step * np.arange(n)})


# the fig4 width sweep as the sparse engine certifies it (38-56 mm; nominal and certified-lower escape
# clearances in mm, as the main job's results store held them on 2026-12-20)
FIG4 = ["interference", "interference", "unknown"] + ["grasp"] * 8 + ["not_caged"] * 8
FIG4_ESC = [np.nan, np.nan, -0.007, -2.067, -2.161, -2.240, -2.181, -1.910, -1.410, -0.928, -0.411,
            0.057, 0.511, 0.936, 1.326, 1.776, 2.246, 2.653, 2.805]
FIG4_LO = [np.nan, np.nan, np.nan, -6.219, -5.194, -5.182, -4.970, -4.497, -2.846, -2.222, -1.058,
           0.016, 0.128, 0.088, 0.033, 0.331, 0.665, 0.593, 0.074]


def controls(rows):
    return [(round(r["width"] * 1e3, 3), r["verdict"]) for r in rows if r["role"] == "negative_control"]


def test_fig4_controls_are_the_nearest_escapes_with_a_millimetre_of_clearance():
    """49-51 mm escape through passages under a millimetre (physics keeps the cross there); the controls
    are the nearest widths whose passage is at least DEFAULT_MARGIN (1 mm) wide: 52, 53, 54 mm."""
    assert DEFAULT_MARGIN == pytest.approx(1e-3)
    ds = dataset_1d(FIG4, FIG4_ESC, FIG4_LO)
    rows = pick(ds)
    assert controls(rows) == [(52.0, "not_caged"), (53.0, "not_caged"), (54.0, "not_caged")]
    assert [r["rank"] for r in rows if r["role"] == "negative_control"] == [1, 2, 3]
    assert all(r["escape_clearance"] >= DEFAULT_MARGIN for r in rows if r["role"] == "negative_control")
    # the candidates do not depend on the margin
    def cands(rs):
        return [(r["rank"], round(r["width"] * 1e3, 3), r["region_distance"]) for r in rs if r["role"] == "candidate"]
    assert cands(rows) == cands(pick(ds, margin=0.0))
    assert [w for _, w, _ in cands(rows)] == [44.0, 45.0, 43.0, 46.0, 42.0]


def test_margin_zero_is_the_nearest_certain_non_grasps():
    ds = dataset_1d(FIG4, FIG4_ESC, FIG4_LO)
    assert controls(pick(ds, margin=0.0)) == [(49.0, "not_caged"), (50.0, "not_caged"), (51.0, "not_caged")]
    assert controls(pick(ds, margin=0.5 * MM)) == [(50.0, "not_caged"), (51.0, "not_caged"), (52.0, "not_caged")]


def test_fewer_decisive_points_than_controls_are_completed_by_the_nearest_others():
    """Only 55 and 56 mm have 2.5 mm: they come first, then the nearest not decisive (49 mm)."""
    ds = dataset_1d(FIG4, FIG4_ESC, FIG4_LO)
    assert controls(pick(ds, margin=2.5 * MM)) == [(55.0, "not_caged"), (56.0, "not_caged"), (49.0, "not_caged")]


def test_no_decisive_point_falls_back_to_the_nearest():
    ds = dataset_1d(FIG4, FIG4_ESC, FIG4_LO)
    assert controls(pick(ds, margin=5 * MM)) == controls(pick(ds, margin=0.0))


def test_the_margin_reads_the_nominal_clearance_not_the_certified_lower_bound():
    """The lower bound ends just above zero wherever refinement decided the escape (52 mm: 0.033 mm with
    1.326 mm nominal); selecting by it would pick by where the engine stopped."""
    ds = dataset_1d(FIG4, FIG4_ESC, FIG4_LO)
    rows = [r for r in pick(ds) if r["role"] == "negative_control"]
    assert rows[0]["escape_clearance_lo"] < 0.1 * MM < DEFAULT_MARGIN <= rows[0]["escape_clearance"]


def test_cage_only_controls_need_the_margin_as_penetration():
    """A cage_only point is decisive when escaping needs the object to penetrate the rigid parts at least
    ``margin`` deep; shallow cages (a few µm, which soft contacts let through) come after."""
    names = ["grasp", "grasp", "grasp", "cage_only", "cage_only", "cage_only", "cage_only", "not_caged", "not_caged"]
    esc = [-3.0, -3.5, -3.0, -0.0025, -0.4, -1.5, -2.0, 0.3, 1.8]
    ds = dataset_1d(names, esc)
    assert controls(pick(ds)) == [(43.0, "cage_only"), (44.0, "cage_only"), (46.0, "not_caged")]
    # margin 0: the nearest three, and the nearest escape replaces the third
    assert controls(pick(ds, margin=0.0)) == [(41.0, "cage_only"), (42.0, "cage_only"), (45.0, "not_caged")]
    assert list(decisive(ds["verdict"].values.astype(int), ds["escape_clearance"].values, DEFAULT_MARGIN)) == \
        [False, False, False, False, False, True, True, False, True]


def test_an_escaping_control_is_always_included_the_decisive_one_first():
    """Decisive cage_only points nearer the region fill the controls; the last place goes to the
    decisive not_caged point, not to a nearer one without the margin."""
    names = ["grasp", "grasp"] + ["cage_only"] * 4 + ["not_caged"] * 3
    esc = [-3.0, -3.0, -2.0, -2.0, -2.0, -2.0, 0.2, 0.4, 1.5]
    ds = dataset_1d(names, esc)
    assert controls(pick(ds, controls=3)) == [(40.0, "cage_only"), (41.0, "cage_only"), (46.0, "not_caged")]
    assert controls(pick(ds, controls=1)) == [(46.0, "not_caged")]
    assert controls(pick(ds, controls=0)) == []
    # no not_caged point with the margin: the nearest escape is still there
    ds["escape_clearance"][-1] = 0.5 * MM
    assert controls(pick(ds, controls=3)) == [(40.0, "cage_only"), (41.0, "cage_only"), (44.0, "not_caged")]


def test_no_grasp_no_controls_and_nan_clearances_are_never_decisive():
    ds = dataset_1d(["cage_only", "not_caged", "not_caged"], [-2.0, 2.0, np.nan])
    assert pick(ds) == []
    ds = dataset_1d(["grasp", "unknown", "not_caged", "not_caged"], [-2.0, np.nan, np.nan, 1.2])
    assert controls(pick(ds)) == [(41.0, "not_caged"), (40.0, "not_caged")]


def test_two_axes_decisive_controls_nearest_the_region_in_grid_steps():
    """A 2-axis sweep (width × pad_thickness): distances are in grid steps; the decisive escape at
    two steps comes before the shallow one next to the region."""
    v = np.array([["grasp", "grasp", "not_caged", "not_caged"],
                  ["grasp", "grasp", "cage_only", "not_caged"],
                  ["interference", "unknown", "unknown", "unknown"]])
    e = np.array([[-2.0, -2.0, 0.2, 1.4],
                  [-2.0, -2.0, -0.3, 0.9],
                  [np.nan, np.nan, np.nan, np.nan]]) * MM
    codes = np.vectorize(VERDICTS.index)(v).astype(np.int8)
    dims = ("pad_thickness", "width")
    ds = xr.Dataset({"verdict": (dims, codes), "escape_clearance": (dims, e),
                     "deformation_depth": (dims, np.full(e.shape, np.nan))},
                    coords={"pad_thickness": [0.004, 0.005, 0.006], "width": [0.044, 0.046, 0.048, 0.050]})
    rows = [r for r in pick(ds, controls=2) if r["role"] == "negative_control"]
    assert [(r["pad_thickness"], r["width"], r["verdict"]) for r in rows] == \
        [(0.004, 0.050, "not_caged"), (0.004, 0.048, "not_caged")]
    rows = [r for r in pick(ds, controls=2, margin=0.0) if r["role"] == "negative_control"]
    assert [(r["pad_thickness"], r["width"]) for r in rows] == [(0.004, 0.048), (0.005, 0.048)]


def test_a_bad_margin_is_refused():
    ds = dataset_1d(FIG4, FIG4_ESC)
    for bad in (-1e-3, float("nan"), float("inf"), "1mm"):
        with pytest.raises(ValueError, match="margin"):
            pick(ds, margin=bad)


def test_parse_the_candidates_key():
    assert parse(None) == {"controls": 3, "margin": DEFAULT_MARGIN}
    assert parse({"controls": 4, "control_margin": 0.002}) == {"controls": 4, "margin": 0.002}
    assert parse({"control_margin": 0}) == {"controls": 3, "margin": 0.0}
    for raw, key in (({"controls": -1}, "candidates.controls"), ({"controls": 2.5}, "candidates.controls"),
                     ({"controls": True}, "candidates.controls"),
                     ({"control_margin": -0.001}, "candidates.control_margin"),
                     ({"control_margin": "1mm"}, "candidates.control_margin"),
                     ({"control_margin": float("nan")}, "candidates.control_margin"),
                     ({"margin": 0.001}, "candidates.margin"), ([3], "candidates")):
        with pytest.raises(ParamError) as e:
            parse(raw)
        assert e.value.key == key, raw
    with pytest.raises(ParamError) as e:
        parse({"margin": 0.001})
    assert "controls, control_margin" in e.value.allowed


def test_the_config_key_is_validated_with_file_key_and_value(tmp_path):
    from cagejax.config import ConfigError, candidates_spec, load_scene
    data = yaml.safe_load(FIG4_CONFIG.read_text())
    data["candidates"] = {"controls": 2, "control_margin": 0.0015}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(data))
    scene = load_scene(str(path))
    assert candidates_spec(scene.config, str(path)) == {"controls": 2, "margin": 0.0015}
    data["candidates"] = {"control_margin": -0.001}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as e:
        load_scene(str(path))
    assert str(path) in str(e.value) and "candidates.control_margin" in str(e.value) and "metres" in str(e.value)
    assert load_scene(str(path), ["candidates.control_margin=0.002"]).config["candidates"]["control_margin"] == 0.002


def test_a_bad_candidates_key_exits_2_with_one_line(tmp_path, capsys):
    from cagejax import cli
    data = yaml.safe_load(FIG4_CONFIG.read_text())
    data["candidates"] = {"controls": 3, "contrl_margin": 0.001}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(data))
    assert cli.main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "candidates.contrl_margin" in err[0] and "control_margin" in err[0], err


def test_a_3d_config_takes_the_key_too(tmp_path):
    from cagejax.config import ConfigError, candidates_spec, load_scene
    data = yaml.safe_load(FIG15_CONFIG.read_text())
    data["candidates"] = {"control_margin": 0.0005}
    path = tmp_path / "c3.yaml"
    path.write_text(yaml.safe_dump(data))
    assert candidates_spec(load_scene(str(path)).config) == {"controls": 3, "margin": 0.0005}
    data["candidates"] = {"controls": "three"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="candidates.controls"):
        load_scene(str(path))
