name: fig15_torus_u_gripper
description: >
  A ring (torus, 5 cm across: tube 18 mm thick on a 16 mm centre circle), lying flat in the four-finger
  U gripper with short fingers (4 mm steel rods with 3 mm of foam, fingers 2.5 cm long). The stems and
  the straight side fingers stand 30.5 mm from its axis: 1.5 mm of rigid clearance and 1.5 mm into their
  foam, so it squeezes foam wherever it moves or turns. The horizontal U's lie 1.5 mm under it and the
  palm 1.5 mm above it: between them there are only 21 mm for the 18 mm ring, so it cannot tilt (a tilt
  of about 5 degrees already meets rods or palm), and lying flat it is far wider than the 35 mm gaps
  between the rods. (With fingers 4 cm long, 16.5 mm above the ring, the check finds a certain escape:
  the ring tilts its axis beyond 45 degrees, dips its edge between the prongs and slides out below, at
  least 1 mm clear of every rod all the way: that setting is no cage.) The width sweep runs from
  interference (stems 28 mm from its axis) through this grasp to stems 48 mm off, where only the side
  fingers still touch it.
expect: grasp
object:
  shape: torus
  params: {major_radius: 0.016, minor_radius: 0.009}
  pose: {pos: [0.0, 0.0, -0.0105], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: u_gripper
  params:
    fingers: 4
    width: 0.061
    finger_length: 0.025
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
