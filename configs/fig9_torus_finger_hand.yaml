name: fig9_torus_finger_hand
description: >
  A ring (torus 65 mm across, tube 16 mm thick, hole 33 mm) threaded over the first link of one finger
  of the two-finger hand (20 x 20 mm links, whose edges lie 14.1 mm from the link's axis, covered by a
  foam cylinder 18 mm in radius) and resting 1.5 mm above the palm. The hole (16.5 mm in radius) is
  2.4 mm clear of the link's edges and 1.5 mm inside its foam, so the ring squeezes foam wherever it
  slides or turns on the link. It is caged by the palm below and, above, by the finger's bend at
  joint 1: the tight ring cannot follow the finger round the bend. The sweep runs from a straight
  finger (theta1 = 0: the ring slides off over the fingertip) through grasps to fingers curled down
  into the ring (interference).
expect: grasp
object:
  shape: torus
  params: {major_radius: 0.0245, minor_radius: 0.008}
  pose: {pos: [0.04, 0.0, 0.0095], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: finger_hand
  params:
    fingers: 2
    theta1: 1.2
    theta2: 0.9
    soft_radius: 0.018
grid:
  resolution: [64, 64, 64]
sweep:
  theta1: {start: 0.0, stop: 2.4, num: 13}
  theta2: {start: 0.0, stop: 1.5, num: 11}
