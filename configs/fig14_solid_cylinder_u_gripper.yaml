name: fig14_solid_cylinder_u_gripper
description: >
  A solid cylinder 5 cm across and 4.5 cm tall, standing upright, held by the four-finger U gripper (4
  mm steel rods with 3 mm of foam, fingers 6 cm long): the two stems and the two straight side fingers
  stand 30.5 mm from its axis, so it is free of the rods by 1.5 mm but squeezes their foam on four sides
  wherever it moves or turns; the two horizontal U's close the bottom 1.5 mm below its base and the palm
  the top. The rods leave no gap it can pass: between a stem and a side finger 35 mm, under the smallest
  width of the cylinder (4.5 cm). The width sweep runs from interference (stems 28 mm from its axis)
  through this grasp to stems 48 mm off, where only the side fingers still touch it.
expect: grasp
object:
  shape: solid_cylinder
  params: {radius: 0.025, height: 0.045}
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
  wall_zone: 0.5       # the wall around the cage refined first within half a root cell of it (docs/engine3d.md)
sweep:
  width: {start: 0.056, stop: 0.096, num: 21}
