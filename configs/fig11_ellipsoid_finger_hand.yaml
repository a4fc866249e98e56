name: fig11_ellipsoid_finger_hand
description: >
  An egg (ellipsoid 58 x 58 x 72 mm) standing on the palm of the three-finger hand (links 45, 45 and 35
  mm with a 20 x 20 mm section, foam cylinders 16 mm in radius, bases on a 40 mm circle), 1.5 mm above
  it. The nearly straight fingers (theta1 = 0.2 rad) stand 1 mm from its equator and 5 mm into their
  foam, so it squeezes foam wherever it moves, and their last links fold over its top (theta2 = 1.5
  rad), leaving it 1.5 mm to rise. Its equator (58 mm) is wider than the gaps between the fingers (49
  mm). The sweep runs from nearly straight fingers (theta1 = -0.2, theta2 = 0.4) through this grasp to
  fingers pressing into the egg (interference).
expect: grasp
object:
  shape: ellipsoid
  params: {radii: [0.029, 0.029, 0.036]}
  pose: {pos: [0.0, 0.0, 0.0375], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: finger_hand
  params:
    fingers: 3
    theta1: 0.2
    theta2: 1.5
grid:
  resolution: [64, 64, 64]
sweep:
  theta1: {start: -0.2, stop: 1.0, num: 13}
  theta2: {start: 0.4, stop: 2.4, num: 11}
