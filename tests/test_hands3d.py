"""The 3D hand families (finger_hand, u_gripper, primitives) and the 2D primitives hand: geometry as
functions of the parameters, validation errors naming the key, traceability by jit/vmap."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cagejax.geometry import Parts
from cagejax.hands.primitives import Primitives
from cagejax.hands3d import HANDS_3D, FingerHand, Primitives3D, UGripper
from cagejax.spec import ParamError, coerce_params


def _quat_z(angle):
    return jnp.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def _points(n, lo, hi, seed=0):
    return jnp.asarray(np.random.default_rng(seed).uniform(lo, hi, (n, 3)), jnp.float32)


def _finger(**kw):
    return FingerHand.from_params({"theta1": 0.0, "theta2": 0.0, **kw})


# --- finger_hand ---------------------------------------------------------------------------------

@pytest.mark.parametrize("fingers", [2, 3])
def test_finger_hand_part_counts(fingers):
    h = _finger(fingers=fingers)
    assert h.rigid_parts().counts == {"boxes": 3 * fingers, "spheres": 0, "capsules": 0, "cylinders": 1, "tori": 0}
    soft = h.soft_parts()
    assert soft.counts["cylinders"] == 3 * fingers + 1 and soft.count == 3 * fingers + 1
    assert np.asarray(soft.cylinder_active).tolist() == [True] * 3 * fingers + [False]   # no palm pad by default
    assert np.asarray(_finger(fingers=fingers, soft_radius=0.0, palm_pad_thickness=0.003).soft_parts().cylinder_active).tolist() \
        == [False] * 3 * fingers + [True]


def test_straight_fingers_stand_upright_and_never_cage():
    """theta1 = theta2 = 0: every tip is directly above its base, every link box is upright, and the
    distance to the hand never decreases as a point above the palm rises (so nothing above is caged)."""
    h = _finger()
    starts, ends = h.link_axes()
    base = np.asarray(starts[:, 0])
    np.testing.assert_allclose(np.asarray(ends[:, 2, :2]), base[:, :2], atol=1e-7)
    np.testing.assert_allclose(np.asarray(ends[:, 2, 2]), 0.045 + 0.045 + 0.035, rtol=1e-6)
    np.testing.assert_allclose(np.hypot(base[:, 0], base[:, 1]), 0.04, rtol=1e-6)
    boxes = np.asarray(h.rigid_parts().boxes)
    np.testing.assert_allclose(boxes[:, 7:9], 0.0, atol=1e-7)       # quaternion about z only: upright
    for parts in (h.rigid_parts(), h.soft_parts()):
        p = _points(4000, (-0.08, -0.08, 0.0), (0.08, 0.08, 0.15))
        d0, d1 = parts.sdf(p), parts.sdf(p + jnp.array([0.0, 0.0, 0.004]))
        outside = np.asarray(d0) > 0
        assert outside.sum() > 2000
        assert np.all(np.asarray(d1)[outside] >= np.asarray(d0)[outside] - 1e-6)
    # a curled hand breaks this (the check above can fail): some point under a fingertip gets closer
    curled = _finger(theta1=0.6, theta2=0.6).rigid_parts()
    p = _points(4000, (-0.08, -0.08, 0.0), (0.08, 0.08, 0.15))
    d0, d1 = curled.sdf(p), curled.sdf(p + jnp.array([0.0, 0.0, 0.004]))
    assert np.any((np.asarray(d0) > 0) & (np.asarray(d1) < np.asarray(d0) - 1e-3))


def test_curling_moves_the_tips_towards_the_axis():
    def tip_radius(t1, t2):
        """Signed radial coordinate of the tips along their fingers' e_r (negative: past the axis)."""
        tips = np.asarray(_finger(theta1=t1, theta2=t2).link_axes()[1][:, 2])
        phi = 2 * np.pi * np.arange(3) / 3
        r = tips[:, 0] * np.cos(phi) + tips[:, 1] * np.sin(phi)
        np.testing.assert_allclose(r, r[0], rtol=1e-5)                 # every finger alike
        np.testing.assert_allclose(tips[:, 0] * np.sin(phi) - tips[:, 1] * np.cos(phi), 0, atol=1e-7)   # in its plane
        return r[0]

    r1 = [tip_radius(t, 0.0) for t in (0.0, 0.2, 0.4, 0.6, 1.0)]
    r2 = [tip_radius(0.3, t) for t in (0.0, 0.3, 0.6, 0.9, 1.5)]
    assert np.all(np.diff(r1) < 0) and np.all(np.diff(r2) < 0)
    assert tip_radius(-0.3, 0.0) > 0.04                                  # negative angles open the hand
    # link 1 stays put; joint 1 sits on top of it
    starts, _ = _finger(theta1=0.7, theta2=0.2).link_axes()
    np.testing.assert_allclose(np.asarray(starts[:, 1, 2]), 0.045, rtol=1e-6)


def test_link_boxes_follow_the_links():
    """Each link box is centred on its link's centre line, its local z axis along the link, its local y
    axis tangent to the base circle (the joint axis)."""
    from cagejax.geometry.sdf3d import quat_to_matrix
    h = _finger(theta1=0.5, theta2=0.8, fingers=3)
    starts, ends = h.link_axes()
    boxes = np.asarray(h.rigid_parts().boxes).reshape(3, 3, 10)
    np.testing.assert_allclose(boxes[..., :3], np.asarray((starts + ends) / 2), atol=1e-7)
    rot = np.asarray(quat_to_matrix(jnp.asarray(boxes[..., 6:10])))
    d = np.asarray(ends - starts)
    np.testing.assert_allclose(rot[..., :, 2], d / np.linalg.norm(d, axis=-1, keepdims=True), atol=1e-6)
    phi = 2 * np.pi * np.arange(3) / 3
    tangent = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], -1)
    np.testing.assert_allclose(rot[..., :, 1], np.broadcast_to(tangent[:, None], (3, 3, 3)), atol=1e-6)
    np.testing.assert_allclose(boxes[..., 3:6], np.broadcast_to([[0.01, 0.01, 0.0225], [0.01, 0.01, 0.0225],
                                                                 [0.01, 0.01, 0.0175]], (3, 3, 3)), rtol=1e-6)


@pytest.mark.parametrize("fingers", [2, 3])
def test_finger_hand_circular_symmetry(fingers):
    h = _finger(fingers=fingers, theta1=0.5, theta2=0.7)
    p = _points(3000, -0.1, 0.15, seed=fingers)
    for parts in (h.rigid_parts(), h.soft_parts()):
        ref = np.asarray(parts.sdf(p))
        turned = parts.transformed(jnp.zeros(3), _quat_z(2 * np.pi / fingers))
        np.testing.assert_allclose(np.asarray(turned.sdf(p)), ref, atol=2e-6)
        other = parts.transformed(jnp.zeros(3), _quat_z(np.pi / (2 * fingers)))   # not a symmetry
        assert np.max(np.abs(np.asarray(other.sdf(p)) - ref)) > 1e-3


def test_finger_hand_validation_names_the_key():
    cases = [({"fingers": 4}, "hand.params.fingers"), ({"theta1": 3.5}, "hand.params.theta1"),
             ({"theta2": -1.7}, "hand.params.theta2"), ({"palm_radius": 0.04}, "hand.params.palm_radius"),
             ({"link_lengths": [0.04, 0.04]}, "hand.params.link_lengths"),
             ({"link_lengths": [0.04, -0.01, 0.03]}, "hand.params.link_lengths"),
             ({"palm_pad_thickness": 0.05}, "hand.params.palm_pad_thickness"),
             ({"soft_radius": -0.001}, "hand.params.soft_radius")]
    for extra, key in cases:
        with pytest.raises(ParamError) as e:
            FingerHand.from_params({"theta1": 0.0, "theta2": 0.0, **extra}, prefix="hand.params.")
        assert e.value.key == key, (extra, e.value)
    with pytest.raises(ParamError) as e:
        FingerHand.from_params({"theta2": 0.0}, prefix="hand.params.")
    assert e.value.key == "hand.params.theta1"
    _finger(theta1=math.pi, theta2=-math.pi / 2)          # the ends of the range are allowed


def test_finger_hand_params_round_trip():
    h = _finger(theta1=0.3, theta2=0.25, link_lengths=[0.05, 0.04, 0.03], fingers=2)
    again = FingerHand.from_params(h.params())
    assert again.params() == h.params() and h.params()["link_lengths"] == [0.05, 0.04, 0.03]
    assert h.sweepable_paths()[:2] == ["theta1", "theta2"] and "link_lengths" not in h.sweepable_paths()


def test_finger_hand_vmap_over_theta1():
    base = coerce_params(FingerHand.PARAMS, {"theta1": 0.0, "theta2": 0.4})
    thetas = jnp.linspace(-0.5, 1.5, 5)

    @jax.jit
    def boxes(t):
        return jax.vmap(lambda x: FingerHand.build(**{**base, "theta1": x}).rigid_parts().boxes)(t)

    out = np.asarray(boxes(thetas))
    assert out.shape == (5, 9, 10) and np.all(np.isfinite(out))
    for i, t in enumerate(np.asarray(thetas)):
        np.testing.assert_allclose(out[i], np.asarray(_finger(theta1=float(t), theta2=0.4).rigid_parts().boxes),
                                   atol=1e-6)
    # a batch of hands (the sweep's stacking) through vmap gives the same soft parts
    hands = [_finger(theta1=float(t), theta2=0.4) for t in np.asarray(thetas)]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *hands)
    soft = jax.vmap(lambda h: h.soft_parts().cylinders)(stacked)
    np.testing.assert_allclose(np.asarray(soft[3]), np.asarray(hands[3].soft_parts().cylinders), atol=1e-7)


# --- u_gripper -----------------------------------------------------------------------------------

@pytest.mark.parametrize("fingers,cylinders", [(2, 6), (4, 8)])
def test_u_gripper_part_counts(fingers, cylinders):
    u = UGripper.from_params({"width": 0.06, "fingers": fingers})
    assert u.rigid_parts().counts == {"boxes": 1, "spheres": 0, "capsules": 2, "cylinders": cylinders, "tori": 0}
    soft = u.soft_parts()
    assert soft.counts == {"boxes": 0, "spheres": 0, "capsules": 2, "cylinders": cylinders, "tori": 0}
    assert bool(jnp.all(soft.active()))
    assert not bool(jnp.any(UGripper.from_params({"width": 0.06, "soft_radius": 0.0}).soft_parts().active()))


def test_u_gripper_prongs_point_inwards_and_gaps():
    w, L, u2, p, r = 0.06, 0.08, 0.02, 0.015, 0.004
    hand = UGripper.from_params({"width": w})
    rigid = hand.rigid_parts()
    prongs = np.asarray(rigid.cylinders[2:6])
    assert np.all(np.abs(prongs[:, 3]) < np.abs(prongs[:, 0]))                 # tips nearer x = 0
    np.testing.assert_allclose(np.abs(prongs[:, 3]), w / 2 - p, rtol=1e-6)
    np.testing.assert_allclose(np.abs(prongs[:, [1, 4]]), u2, rtol=1e-6)        # along x, at y = ±u_span/2
    np.testing.assert_allclose(prongs[:, [2, 5]], -L, rtol=1e-6)                # in the U's plane
    sdf = lambda *q: float(rigid.sdf(jnp.array(q, jnp.float32)))
    # the gap between the prong tips (face to face) is width - 2 prong_length; between stems width - 2 r
    assert sdf(0.0, u2, -L) == pytest.approx(w / 2 - p, abs=1e-6)
    assert sdf(0.0, 0.0, -L / 2) == pytest.approx(w / 2 - r, abs=1e-6)
    # the U's prongs are u_span - 2 r apart; the stem hangs from the palm's bottom face z = 0
    assert sdf(w / 2 - 0.75 * p, u2 - r - 0.001, -L) == pytest.approx(0.001, abs=1e-6)
    assert sdf(w / 2 - 0.75 * p, 0.0, -L) == pytest.approx(0.75 * p - r, abs=1e-6)    # the bar's face
    assert sdf(0.0, 0.0, -0.001) == pytest.approx(0.001, abs=1e-6)
    # no gaps where links meet: the outer side of each U corner is filled by the bar's end ball
    for s in (1, -1):
        for t in (1, -1):
            corner = np.array([s * w / 2, t * u2, -L]) + 0.95 * r * np.array([s, t, 0]) / math.sqrt(2)
            assert sdf(*corner) < 0
        assert sdf(s * w / 2, 0.0, -L) < -0.99 * r                               # stem foot inside the bar
    # soft rods are coaxial: the same gap at the tips, the stems' foam surfaces width - 2 soft_radius apart
    soft = hand.soft_parts()
    assert float(soft.sdf(jnp.array([0.0, u2, -L]))) == pytest.approx(w / 2 - p, abs=1e-6)
    assert float(soft.sdf(jnp.array([0.0, 0.0, -L / 2]))) == pytest.approx(w / 2 - 0.007, abs=1e-6)


def test_u_gripper_is_mirror_symmetric_and_side_fingers():
    u = UGripper.from_params({"width": 0.05, "fingers": 4, "side_offset": 0.025})
    p = _points(3000, (-0.06, -0.06, -0.1), (0.06, 0.06, 0.02))
    for parts in (u.rigid_parts(), u.soft_parts()):
        ref = np.asarray(parts.sdf(p))
        np.testing.assert_allclose(np.asarray(parts.transformed(jnp.zeros(3), _quat_z(np.pi)).sdf(p)), ref, atol=2e-6)
    side = np.asarray(u.rigid_parts().cylinders[6:8])
    np.testing.assert_allclose(side[:, :6], [[0, -0.025, 0, 0, -0.025, -0.08], [0, 0.025, 0, 0, 0.025, -0.08]],
                               atol=1e-7)


def test_u_gripper_validation_names_the_key():
    cases = [({"fingers": 3}, "hand.params.fingers"), ({"prong_length": 0.03}, "hand.params.prong_length"),
             ({"link_radius": 0.03}, "hand.params.link_radius"), ({"u_span": 0.008}, "hand.params.u_span"),
             ({"soft_radius": 0.031}, "hand.params.soft_radius"),
             ({"fingers": 4, "side_offset": 0.003}, "hand.params.side_offset"), ({"width": 0}, "hand.params.width")]
    for extra, key in cases:
        with pytest.raises(ParamError) as e:
            UGripper.from_params({"width": 0.06, **extra}, prefix="hand.params.")
        assert e.value.key == key, (extra, e.value)


def test_u_gripper_vmap_over_width():
    base = coerce_params(UGripper.PARAMS, {"width": 0.06, "fingers": 4})
    widths = jnp.linspace(0.04, 0.08, 3)
    f = jax.jit(jax.vmap(lambda w: UGripper.build(**{**base, "width": w}).rigid_parts().cylinders))
    out = np.asarray(f(widths))
    assert out.shape == (3, 8, 7) and np.all(np.isfinite(out))
    np.testing.assert_allclose(out[:, 0, 0], np.asarray(widths) / 2, rtol=1e-6)


# --- primitives (3D) -----------------------------------------------------------------------------

def _shell_with_hole(A=0.03, w=0.004, a=0.022, s=0.0):
    """A cubic shell of rigid plates (inner half-size A, wall w) with a square hole of side
    a in the +z wall, optionally lined with soft plates s thick."""
    m = A + w / 2                      # wall mid-plane
    h = A + w                          # outer half-size
    rigid = [{"box": {"center": [0, 0, -m], "half_size": [h, h, w / 2]}}]
    for axis in (0, 1):
        for sign in (1, -1):
            c, hs = [0.0, 0.0, 0.0], [h, h, h]
            c[axis], hs[axis] = sign * m, w / 2
            rigid.append({"box": {"center": c, "half_size": hs}})
    f = (h - a / 2) / 2                # frame around the hole: four plates
    rigid += [{"box": {"center": [sx * (a / 2 + f), 0, m], "half_size": [f, h, w / 2]}} for sx in (1, -1)]
    rigid += [{"box": {"center": [0, sy * (a / 2 + f), m], "half_size": [a / 2, f, w / 2]}} for sy in (1, -1)]
    soft = [{"box": {"center": [0, 0, -(A - s / 2)], "half_size": [A, A, s / 2]}}] if s else []
    return {"rigid": rigid, "soft": soft}


def _birdcage(n=3, rho=0.05, r=0.01, s=0.005, H=0.06):
    """Vertical capsules on a circle between two plates H apart (a disc-robot cage lifted to 3D)."""
    rigid = [{"cylinder": {"from": [0, 0, z], "to": [0, 0, z + dz], "radius": rho + 2 * r}}
             for z, dz in ((-H / 2, -0.005), (H / 2, 0.005))]
    posts = [[rho * math.cos(2 * math.pi * i / n + math.pi / 2), rho * math.sin(2 * math.pi * i / n + math.pi / 2)]
             for i in range(n)]
    rigid += [{"capsule": {"from": [x, y, -H / 2], "to": [x, y, H / 2], "radius": r}} for x, y in posts]
    soft = [{"capsule": {"from": [x, y, -H / 2], "to": [x, y, H / 2], "radius": r + s}} for x, y in posts]
    return {"rigid": rigid, "soft": soft}


def test_primitives_shell_with_hole():
    A, w, a = 0.03, 0.004, 0.022
    hand = Primitives3D.from_params(_shell_with_hole(A, w, a, s=0.02))
    rigid = hand.rigid_parts()
    assert rigid.counts["boxes"] == 9 and hand.soft_parts().counts["boxes"] == 1
    sdf = lambda *q: float(rigid.sdf(jnp.array(q, jnp.float32)))
    assert sdf(0, 0, 0) == pytest.approx(A, abs=1e-6)
    assert sdf(0, 0, A + w / 2) == pytest.approx(a / 2, abs=1e-6)              # the hole, centre of the wall
    assert sdf(0.6 * A, 0, A + w / 2) < 0 and sdf(0, -0.6 * A, A + w / 2) < 0  # the frame around it
    for q in ([0, 0, -A - w / 2], [A + w / 2, 0, 0], [0, -A - w / 2, 0], [A + w / 2, A + w / 2, A + w / 2]):
        assert sdf(*q) < 0                                                    # closed elsewhere, corners too
    assert float(hand.soft_parts().sdf(jnp.array([0.0, 0.0, 0.0]))) == pytest.approx(A - 0.02, abs=1e-6)


def test_primitives_birdcage():
    rho, r, s, H = 0.05, 0.01, 0.005, 0.06
    hand = Primitives3D.from_params(_birdcage(3, rho, r, s, H))
    rigid, soft = hand.rigid_parts(), hand.soft_parts()
    assert rigid.counts["capsules"] == 3 and rigid.counts["cylinders"] == 2 and soft.counts["capsules"] == 3
    for z in (-0.01, 0.0, 0.01):      # in the slab, the sphere sees the 2D disc robots' geometry
        assert float(rigid.sdf(jnp.array([0.0, 0.0, z]))) == pytest.approx(min(rho - r, H / 2 - abs(z)), abs=1e-6)
        assert float(soft.sdf(jnp.array([0.0, 0.0, z]))) == pytest.approx(rho - r - s, abs=1e-6)
    # in its mid-plane the cage is the 2D disc-robot formation (same radii, spread and phase)
    from cagejax.hands import HANDS
    robots = HANDS["disc_robots"].from_params({"count": 3, "robot_radius": r, "soft_thickness": s, "spread": rho})
    xy = np.random.default_rng(5).uniform(-0.07, 0.07, (3000, 2))
    p3 = jnp.asarray(np.concatenate([xy, np.zeros((3000, 1))], 1), jnp.float32)
    for parts3, parts2 in ((rigid, robots.rigid_parts()), (soft, robots.soft_parts())):
        flat = np.asarray(parts2.sdf(jnp.asarray(xy, jnp.float32)))
        near = flat < H / 2 - 1e-4                # where the plates are farther than the posts
        assert near.mean() > 0.5
        np.testing.assert_allclose(np.asarray(parts3.sdf(p3))[near], flat[near], atol=1e-6)


def test_primitives_params_round_trip_and_sweep_paths():
    cfg = {"rigid": [{"box": {"center": [0, 0, 0], "half_size": [0.01, 0.02, 0.03], "quat": [0, 0, 0, 1]}},
                     {"torus": {"center": [0, 0, 0.1], "axis": [0, 0, 2], "major_radius": 0.03, "minor_radius": 0.005}}],
           "soft": [{"sphere": {"center": [0.01, 0, 0], "radius": 0.02}}]}
    hand = Primitives3D.from_params(cfg)
    assert hand.params() == {"rigid": [{"box": {"center": [0.0, 0.0, 0.0], "half_size": [0.01, 0.02, 0.03],
                                                "quat": [0.0, 0.0, 0.0, 1.0]}},
                                       {"torus": {"center": [0.0, 0.0, 0.1], "axis": [0.0, 0.0, 2.0],
                                                  "major_radius": 0.03, "minor_radius": 0.005}}],
                             "soft": [{"sphere": {"center": [0.01, 0.0, 0.0], "radius": 0.02}}]}
    np.testing.assert_allclose(np.asarray(hand.rigid_parts().tori[0, 3:6]), [0, 0, 1])    # axis normalised
    paths = hand.sweepable_paths()
    assert len(paths) == 10 + 8 + 4 and paths[:2] == ["rigid.0.box.center.0", "rigid.0.box.center.1"]
    assert "rigid.1.torus.minor_radius" in paths and paths[-1] == "soft.0.sphere.radius"
    # the sweep's replacement: params() plus one dotted key
    swept = Primitives3D.from_params({**hand.params(), "rigid.1.torus.minor_radius": 0.008})
    assert float(swept.rigid_parts().tori[0, 7]) == pytest.approx(0.008)
    assert hand.value("rigid.1.torus.minor_radius") == 0.005 and hand.value("soft") == hand.params()["soft"]
    moved = hand.with_value("soft.0.sphere.center.2", 0.05)
    np.testing.assert_allclose(np.asarray(moved.soft_parts().spheres[0]), [0.01, 0, 0.05, 0.02], rtol=1e-6)
    assert jax.tree_util.tree_structure(moved) == jax.tree_util.tree_structure(hand)   # stackable by a sweep
    with pytest.raises(ParamError) as e:
        hand.with_value("rigid.1.torus.minor_radius", -0.01, prefix="hand.params.")
    assert e.value.key == "hand.params.rigid.1.torus.minor_radius"


@pytest.mark.parametrize("params,key,text", [
    ({"rigid": [{"sphere": {"center": [0, 0, 0], "radius": 0.01}}] * 3
      + [{"capsule": {"from": [0, 0, 0], "to": [0, 0, 1], "radius": -0.01}}]}, "rigid.3.capsule.radius", ">= 0"),
    ({"rigid": [{"box": {"center": [0, 0, 0], "half_size": [1, 1, 1], "quat": [0, 0, 0, 0]}}]}, "rigid.0.box.quat",
     "unit quaternion"),
    ({"soft": [{"box": {"center": [0, 0, 0], "half_size": [1, 1, 1], "quat": [1, 1, 0, 0]}}]}, "soft.0.box.quat",
     "unit quaternion"),
    ({"rigid": [{"torus": {"center": [0, 0, 0], "axis": [0, 0, 0], "major_radius": 1, "minor_radius": 0.1}}]},
     "rigid.0.torus.axis", "non-zero"),
    ({"rigid": [{"torus": {"center": [0, 0, 0], "axis": [0, 0, 1], "major_radius": 0, "minor_radius": 0.1}}]},
     "rigid.0.torus.major_radius", "positive"),
    ({"rigid": [{"cylinder": {"from": [0, 0, 0], "to": [0, 0, 0], "radius": 0.1}}]}, "rigid.0.cylinder.to", "differ"),
    ({"rigid": [{"cone": {"center": [0, 0, 0]}}]}, "rigid.0", "one-key mapping"),
    ({"rigid": [{"sphere": {"center": [0, 0, 0], "radius": 1}, "box": {}}]}, "rigid.0", "one-key mapping"),
    ({"rigid": [{"sphere": {"centre": [0, 0, 0], "radius": 1}}]}, "rigid.0.sphere.centre", "allowed: center, radius"),
    ({"rigid": [{"sphere": {"radius": 1}}]}, "rigid.0.sphere.center", "required"),
    ({"rigid": [{"sphere": {"center": [0, 0], "radius": 1}}]}, "rigid.0.sphere.center", "list of 3"),
    ({"rigid": [{"sphere": {"center": [0, 0, "x"], "radius": 1}}]}, "rigid.0.sphere.center", "list of 3"),
    ({"rigid": {"sphere": {}}}, "rigid", "list of primitives"),
    ({"hard": []}, "hard", "unknown parameter"),
    ({"rigid": [{"sphere": {"center": [0, 0, 0], "radius": 1}}], "rigid.0.sphere.radius.0": 2},
     "rigid.0.sphere.radius.0", "not a number inside"),
    ({"rigid": [{"sphere": {"center": [0, 0, 0], "radius": 1}}], "rigid.1.sphere.radius": 2},
     "rigid.1.sphere.radius", "not a number inside"),
    ({"rigid": [{"sphere": {"center": [0, 0, 0], "radius": 1}}], "rigid.0.sphere.center.1": -1.5},
     None, None),
])
def test_primitives_validation_names_the_dotted_key(params, key, text):
    if key is None:              # a valid override, for contrast
        hand = Primitives3D.from_params(params, prefix="hand.params.")
        assert float(hand.rigid_parts().spheres[0, 1]) == -1.5
        return
    with pytest.raises(ParamError) as e:
        Primitives3D.from_params(params, prefix="hand.params.")
    assert e.value.key == "hand.params." + key and text in e.value.allowed, e.value


def test_primitives_near_unit_quaternion_is_normalised():
    half = [0.7071, 0, 0, 0.7071]             # 90 degrees about z, as a config writes it
    hand = Primitives3D.from_params({"rigid": [{"box": {"center": [0, 0, 0], "half_size": [0.03, 0.01, 0.01],
                                                        "quat": half}}]})
    q = np.asarray(hand.rigid_parts().boxes[0, 6:10])
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-6)
    assert float(hand.rigid_parts().sdf(jnp.array([0.0, 0.025, 0.0]))) < 0     # long side now along y
    assert float(hand.rigid_parts().sdf(jnp.array([0.025, 0.0, 0.0]))) > 0


def test_primitives_vmap_over_a_value():
    hand = Primitives3D.from_params(_birdcage())
    i = hand.sweepable_paths().index("rigid.4.capsule.radius")   # post 2 (after the two plates)
    radii = jnp.array([0.005, 0.01, 0.02])
    batch = jax.vmap(lambda r: Primitives3D(values=hand.values.at[i].set(r), structure=hand.structure)
                     .rigid_parts().sdf(jnp.asarray(hand.rigid_parts().capsules[2, :3]).at[2].set(0.0) / 2))(radii)
    np.testing.assert_allclose(np.asarray(batch), [0.02, 0.015, 0.005], atol=1e-6)   # half-way to post 2


SMOKE = {"finger_hand": {"theta1": 0.4, "theta2": 0.6}, "u_gripper": {"width": 0.05, "fingers": 4},
         "primitives": {"rigid": [{"box": {"center": [0, 0, 0], "half_size": [0.01, 0.01, 0.01]}},
                                  {"sphere": {"center": [0, 0, 0.02], "radius": 0.01}},
                                  {"capsule": {"from": [0, 0, 0], "to": [0.02, 0, 0], "radius": 0.003}},
                                  {"cylinder": {"from": [0, 0, 0], "to": [0, 0.02, 0], "radius": 0.003}},
                                  {"torus": {"center": [0, 0, 0.05], "axis": [1, 0, 0], "major_radius": 0.02,
                                             "minor_radius": 0.004}}],
                        "soft": [{"sphere": {"center": [0, 0, 0.02], "radius": 0.012}}]}}


@pytest.mark.parametrize("name", sorted(HANDS_3D))
def test_every_registered_hand_jits_to_finite_parts(name):
    cls = HANDS_3D[name]
    assert cls.name == name and cls.DIMENSION == 3 and set(HANDS_3D) == set(SMOKE)
    hand = cls.from_params(SMOKE[name])
    rigid, soft = jax.jit(lambda h: (h.rigid_parts(), h.soft_parts()))(hand)
    for parts in (rigid, soft):
        assert np.all(np.isfinite(np.asarray(parts.reference_points())))
        assert np.isfinite(float(parts.sdf(jnp.array([0.3, 0.3, 0.3]))))     # some part is active
    assert bool(jnp.all(rigid.active()))


# --- primitives (2D) -----------------------------------------------------------------------------

def _capsule_2d(p, a, b, r):
    ab, ap = b - a, p - a
    t = np.clip((ap @ ab) / max(ab @ ab, 1e-30), 0, 1)[:, None]
    return np.linalg.norm(ap - t * ab, axis=1) - r


def test_primitives_2d_axis_aligned_capsule_is_exact():
    hand = Primitives.from_params({"rigid": [{"capsule": {"from": [-0.02, 0.01], "to": [0.03, 0.01], "radius": 0.005}},
                                             {"capsule": {"from": [0.0, -0.04], "to": [0.0, -0.01], "radius": 0.004}}],
                                   "soft": [{"disc": {"center": [0, 0], "radius": 0.01}},
                                            {"box": {"center": [0, 0.05], "half_size": [0.02, 0.01],
                                                     "angle": math.pi / 2}}]})
    rigid = hand.rigid_parts()
    assert rigid.boxes.shape == (2, 4) and rigid.discs.shape == (4, 3)
    p = np.random.default_rng(3).uniform(-0.06, 0.06, (4000, 2))
    exact = np.minimum(_capsule_2d(p, np.array([-0.02, 0.01]), np.array([0.03, 0.01]), 0.005),
                       _capsule_2d(p, np.array([0.0, -0.04]), np.array([0.0, -0.01]), 0.004))
    got = np.asarray(rigid.sdf(jnp.asarray(p, jnp.float32)))
    np.testing.assert_array_equal(got < 0, exact < 0)                     # the same set
    out = exact > 0
    np.testing.assert_allclose(got[out], exact[out], atol=2e-7)           # exact outside
    soft = hand.soft_parts()
    np.testing.assert_allclose(np.asarray(soft.boxes[0]), [0, 0.05, 0.01, 0.02], rtol=1e-6)   # turned box
    # a point capsule is one disc (the box drops out)
    dot = Primitives.from_params({"rigid": [{"capsule": {"from": [0.01, 0.0], "to": [0.01, 0.0], "radius": 0.003}}]})
    assert np.asarray(dot.rigid_parts().active()).tolist() == [False, True, True]
    assert Primitives.from_params(hand.params()).params() == hand.params()
    assert "rigid.1.capsule.radius" in hand.sweepable_paths()


@pytest.mark.parametrize("entry,key", [
    ({"capsule": {"from": [0, 0], "to": [0.01, 0.02], "radius": 0.005}}, "rigid.0.capsule.to"),
    ({"box": {"center": [0, 0], "half_size": [0.01, 0.02], "angle": 0.3}}, "rigid.0.box.angle"),
    ({"disc": {"center": [0, 0, 0], "radius": 0.01}}, "rigid.0.disc.center"),
    ({"sphere": {"center": [0, 0], "radius": 0.01}}, "rigid.0"),
])
def test_primitives_2d_validation(entry, key):
    with pytest.raises(ParamError) as e:
        Primitives.from_params({"rigid": [entry]}, prefix="hand.params.")
    assert e.value.key == "hand.params." + key


def test_primitives_2d_traceable():
    hand = Primitives.from_params({"rigid": [{"capsule": {"from": [0.0, 0.0], "to": [0.0, 0.02], "radius": 0.005}}]})
    i = hand.sweepable_paths().index("rigid.0.capsule.radius")
    f = jax.jit(jax.vmap(lambda r: Primitives(values=hand.values.at[i].set(r), structure=hand.structure)
                         .rigid_parts().boxes))
    np.testing.assert_allclose(np.asarray(f(jnp.array([0.001, 0.004])))[:, 0], [[0, 0.01, 0.001, 0.01],
                                                                                 [0, 0.01, 0.004, 0.01]], atol=1e-7)
    assert isinstance(hand.rigid_parts(), Parts)


def test_primitives_2d_copy_of_a_gripper_checks_alike():
    """The engine takes a primitives hand like any family: a copy of the parallel gripper's parts gives
    the gripper's verdict and measures."""
    from cagejax import GridSpec, Scene, check
    from cagejax.hands import HANDS
    from cagejax.shapes import SHAPES
    gripper = HANDS["parallel_gripper"].from_params({"width": 0.045})

    def rows(parts):
        return [{"box": {"center": [float(b[0]), float(b[1])], "half_size": [float(b[2]), float(b[3])]}}
                for b, on in zip(np.asarray(parts.boxes), np.asarray(parts.box_active)) if on]

    copy = Primitives.from_params({"rigid": rows(gripper.rigid_parts()), "soft": rows(gripper.soft_parts())})
    grid = GridSpec(resolution=(32, 32, 16), coarse_levels=1, max_refinements=2)
    disc = SHAPES["disc"].from_params({"radius": 0.02})
    a, b = (check(Scene(shape=disc, pose=(0.0, 0.027, 0.0), hand=h, grid=grid)) for h in (gripper, copy))
    assert a.verdict == b.verdict
    assert (a.escape_clearance, a.deformation_depth) == (b.escape_clearance, b.deformation_depth)
