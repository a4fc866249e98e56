name: fig15_cuboid_u_gripper
description: >
  A cuboid 45 x 45 x 45 mm (a box of sugar cubes) held by the four-finger U gripper (4 mm steel rods
  with 3 mm of foam, fingers 6 cm long). The stems and the straight side fingers stand 27.5 mm from its
  centre and touch its four side faces' middles: 1 mm of rigid clearance, 2 mm into their foam, so it
  squeezes foam wherever it moves; turning it about the vertical drives its edges (31.8 mm from the
  centre) into the rods. The horizontal U's close the bottom 1.5 mm under it, the palm the top, and the
  gaps between the rods (31 mm) are narrower than any width of the box. The width sweep runs from
  interference (stems 25 mm from its centre) through this grasp to stems 40 mm off, where only the side
  fingers still touch it.
expect: grasp
object:
  shape: cuboid
  params: {size: [0.045, 0.045, 0.045]}
  pose: {pos: [0.0, 0.0, -0.032], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: u_gripper
  params:
    fingers: 4
    width: 0.055
    finger_length: 0.06
    u_span: 0.04
    prong_length: 0.022
    link_radius: 0.004
    soft_radius: 0.007
    side_offset: 0.0275
grid:
  resolution: [64, 64, 64]
  wall_zone: 0.5       # the wall around the cage refined first within half a root cell of it (docs/engine3d.md)
sweep:
  width: {start: 0.050, stop: 0.080, num: 16}
