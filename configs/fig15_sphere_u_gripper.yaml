name: fig15_sphere_u_gripper
description: >
  A ball 5 cm across held by the four-finger U gripper (the two straight side fingers close the sides):
  4 mm steel rods with 3 mm of foam, fingers 6 cm long. The ball hangs between the palm and the two
  horizontal U's; stems and side fingers stand 30.5 mm from its centre, so it is free of the rods by 1.5 mm
  but squeezes their foam everywhere it can move. Rotations of a sphere do not matter: the check runs on
  translations only. The width sweep runs from interference (stems closer than ball radius + rod radius)
  through grasps to widths where the ball slips out past the prong tips and the side fingers.
expect: grasp
object:
  shape: sphere
  params: {radius: 0.025}
  pose: {pos: [0.0, 0.0, -0.032], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: u_gripper
  params:
    fingers: 4
    width: 0.061
    finger_length: 0.06
    u_span: 0.04
    prong_length: 0.025
    link_radius: 0.004
    soft_radius: 0.007
    side_offset: 0.0305
grid:
  resolution: [64, 64, 64]
sweep:
  width: {start: 0.056, stop: 0.096, num: 21}
