name: fig11_solid_cylinder_finger_hand
description: >
  A solid cylinder 58 mm across and 30 mm tall on the palm of the three-finger hand (links 45, 45 and 35
  mm with a 20 x 20 mm section, foam cylinders 16 mm in radius, bases on a 40 mm circle), 1.5 mm above
  it. The first links stand 1 mm from its side and 5 mm into their foam on three sides, so it squeezes
  foam wherever it moves; the curled fingers (theta1 = 1.25, theta2 = 0.85 rad) close over its top,
  which can rise 1.5 mm before it meets them. It is wider (58 mm) than the gaps between the first links
  (49 mm), so it cannot slide out between the fingers. The sweep runs from half-open fingers (theta1 =
  0.5, theta2 = 0) through this grasp to fingers curled down into the cylinder (interference).
expect: grasp
object:
  shape: solid_cylinder
  params: {radius: 0.029, height: 0.03}
  pose: {pos: [0.0, 0.0, 0.0165], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: finger_hand
  params:
    fingers: 3
    theta1: 1.25
    theta2: 0.85
grid:
  resolution: [64, 64, 64]
  wall_zone: 0.5       # the wall around the cage refined first within half a root cell of it (docs/engine3d.md)
sweep:
  theta1: {start: 0.5, stop: 2.0, num: 16}
  theta2: {start: 0.0, stop: 1.6, num: 17}
