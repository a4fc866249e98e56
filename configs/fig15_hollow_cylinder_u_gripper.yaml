name: fig15_hollow_cylinder_u_gripper
description: >
  A tube 5 cm across (3 mm wall: bore 4.4 cm) and 4.5 cm tall, standing upright, held by the four-finger
  U gripper (4 mm steel rods with 3 mm of foam, fingers 6 cm long). As for the solid cylinder, the stems
  and the straight side fingers stand 30.5 mm from its axis: 1.5 mm of rigid clearance and 1.5 mm into
  their foam on four sides, so it squeezes foam wherever it moves or turns; the horizontal U's close the
  bottom 1.5 mm under its rim and the palm the top; no rod reaches into the bore, and the gaps between
  the rods (35 mm) are narrower than the tube's smallest width (4.5 cm). The width sweep runs from
  interference (stems 28 mm from its axis) through this grasp to stems 48 mm off, where only the side
  fingers still touch it.
expect: grasp
object:
  shape: hollow_cylinder
  params: {outer_radius: 0.025, inner_radius: 0.022, height: 0.045}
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
  wall_zone: 0.4       # the wall around the cage refined first within 0.4 root cells of it (docs/engine3d.md)
sweep:
  width: {start: 0.056, stop: 0.096, num: 21}
