# Paper Fig. 4: a cross-shaped object held by a planar parallel gripper (simulated in ODE in the
# paper). Gripper a few cm wide: fingers 6 cm long, 1 cm thick, 8 mm tips, 6 mm foam pads.
name: fig4_cross_parallel_gripper_width_pad
description: Cross in the Fig. 4 gripper, swept over the finger width and the pad thickness.
expect: grasp
object:
  shape: cross
  params: {size: 0.04, thickness: 0.012}
  pose: [0.0, 0.027, 0.0]          # pocket centre, arms along x and y
hand:
  type: parallel_gripper
  params:
    width: 0.044
    finger_length: 0.06
    finger_thickness: 0.01
    palm_thickness: 0.01
    tip_length: 0.008
    tip_thickness: 0.006
    pad_thickness: 0.006
grid:
  resolution: [128, 128, 64]
sweep:
  width: {start: 0.038, stop: 0.054, num: 17}        # m, 1 mm steps
  pad_thickness: {start: 0.002, stop: 0.010, num: 9} # m, 1 mm steps
