name: fig15_cup_u_gripper
description: >
  A cup 5 cm across and 4.5 cm tall (2.5 mm wall, 3 mm bottom), standing upright with its opening
  towards the palm, held by the four-finger U gripper (4 mm steel rods with 3 mm of foam, fingers 6 cm
  long). The stems and the straight side fingers stand 30.5 mm from its axis: 1.5 mm of rigid clearance
  and 1.5 mm into their foam on four sides, so it squeezes foam wherever it moves or turns; the
  horizontal U's close the bottom 1.5 mm under its base and the palm the top (nothing enters the cup),
  and the gaps between the rods (35 mm) are narrower than the cup's smallest width. The width sweep runs
  from interference (stems 28 mm from its axis) through this grasp to stems 48 mm off, where only the
  side fingers still touch it.
expect: grasp
object:
  shape: cup
  params: {outer_radius: 0.025, wall_thickness: 0.0025, height: 0.045, bottom_thickness: 0.003}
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
  # the wall around the cage looked for near the cage first, and the rods' points at half the sample
  # spacing instead of a quarter (cheaper cells): `grasp` in 34-40 s instead of about 125 s
  # (measured one by one; docs/engine3d.md "The wall's zone", bench/README.md)
  wall_zone: 0.3
  hand_spacing: 0.5
sweep:
  width: {start: 0.056, stop: 0.096, num: 21}
