# Paper Fig. 5(d): a planar parallel gripper (simulated in ODE in the paper). Fingers 6 cm long and
# 1 cm thick, 12 mm tips (longer than for the convex shapes: a letter shape can tilt its way out
# of a wider gap), 6 mm foam pads; the object sits at the pocket centre.
name: fig5d_L_parallel_gripper
description: L-shaped object (4 cm, bars 12 mm) in a gripper closed to 42 mm.
expect: grasp
object:
  shape: L
  params: {size: 0.04, thickness: 0.012}
  pose: [0.0, 0.027, 0.0]
hand:
  type: parallel_gripper
  params:
    width: 0.042
    finger_length: 0.06
    finger_thickness: 0.01
    palm_thickness: 0.01
    tip_length: 0.012
    tip_thickness: 0.006
    pad_thickness: 0.006
grid:
  resolution: [128, 128, 64]
sweep:
  width: {start: 0.036, stop: 0.056, num: 21}   # 1 mm steps from below the documented width to not_caged (negative controls)
