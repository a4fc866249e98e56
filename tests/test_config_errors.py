"""Bad input gives a one-line ConfigError naming the file, the key and the value (and what is
allowed); through the CLI, exit status 2 and one ``cagejax: error:`` line on stderr. Good input
gives exit status 0 and the JSON object of docs/contracts.md; ``--set`` overrides any key."""

from __future__ import annotations

import copy
import json
import math

import pytest
import yaml

from cagejax.caging import VERDICTS, GridSpec
from cagejax.cli import main
from cagejax.config import ConfigError, load_scene, scene_from_dict

GOOD = {
    "name": "disc_in_gripper",
    "object": {"shape": "disc", "params": {"radius": 0.02}, "pose": [0.0, 0.027, 0.0]},
    "hand": {"type": "parallel_gripper", "params": {"width": 0.045}},
    "grid": {"resolution": [64, 64, 32], "coarse_levels": 1, "max_refinements": 4},
}

JSON_KEYS = {"verdict", "grasp", "caged", "soft_deformation", "interference", "escape_clearance",
             "capture_measure", "deformation_depth", "resolution", "timings"}


def write(tmp_path, data=None, text=None, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(text if text is not None else yaml.safe_dump(data if data is not None else GOOD))
    return str(path)


def mutated(fn):
    data = copy.deepcopy(GOOD)
    fn(data)
    return data


def polygon_object(vertices):
    return {"shape": "polygon", "params": {"vertices": vertices}, "pose": [0.0, 0.027, 0.0]}


# (id, mutation of GOOD, overrides, key, text of the value, words of what is allowed)
BAD = [
    ("unknown top-level key", lambda d: d.update(objekt={"shape": "disc"}), None,
     "objekt", "{'shape': 'disc'}", ["allowed", "object", "hand", "grid"]),
    ("unknown object key", lambda d: d["object"].update(colour="red"), None,
     "object.colour", "'red'", ["allowed", "shape", "params", "pose"]),
    ("unknown hand key", lambda d: d["hand"].update(colour="red"), None,
     "hand.colour", "'red'", ["allowed", "type", "params"]),
    ("unknown grid key", lambda d: d["grid"].update(resolutoin=[64, 64, 32]), None,
     "grid.resolutoin", "[64, 64, 32]", ["allowed", "resolution", "coarse_levels"]),
    ("unknown shape parameter", lambda d: d["object"]["params"].update(diameter=0.04), None,
     "object.params.diameter", "0.04", ["allowed", "radius"]),
    ("unknown hand parameter", lambda d: d["hand"]["params"].update(colour=1), None,
     "hand.params.colour", "1", ["allowed", "width", "pad_thickness"]),
    ("unknown shape", lambda d: d["object"].update(shape="hexagon"), None,
     "object.shape", "'hexagon'", ["allowed", "disc", "polygon", "cross"]),
    ("unknown hand type", lambda d: d["hand"].update(type="claw"), None,
     "hand.type", "'claw'", ["allowed", "parallel_gripper", "disc_robots"]),
    ("string for a length", lambda d: d["hand"]["params"].update(width="wide"), None,
     "hand.params.width", "'wide'", ["number", "length"]),
    ("quoted number for a length", lambda d: d["object"]["params"].update(radius="0.02"), None,
     "object.params.radius", "'0.02'", ["number"]),
    ("boolean for a length", lambda d: d["object"]["params"].update(radius=True), None,
     "object.params.radius", "True", ["number"]),
    ("negative length", lambda d: d["object"]["params"].update(radius=-0.01), None,
     "object.params.radius", "-0.01", ["positive"]),
    ("negative pad", lambda d: d["hand"]["params"].update(pad_thickness=-0.001), None,
     "hand.params.pad_thickness", "-0.001", [">= 0"]),
    ("missing required parameter", lambda d: d["object"].update(params={}), None,
     "object.params.radius", "(missing)", ["required"]),
    ("bow-tie polygon", lambda d: d.update(object=polygon_object([[0, 0], [0.02, 0.012], [0.02, 0], [0, 0.02]])),
     None, "object.params.vertices", "[[0.0, 0.0], [0.02, 0.012], [0.02, 0.0], [0.0, 0.02]]", ["simple"]),
    ("symmetric bow-tie polygon",
     lambda d: d.update(object=polygon_object([[-0.01, -0.01], [0.01, 0.01], [0.01, -0.01], [-0.01, 0.01]])),
     None, "object.params.vertices", "[[-0.01, -0.01], [0.01, 0.01]", ["simple"]),
    ("repeated vertex", lambda d: d.update(object=polygon_object([[-0.01, -0.01], [0.01, -0.01], [0.01, -0.01],
                                                                   [0.0, 0.01]])),
     None, "object.params.vertices", "[0.01, -0.01], [0.01, -0.01]", ["simple"]),
    ("closing vertex repeated", lambda d: d.update(object=polygon_object([[-0.01, -0.01], [0.01, -0.01], [0.0, 0.01],
                                                                           [-0.01, -0.01]])),
     None, "object.params.vertices", "[-0.01, -0.01]", ["simple"]),
    ("vertex visited twice", lambda d: d.update(object=polygon_object(
        [[-0.01, -0.01], [0.01, -0.01], [0.0, 0.0], [0.01, 0.01], [-0.01, 0.01], [0.0, 0.0]])),
     None, "object.params.vertices", "[0.0, 0.0]", ["simple"]),
    ("triangle with four vertices", lambda d: d.update(object={
        "shape": "triangle", "params": {"vertices": [[0, 0], [0.01, 0], [0.01, 0.01], [0, 0.01]]},
        "pose": [0, 0.027, 0]}), None, "object.params.vertices", "[0.01, 0.01]", ["3 vertices"]),
    ("bar too thick", lambda d: d.update(object={"shape": "U", "params": {"size": 0.03, "thickness": 0.02},
                                                 "pose": [0, 0.027, 0]}),
     None, "object.params.thickness", "0.02", ["size/2"]),
    ("pose outside the grid", lambda d: d["object"].update(pose=[1.0, 0.0, 0.0]), None,
     "object.pose", "[1.0, 0.0, 0.0]", ["outside the grid", "x in"]),
    ("missing pose", lambda d: d["object"].pop("pose"), None,
     "object.pose", "(missing)", ["required", "[x, y, theta]"]),
    ("pose of two numbers", lambda d: d["object"].update(pose=[0.0, 0.027]), None,
     "object.pose", "[0.0, 0.027]", ["[x, y, theta]"]),
    ("infinite pose", lambda d: d["object"].update(pose=[0.0, 0.027, math.inf]), None,
     "object.pose", "inf", ["[x, y, theta]"]),
    ("bad hand pose", lambda d: d["hand"].update(pose="here"), None,
     "hand.pose", "'here'", ["[x, y, theta]"]),
    ("resolution of two numbers", lambda d: d["grid"].update(resolution=[64, 64]), None,
     "grid.resolution", "[64, 64]", ["[nx, ny, ntheta]"]),
    ("resolution not a multiple", lambda d: d["grid"].update(resolution=[63, 64, 32]), None,
     "grid.resolution", "[63, 64, 32]", ["multiples of 2^coarse_levels = 2"]),
    ("resolution a word", lambda d: d["grid"].update(resolution="fine"), None,
     "grid.resolution", "'fine'", ["[nx, ny, ntheta]"]),
    ("resolution zero theta", lambda d: d["grid"].update(resolution=[64, 64, 0]), None,
     "grid.resolution", "[64, 64, 0]", ["ntheta"]),
    ("negative coarse levels", lambda d: d["grid"].update(coarse_levels=-1), None,
     "grid.coarse_levels", "-1", ["integer >= 0"]),
    ("float refinements", lambda d: d["grid"].update(max_refinements=2.5), None,
     "grid.max_refinements", "2.5", ["integer"]),
    ("negative sample spacing", lambda d: d["grid"].update(sample_spacing=-0.001), None,
     "grid.sample_spacing", "-0.001", ["positive"]),
    ("infinite sample spacing", lambda d: d["grid"].update(sample_spacing=math.inf), None,
     "grid.sample_spacing", "inf", ["finite"]),
    ("nan sample spacing", lambda d: d["grid"].update(sample_spacing=math.nan), None,
     "grid.sample_spacing", "nan", ["finite"]),
    ("sample spacing beyond the circumradius", lambda d: d["grid"].update(sample_spacing=0.03), None,
     "grid.sample_spacing", "0.03", ["circumradius 0.02 m"]),
    ("sample spacing of a nanometre", lambda d: d["grid"].update(sample_spacing=1e-9), None,
     "grid.sample_spacing", "1e-09", ["a million boundary samples"]),
    ("grid beyond max_cells", lambda d: d["grid"].update(resolution=[8192, 8192, 32]), None,
     "grid.resolution", "[8192, 8192, 32]", ["67,108,864 cells", f"grid.max_cells = {GridSpec().max_cells:,}"]),
    ("grid beyond the memory", lambda d: d["grid"].update(resolution=[1 << 22, 1 << 22, 32], max_cells=1 << 62,
                                                          max_refinements=0),
     None, "grid.resolution", "[4194304, 4194304, 32]", ["17,592,186,044,416 cells", "GB of memory", "available"]),
    ("refinements beyond the memory", lambda d: d["grid"].update(resolution=[1 << 17, 1 << 17, 32], max_cells=1 << 62,
                                                                 max_refinements=4),
     None, "grid.max_cells", str(1 << 62), ["cells", "GB of memory", "available"]),
    ("hand pose a thousand km away", lambda d: d["hand"].update(pose=[2e6, 0.0, 0.0]), None,
     "hand.pose", "[2000000.0, 0.0, 0.0]", ["at most 1e+06 m"]),
    ("robot count a float", lambda d: d.update(hand={"type": "disc_robots", "params": {"count": 2.5, "spread": 0.2}}),
     None, "hand.params.count", "2.5", ["integer >= 2"]),
    ("unknown expect", lambda d: d.update(expect="maybe"), None,
     "expect", "'maybe'", ["grasp", "cage_only"]),
    ("hand not a mapping", lambda d: d.update(hand="gripper"), None,
     "hand", "'gripper'", ["mapping"]),
    ("params not a mapping", lambda d: d["object"].update(params=[0.02]), None,
     "object.params", "[0.02]", ["mapping"]),
    ("--set without =", None, ["hand.params.width"],
     "hand.params.width", "(missing)", ["KEY=VALUE"]),
    ("--set with bad YAML", None, ["hand.params.width=[0.05"],
     "hand.params.width", "'[0.05'", ["YAML"]),
    ("--set inside a scalar", None, ["hand.type.foo=1"],
     "hand.type", "'parallel_gripper'", ["not a mapping"]),
    ("--set of a bad value", None, ["hand.params.width=-0.05"],
     "hand.params.width", "-0.05", ["positive"]),
    ("--set of an unknown key", None, ["grid.foo=1"],
     "grid.foo", "1", ["allowed"]),
    ("--set without a key", None, ["=1"],
     "--set", "'=1'", ["key before '=' is missing"]),
    ("--set with an empty key part", None, ["hand..width=1"],
     "--set", "'hand..width=1'", ["empty part"]),
]


@pytest.mark.parametrize("label, mutate, overrides, key, value, allowed", BAD, ids=[b[0] for b in BAD])
def test_bad_config_names_file_key_value(tmp_path, label, mutate, overrides, key, value, allowed):
    path = write(tmp_path, mutated(mutate) if mutate else GOOD)
    with pytest.raises(ConfigError) as info:
        load_scene(path, overrides)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(path + ": ")
    assert f"{key} = " in msg, msg
    assert value in msg, msg
    for word in allowed:
        assert word in msg, (word, msg)
    assert info.value.source == path and info.value.key == key


def test_yaml_syntax_error(tmp_path):
    path = write(tmp_path, text="object: {shape: disc\nhand: [1, 2\n")
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    msg = str(info.value)
    assert msg.startswith(path + ": ") and "YAML" in msg and "line 2" in msg and "\n" not in msg


@pytest.mark.parametrize("text", ["", "- 1\n- 2\n", "just words\n"])
def test_not_a_mapping(tmp_path, text):
    path = write(tmp_path, text=text)
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    assert str(info.value).startswith(path + ": ") and "mapping" in str(info.value)


def test_missing_file(tmp_path):
    path = str(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    assert str(info.value) == f"{path}: no such file"


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_scene(str(tmp_path))
    assert str(info.value).startswith(str(tmp_path) + ": ")


def test_scene_from_dict_source_name():
    data = mutated(lambda d: d["object"].update(shape="hexagon"))
    with pytest.raises(ConfigError) as info:
        scene_from_dict(data, source="mine.yaml")
    assert str(info.value).startswith("mine.yaml: object.shape = 'hexagon'")


def test_good_config_builds_scene(tmp_path):
    data = mutated(lambda d: d.pop("name"))
    path = write(tmp_path, data, name="my_scene.yaml")
    scene = load_scene(path, ["hand.params.width=0.05", "grid.max_refinements=1"])
    assert scene.name == "my_scene"                   # default name: the file's stem
    assert float(scene.hand.width) == pytest.approx(0.05)
    assert scene.grid.max_refinements == 1 and scene.grid.resolution == (64, 64, 32)
    assert scene.pose == (0.0, 0.027, 0.0)


@pytest.mark.parametrize("param, value", [("tip_length", 0.03), ("pad_thickness", 0.03)])
def test_cross_parameter_error_shows_the_written_value(tmp_path, param, value):
    path = write(tmp_path, mutated(lambda d: d["hand"]["params"].update({param: value})))
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    msg = str(info.value)
    assert f"hand.params.{param} = " in msg and "width/2" in msg     # this part holds
    assert f"hand.params.{param} = {value!r}:" in msg, msg


# --- the command line ---------------------------------------------------------------------------------

@pytest.fixture
def cli(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("CAGEJAX_CACHE_DIR", str(tmp_path / "jax_cache"))

    def run(*argv):
        rc = main(list(argv))
        out, err = capsys.readouterr()
        return rc, out, err

    return run


@pytest.mark.parametrize("case", [
    "unknown key", "yaml", "missing file", "bad set", "pose outside", "cross parameter"])
def test_cli_bad_input_exit_2(cli, tmp_path, case):
    args = []
    if case == "unknown key":
        path = write(tmp_path, mutated(lambda d: d["grid"].update(resolutoin=1)))
    elif case == "yaml":
        path = write(tmp_path, text="object: [\n")
    elif case == "missing file":
        path = str(tmp_path / "absent.yaml")
    elif case == "bad set":
        path = write(tmp_path)
        args = ["--set", "hand.params.width"]
    elif case == "pose outside":
        path = write(tmp_path, mutated(lambda d: d["object"].update(pose=[0.0, 5.0, 0.0])))
    else:
        path = write(tmp_path)
        args = ["--set", "hand.params.tip_length=0.04"]
    rc, out, err = cli("check", path, "--json", *args)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("cagejax: error: ") and path in lines[0]
    assert "Traceback" not in err


def _one_error_line(rc, out, err, *words):
    assert rc == 2, (rc, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cagejax: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])


@pytest.mark.parametrize("case", ["set =1", "spacing inf", "hand pose", "huge grid"])
def test_cli_new_input_errors_exit_2(cli, tmp_path, case):
    path = write(tmp_path)
    args, key = {"set =1": (["--set", "=1"], "key before '=' is missing"),
                 "spacing inf": (["--set", "grid.sample_spacing=.inf"], "grid.sample_spacing"),
                 "hand pose": (["--set", "hand.pose=[1e7, 0, 0]"], "hand.pose"),
                 "huge grid": (["--set", "grid.resolution=[65536, 65536, 64]"], "grid.max_cells")}[case]
    rc, out, err = cli("check", path, "--json", *args)
    _one_error_line(rc, out, err, path, key)
    assert out == ""


SWEEP = dict(GOOD, grid={"resolution": [32, 32, 16], "coarse_levels": 1, "max_refinements": 0},
             sweep={"width": [0.045, 0.05]})


@pytest.mark.parametrize("command", ["sweep", "run", "verify"])
@pytest.mark.parametrize("where", ["a file", "inside a file", "read-only"])
def test_cli_out_not_a_writable_directory(cli, tmp_path, command, where):
    import os
    path = write(tmp_path, SWEEP)
    if where == "a file":
        out = tmp_path / "taken"
        out.write_text("x")
        words = ["--out", "is a file"]
    elif where == "inside a file":
        (tmp_path / "taken").write_text("x")
        out = tmp_path / "taken" / "results"
        words = ["--out", "is a file"]
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes anywhere")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        out = ro / "results"
        words = ["--out", "not writable"]
    extra = ["--no-refine", "--no-verify"] if command == "run" else []
    rc, out_text, err = cli(command, path, "--out", str(out), "--quiet", *extra)
    _one_error_line(rc, out_text, err, path, *words)


@pytest.mark.parametrize("command", ["plot", "verify"])
def test_cli_dir_that_is_not_usable(cli, tmp_path, command):
    missing = str(tmp_path / "absent")
    if command == "plot":
        rc, out, err = cli("plot", missing)
        _one_error_line(rc, out, err, "DIR", "no such directory")
    (tmp_path / "a_file").write_text("x")
    rc, out, err = cli(command, str(tmp_path / "a_file"))
    _one_error_line(rc, out, err, "a_file")


def test_cli_good_config_json(cli, tmp_path):
    rc, out, err = cli("check", write(tmp_path), "--json")
    assert rc == 0
    lines = out.strip().splitlines()
    assert len(lines) == 1
    d = json.loads(lines[0])
    assert JSON_KEYS <= set(d)
    assert d["verdict"] in VERDICTS and d["verdict"] == "grasp"
    for k in ("grasp", "caged", "soft_deformation", "interference"):
        assert d[k] is None or isinstance(d[k], bool)
    assert (d["grasp"], d["caged"], d["soft_deformation"], d["interference"]) == (True, True, True, False)
    for k in ("escape_clearance", "capture_measure", "deformation_depth"):
        assert d[k] is None or (isinstance(d[k], float) and math.isfinite(d[k]))
    assert d["escape_clearance"] < 0
    assert isinstance(d["resolution"], list) and all(isinstance(n, int) for n in d["resolution"])
    assert isinstance(d["timings"], dict) and d["timings"]["total_s"] >= 0


def test_cli_summary_mentions_documented_verdict(cli, tmp_path):
    path = write(tmp_path, mutated(lambda d: d.update(expect="not_caged")))
    rc, out, err = cli("check", path)
    assert rc == 0
    assert out.startswith("disc_in_gripper: GRASP")
    assert "documents the verdict 'not_caged'" in out


# docs/oracles.md §B with the defaults (R = 0.02, t = 0.008, p = 0.005): thresholds 0.040, 0.050, 0.056
@pytest.mark.parametrize("width, expected", [(0.036, "interference"), (0.045, "grasp"), (0.053, "cage_only"),
                                             (0.062, "not_caged")])
def test_cli_set_width_changes_verdict(cli, tmp_path, width, expected):
    rc, out, _ = cli("check", write(tmp_path), "--json", "--set", f"hand.params.width={width}")
    assert rc == 0
    assert json.loads(out)["verdict"] == expected


def test_cli_set_applies_in_order(cli, tmp_path):
    rc, out, _ = cli("check", write(tmp_path), "--json", "--set", "hand.params.width=0.036",
                     "--set", "hand.params.width=0.062", "--set", "grid.resolution=[32, 32, 16]")
    assert rc == 0
    d = json.loads(out)
    assert d["verdict"] == "not_caged"
    assert d["resolution"][:2] == [32, 32]                     # the last grid override, after the widths


# a 512 x 512 disc grid (a disc has no theta axis) without refinement: one check may hold all its
# 262,144 cells (cagejax.caging.finest_cells), ~105 MB by cagejax.caging.memory_estimate
MEMORY_GRID = {"resolution": [512, 512, 16], "coarse_levels": 1, "max_refinements": 0, "max_cells": 300_000}


def _many_cores(monkeypatch):
    """A host with 16 cores: up to 16 scenes of a sweep are checked (and held) at once."""
    import cagejax.caging as caging
    monkeypatch.setattr(caging, "workers", lambda: 16)


def test_sweep_memory_counts_the_scenes_held_at_once(cli, tmp_path, monkeypatch):
    """One check of the grid above may hold ~105 MB; a sweep holds a batch of points per chunk and
    two chunks at once (on a host with the cores to check them all together): with 300 MB available,
    the config loads but the sweep of 2 points per chunk is refused (exit 2, one line) before
    anything is allocated or written."""
    import cagejax.config as config
    from cagejax.config import load_sweep
    _many_cores(monkeypatch)
    monkeypatch.setattr(config, "available_memory", lambda: 300_000_000)
    path = write(tmp_path, dict(SWEEP, grid=MEMORY_GRID))
    load_sweep(path)                                            # one scene: fits
    with pytest.raises(ConfigError) as info:
        load_sweep(path, chunk=8)
    assert info.value.key == "grid.resolution" and "4 scenes held at once" in str(info.value)
    out = tmp_path / "results"
    rc, text, err = cli("sweep", path, "--out", str(out), "--quiet", "--chunk", "8")   # asked for: refused
    _one_error_line(rc, text, err, path, "grid.resolution", "GB of memory", "--chunk")
    assert not out.exists()


def test_default_sweep_chunk_shrinks_to_fit_the_memory(tmp_path, monkeypatch):
    """Without --chunk a sweep takes the largest batch whose finest grids fit (the same worst case as
    the refusal above), never fewer than one point; with ample memory the default."""
    import cagejax.config as config
    from cagejax.config import check_sweep_memory, fitting_chunk, load_sweep
    from cagejax.sweeps import DEFAULT_CHUNK
    _many_cores(monkeypatch)
    scene, spec, _ = load_sweep(write(tmp_path, dict(SWEEP, grid=MEMORY_GRID)))
    monkeypatch.setattr(config, "available_memory", lambda: 300_000_000)
    chunk = fitting_chunk(scene, spec, DEFAULT_CHUNK)
    assert chunk == 1
    check_sweep_memory("x.yaml", scene, spec, chunk)                 # fits
    with pytest.raises(ConfigError):
        check_sweep_memory("x.yaml", scene, spec, chunk + 1)         # the next larger batch does not
    monkeypatch.setattr(config, "available_memory", lambda: 1 << 50)
    assert fitting_chunk(scene, spec, DEFAULT_CHUNK) == min(DEFAULT_CHUNK, spec.size)
