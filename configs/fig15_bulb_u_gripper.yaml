name: fig15_bulb_u_gripper
description: >
  A bulb (a ball 36 mm across with a neck 10 mm thick reaching 35 mm beyond it) hanging neck down in the
  two-finger U gripper (4 mm steel rods with 3 mm of foam, fingers 6 cm long). The two horizontal U's
  face each other and leave between their prongs a slot 13 mm wide and 52 mm long, closed at its ends
  but for 4 mm between the prong tips. The neck hangs through the slot and the ball rests above it, 2 mm
  over the prongs: the ball cannot pass the slot, the neck (10 mm) cannot leave it through the 4 mm tip
  gaps, and it is long enough to stay in the slot even with the ball lifted against the palm, so the
  bulb is hooked. In the slot the neck is 1.5 mm from the prongs and 1.5 mm into their foam on both
  sides, so it squeezes foam wherever it moves. The width sweep runs from a slot closed but for 0.5 mm
  between the prong tips, through this grasp, to tip gaps of 20 mm, wide enough to let the neck out.
expect: grasp
object:
  shape: bulb
  params: {ball_radius: 0.018, neck_radius: 0.005, neck_length: 0.035}
  pose: {pos: [0.0, 0.0, -0.0535], quat: [0.0, 1.0, 0.0, 0.0]}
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
