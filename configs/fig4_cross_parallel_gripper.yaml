# Paper Fig. 4: a cross-shaped object held by a planar parallel gripper (simulated in ODE in the
# paper). Gripper a few cm wide: fingers 6 cm long, 1 cm thick, 8 mm tips, 6 mm foam pads.
name: fig4_cross_parallel_gripper
description: Cross (4 cm, bars 12 mm) in a parallel gripper closed to 44 mm between the fingers.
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
  width: {start: 0.038, stop: 0.056, num: 19}   # 1 mm steps: interference, grasp, the unknown band, not caged
