"""3D drawings (cagejax.plot3d): surfaces on the geometry, one collection per part and per object pose,
PNG output."""

from __future__ import annotations

import math

import jax.numpy as jnp
import matplotlib
import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure

from cagejax.hands3d import HANDS_3D
from cagejax.plot import OBJECT
from cagejax.plot3d import (MM, active_rows, draw_pose_sequence_3d, draw_scene_3d, object_points,
                            part_quads, quat_matrix, shape_quads)
from cagejax.shapes3d import SHAPES_3D
from examples3d import SHAPES    # the tests folder is on sys.path

matplotlib.use("Agg")

HANDS = {"finger_hand": {"theta1": 0.5, "theta2": 0.7, "fingers": 2},
         "u_gripper": {"width": 0.05, "fingers": 4},
         "primitives": {"rigid": [{"box": {"center": [0, 0, -0.05], "half_size": [0.05, 0.05, 0.01],
                                           "quat": [0.9659258, 0, 0, 0.2588190]}},
                                  {"sphere": {"center": [0, 0.06, 0], "radius": 0.01}},
                                  {"capsule": {"from": [0, -0.06, 0], "to": [0.01, -0.06, 0.04], "radius": 0.006}},
                                  {"cylinder": {"from": [0.06, 0, 0], "to": [0.06, 0.02, 0.05], "radius": 0.01}},
                                  {"torus": {"center": [0, 0, 0.06], "axis": [1, 0, 1], "major_radius": 0.03,
                                             "minor_radius": 0.004}}],
                        "soft": [{"box": {"center": [0, 0, -0.035], "half_size": [0.04, 0.04, 0.005]}},
                                 {"sphere": {"center": [0, 0.06, 0], "radius": 0.013}}]}}
QUAT = np.array([0.9, 0.3, -0.2, 0.25]) / np.linalg.norm([0.9, 0.3, -0.2, 0.25])


def _parts_count(hand):
    return len(active_rows(hand.rigid_parts())) + len(active_rows(hand.soft_parts()))


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_shape_surface_lies_on_the_shape(name):
    """Every vertex of a shape's drawn surface is on its boundary (|SDF| ~ 0) and the surface spans its
    bounding box."""
    assert set(SHAPES) == set(SHAPES_3D)
    shape = SHAPES_3D[name].from_params(SHAPES[name])
    v = shape_quads(shape).reshape(-1, 3)
    sdf = np.asarray(shape.sdf(jnp.asarray(v, jnp.float32)))
    assert np.abs(sdf).max() < 2e-6 if shape.SDF_KIND != "bound" else sdf.max() < 2e-6
    if shape.SDF_KIND == "bound":                        # the ellipsoid: exactly on (x/a)²+(y/b)²+(z/c)²=1
        r = np.asarray(shape.radii, np.float64)
        np.testing.assert_allclose(np.sum((v / r) ** 2, -1), 1.0, atol=1e-9)
    np.testing.assert_allclose([v.min(0), v.max(0)], shape.bounds(), atol=1e-6)
    pos = np.array([0.01, -0.02, 0.03])                 # placed at a pose: back in the object frame, on it
    surface, placed = object_points(shape, pos, QUAT)
    assert surface
    local = (placed.reshape(-1, 3) - pos) @ quat_matrix(QUAT)
    np.testing.assert_allclose(local, v, atol=1e-12)


@pytest.mark.parametrize("name", sorted(HANDS))
def test_part_surfaces_lie_on_the_parts(name):
    hand = HANDS_3D[name].from_params(HANDS[name])
    for parts in (hand.rigid_parts(), hand.soft_parts()):
        rows = active_rows(parts)
        assert rows
        for kind, row in rows:
            v = part_quads(kind, row).reshape(-1, 3)
            each = np.asarray(parts.sdf_each(jnp.asarray(v, jnp.float32)))
            assert np.min(np.abs(each), -1).max() < 2e-6, kind     # on some part's surface


@pytest.mark.parametrize("hand_name", sorted(HANDS))
def test_scene_for_every_shape_and_hand(hand_name):
    hand = HANDS_3D[hand_name].from_params(HANDS[hand_name])
    n = _parts_count(hand)
    for name, params in SHAPES.items():
        shape = SHAPES_3D[name].from_params(params)
        ax = draw_scene_3d(shape, hand, [0.0, 0.0, 0.02], QUAT)
        assert len(ax.collections) == n + 1                    # one per hand part, one for the object
        assert ax.get_xlabel() == "x (mm)" and ax.get_zlabel() == "z (mm)"
        spans = np.array([np.ptp(ax.get_xlim3d()), np.ptp(ax.get_ylim3d()), np.ptp(ax.get_zlim3d())])
        np.testing.assert_allclose(spans, spans[0], rtol=1e-9)  # equal aspect


def test_pose_sequence_ghosts_and_path():
    hand = HANDS_3D["finger_hand"].from_params({"theta1": 0.6, "theta2": 0.9})
    torus = SHAPES_3D["torus"].from_params({"major_radius": 0.025, "minor_radius": 0.007})
    s = np.linspace(0, 1, 30)
    rows = np.array([[0, 0, 0.03 + 0.1 * t, math.cos(t), 0, math.sin(t), 0] for t in s])
    n = _parts_count(hand)
    for poses, ghosts, expect in ((rows, 4, 4), ([(r[:3], r[3:]) for r in rows], 3, 3), (rows[:2], 4, 1),
                                  (rows[:1], 4, 0)):
        ax = draw_pose_sequence_3d(torus, hand, poses, ghosts=ghosts)
        assert len(ax.collections) == n + 1 + expect
        assert len(ax.lines) == 1
        x, y, z = ax.lines[0].get_data_3d()
        np.testing.assert_allclose(np.stack([x, y, z], 1), np.asarray(rows[:len(x), :3]) * MM)
        assert len(x) == len(poses)
    with pytest.raises(ValueError):
        draw_pose_sequence_3d(torus, hand, [])


def _colour_fraction(img, hex_colour, tol=0.12):
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)]) / 255.0
    return float(np.mean(np.all(np.abs(img[..., :3] - rgb) < tol, -1)))


def test_png_of_a_finger_hand_and_a_u_gripper(tmp_path):
    """A three-finger hand around a cuboid and a U gripper around a dumbbell saved as PNG: the files
    are images with the object's blue in them, not blank."""
    fig = Figure(figsize=(10, 5))
    a1 = fig.add_subplot(1, 2, 1, projection="3d")
    a2 = fig.add_subplot(1, 2, 2, projection="3d")
    draw_scene_3d(SHAPES_3D["cuboid"].from_params({"size": [0.03, 0.03, 0.04]}),
                  HANDS_3D["finger_hand"].from_params({"theta1": 0.6, "theta2": 0.9}), [0, 0, 0.03], [1, 0, 0, 0],
                  ax=a1)
    draw_scene_3d(SHAPES_3D["dumbbell"].from_params({"ball_radius": 0.015, "bar_radius": 0.005, "bar_length": 0.06}),
                  HANDS_3D["u_gripper"].from_params({"width": 0.06}), [0, 0, -0.08],
                  [math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0], ax=a2)
    path = tmp_path / "scene3d.png"
    fig.savefig(path, dpi=60)
    img = matplotlib.image.imread(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and img.shape[0] == 300
    assert _colour_fraction(img, OBJECT, 0.2) > 0.002
    assert np.std(img[..., :3]) > 0.05
    fig = Figure(figsize=(5, 5))
    draw_pose_sequence_3d(SHAPES_3D["sphere"].from_params({"radius": 0.01}),
                          HANDS_3D["u_gripper"].from_params({"width": 0.06, "soft_radius": 0.0}),
                          np.array([[0, 0, -0.08 + 0.01 * k, 1, 0, 0, 0] for k in range(12)]),
                          ax=fig.add_subplot(projection="3d"))
    fig.savefig(tmp_path / "escape3d.png", dpi=60)
    assert (tmp_path / "escape3d.png").stat().st_size > 5000
