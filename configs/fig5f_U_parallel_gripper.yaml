# Paper Fig. 5(f): a planar parallel gripper (simulated in ODE in the paper). Fingers 6 cm long and
# 1 cm thick, 12 mm tips (longer than for the convex shapes: a letter shape can tilt its way out
# of a wider gap), 6 mm foam pads; the object sits at the pocket centre.
name: fig5f_U_parallel_gripper
description: U-shaped object (4 cm, bars 10 mm) in a gripper closed to 46 mm.
expect: grasp
object:
  shape: U
  params: {size: 0.04, thickness: 0.01}
  pose: [0.0, 0.027, 0.0]
hand:
  type: parallel_gripper
  params:
    width: 0.046
    finger_length: 0.06
    finger_thickness: 0.01
    palm_thickness: 0.01
    tip_length: 0.012
    tip_thickness: 0.006
    pad_thickness: 0.006
grid:
  resolution: [128, 128, 64]
sweep:
  # 1 mm steps around the documented width, then a few wider ones: cage only (the tips still cage
  # it) and not caged (negative controls the physics must see escape)
  width: [0.040, 0.041, 0.042, 0.043, 0.044, 0.045, 0.046, 0.047, 0.048, 0.049, 0.050, 0.051, 0.052,
          0.054, 0.058, 0.060, 0.068, 0.070]
