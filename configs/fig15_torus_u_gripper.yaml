name: fig15_torus_u_gripper
description: >
  A ring (torus, 5 cm across: tube 18 mm thick on a 16 mm centre circle), lying flat in the four-finger
  U gripper with short fingers (4 mm steel rods with 3 mm of foam, fingers 4 cm long). The stems and the
  straight side fingers stand 30.5 mm from its axis: 1.5 mm of rigid clearance and 1.5 mm into their
  foam, so it squeezes foam wherever it moves or turns; the horizontal U's close the bottom 1.5 mm under
  it. The short fingers are what cage a ring: between the palm and the U's there are only 36 mm, too
  little for the ring to stand on edge (tilted by more than about 20 degrees it no longer fits), and
  lying flat it is far wider than the 35 mm gaps between the rods. The width sweep runs from
  interference (stems 28 mm from its axis) through this grasp to stems 48 mm off, where only the side
  fingers still touch it.
expect: grasp
object:
  shape: torus
  params: {major_radius: 0.016, minor_radius: 0.009}
  pose: {pos: [0.0, 0.0, -0.0255], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: u_gripper
  params:
    fingers: 4
    width: 0.061
    finger_length: 0.04
    u_span: 0.04
    prong_length: 0.025
    link_radius: 0.004
    soft_radius: 0.007
    side_offset: 0.0305
grid:
  resolution: [64, 64, 64]
sweep:
  width: {start: 0.056, stop: 0.096, num: 21}
