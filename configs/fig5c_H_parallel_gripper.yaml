# Paper Fig. 5(c): a planar parallel gripper (simulated in ODE in the paper). Fingers 6 cm long and
# 1 cm thick, 8 mm tips, 6 mm foam pads; the object sits at the pocket centre.
name: fig5c_H_parallel_gripper
description: H-shaped object (4 cm, bars 10 mm) in a gripper closed to 47 mm.
expect: grasp
object:
  shape: H
  params: {size: 0.04, thickness: 0.01}
  pose: [0.0, 0.027, 0.0]
hand:
  type: parallel_gripper
  params:
    width: 0.047
    finger_length: 0.06
    finger_thickness: 0.01
    palm_thickness: 0.01
    tip_length: 0.008
    tip_thickness: 0.006
    pad_thickness: 0.006
grid:
  resolution: [128, 128, 64]
sweep:
  width: {start: 0.041, stop: 0.063, num: 23}   # 1 mm steps from below the documented width to not_caged (negative controls)
