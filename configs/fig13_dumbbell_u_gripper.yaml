name: fig13_dumbbell_u_gripper
description: >
  A dumbbell (two balls 24 mm across whose centres are 38 mm apart on a bar 10 mm thick) hooked by the
  two-finger U gripper (4 mm steel rods with 3 mm of foam, fingers 6 cm long). The two horizontal U's
  face each other and leave between their prongs a slot 13 mm wide (along y) and 52 mm long (along x),
  its two ends closed except for 4 mm between the prong tips. The bar hangs vertically through the slot,
  one ball above the U's and one below: neither ball (24 mm) passes the slot, and the bar (10 mm) cannot
  leave it sideways through the 4 mm tip gaps, so the dumbbell is linked to the hand. In the slot the
  bar is 1.5 mm from the prongs and 1.5 mm into their foam on both sides, so it squeezes foam wherever
  it slides, tilts or turns. The width sweep runs from a slot closed but for 0.5 mm between the prong
  tips, through this grasp, to tip gaps of 20 mm, wide enough to let the bar out.
expect: grasp
object:
  shape: dumbbell
  params: {ball_radius: 0.012, bar_radius: 0.005, bar_length: 0.038}
  pose: {pos: [0.0, 0.0, -0.06], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: u_gripper
  params:
    fingers: 2
    width: 0.06
    finger_length: 0.06
    u_span: 0.021
    prong_length: 0.028
    link_radius: 0.004
    soft_radius: 0.007
grid:
  resolution: [64, 64, 64]
sweep:
  width: {start: 0.0565, stop: 0.0765, num: 21}
