name: fig10_cuboid_finger_hand
description: >
  A cuboid 40 x 40 x 30 mm on the palm of the three-finger hand with wide fingers (links 45, 45 and 35
  mm long, 30 mm wide along the joint axis and 20 mm deep, foam cylinders 16 mm in radius, bases on a 40
  mm circle), 1.5 mm above it. Its vertical edges lie 28.3 mm from the axis, inside the first links'
  faces (30 mm), and the wide links leave gaps of only 39 mm between them, narrower than the box, so it
  cannot slide out; the second links lean over its top edges (theta1 = 0.9 rad) and the last links point
  down onto its top (theta2 = 2.0 rad), their foam pressed 1.4 mm into it. The sweep runs from upright
  first and second links (theta1 = 0) through this grasp to fingers pressing into the box
  (interference).
expect: grasp
object:
  shape: cuboid
  params: {size: [0.04, 0.04, 0.03]}
  pose: {pos: [0.0, 0.0, 0.0165], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: finger_hand
  params:
    fingers: 3
    theta1: 0.9
    theta2: 2.0
    link_width: 0.03
grid:
  resolution: [64, 64, 64]
sweep:
  theta1: {start: 0.0, stop: 1.8, num: 19}
  theta2: {start: 0.8, stop: 2.4, num: 17}
