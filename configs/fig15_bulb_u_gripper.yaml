name: fig15_bulb_u_gripper
description: >
  A small globe bulb (a ball 50 mm across; its neck, an E14 cap, 14 mm thick and reaching 25 mm beyond the
  ball) enclosed by the four-finger U gripper (4 mm steel rods in foam sleeves 19 mm across, fingers 6 cm
  long). The ball hangs between the palm and the prongs of the two horizontal U's; the two stems and the two
  straight side fingers stand 30 mm from its centre, so it is free of the rods by 1 mm and 4.5 mm into their
  foam, and it squeezes foam wherever it moves or turns. The neck points out horizontally between the +x
  stem and the +y side finger, whose rods leave 34.4 mm between them (their foam 23.4 mm): wide enough for
  the neck, too narrow for the ball, so the bulb can swing its neck inside that gap but not leave. A bulb is
  a body of revolution whose ball is not at its origin, so the check runs over translations × axis
  directions. The width sweep runs from interference (stems closer than ball radius + rod radius: below 58
  mm) through grasps to 96 mm, where the ball could drop out between the four prong tips (their diagonal
  lets it pass beyond about 92 mm); there the way out is only about 1.5 mm wide, and a certified check of
  the turning bulb stays `unknown` at the cap.
expect: grasp
object:
  shape: bulb
  params: {ball_radius: 0.025, neck_radius: 0.007, neck_length: 0.025}
  pose: {pos: [0.008839, 0.008839, -0.032], quat: [0.70710678, -0.5, 0.5, 0.0]}
hand:
  type: u_gripper
  params:
    fingers: 4
    width: 0.060
    finger_length: 0.06
    u_span: 0.04
    prong_length: 0.025
    link_radius: 0.004
    soft_radius: 0.0095
    side_offset: 0.030
grid:
  resolution: [64, 64, 64]
sweep:
  width: {start: 0.056, stop: 0.096, num: 21}
