"""Physics against geometry on the mobile-robot scenes (classic MuJoCo, few environments): a certified
grasp never escapes in any test, and a certified ``not_caged`` spread lets the object escape in some
test. The protocol and its outcomes are described in docs/physics.md."""

import math

import pytest

from cagejax.caging import check
from cagejax.config import load_scene
from cagejax.sim import VerifySpec, confusion, verify

# config, a spread certified as grasp, a spread certified as not_caged (m), drop / push directions:
# fig3b's four robots face the rectangle's sides, so its gaps lie at 45° and need 8 directions
SCENES = [("configs/fig2_triangle_disc_robots.yaml", 0.30, 0.44, 4),
          ("configs/fig3a_ellipse_disc_robots.yaml", 0.376, 0.44, 4),
          ("configs/fig3b_rectangle_disc_robots.yaml", 0.34, 0.50, 8)]


@pytest.mark.parametrize("config,grasp_spread,open_spread,directions", SCENES)
def test_certified_grasp_never_escapes_and_not_caged_control_escapes(config, grasp_spread, open_spread, directions):
    grasp = load_scene(config, [f"hand.params.spread={grasp_spread}"])
    control = load_scene(config, [f"hand.params.spread={open_spread}"])
    assert check(grasp).verdict == "grasp"
    assert check(control).verdict == "not_caged"
    # every test (drop, push, shake, transport), one shake direction
    rows = verify([grasp, control], VerifySpec(backend="mujoco", directions=directions, shake_directions=1))
    mine = [r for r in rows if r["candidate"] == 0]
    assert {r["test"] for r in mine} == {"drop", "push", "shake", "transport"}
    assert not any(r["status"] in ("escaped", "unstable") for r in mine), \
        [(r["test"], r["direction"], r["status"], r["max_displacement"]) for r in mine]
    # the certified grasp stays well inside its cage: never beyond ten times the hold tolerance
    assert max(r["max_displacement"] for r in mine) < 10 * mine[0]["hold_distance"]
    theirs = [r for r in rows if r["candidate"] == 1]
    escaped = [r for r in theirs if r["status"] == "escaped"]
    assert escaped, [(r["test"], r["direction"], r["status"], r["max_displacement"]) for r in theirs]
    assert all(r["max_displacement"] > 0.1 and not math.isnan(r["escape_time"]) for r in escaped)
    c = confusion(["grasp", "not_caged"], rows)
    assert c["cage_agreement"] == 1.0 and c["caged_escaped"] == 0 and c["not_caged_escaped"] == 1
