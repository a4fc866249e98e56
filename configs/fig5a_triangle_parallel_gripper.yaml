# Paper Fig. 5(a): a planar parallel gripper (simulated in ODE in the paper). Fingers 6 cm long and
# 1 cm thick, 8 mm tips, 6 mm foam pads; the object sits at the pocket centre.
name: fig5a_triangle_parallel_gripper
description: Equilateral triangle (side 4 cm, a vertex up) in a parallel gripper closed to 43 mm.
expect: grasp
object:
  shape: triangle
  params: {side: 0.04}
  pose: [0.0, 0.027, 0.0]
hand:
  type: parallel_gripper
  params:
    width: 0.043
    finger_length: 0.06
    finger_thickness: 0.01
    palm_thickness: 0.01
    tip_length: 0.008
    tip_thickness: 0.006
    pad_thickness: 0.006
grid:
  resolution: [128, 128, 64]
sweep:
  width: {start: 0.037, stop: 0.057, num: 21}   # 1 mm steps from below the documented width to not_caged (negative controls)
