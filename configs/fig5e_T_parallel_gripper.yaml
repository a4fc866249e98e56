# Paper Fig. 5(e): a planar parallel gripper (simulated in ODE in the paper). Fingers 6 cm long and
# 1 cm thick, 12 mm tips (longer than for the convex shapes: a letter shape can tilt its way out
# of a wider gap), 6 mm foam pads; the object sits at the pocket centre.
name: fig5e_T_parallel_gripper
description: T-shaped object (4 cm, bars 12 mm) in a gripper closed to 45 mm.
expect: grasp
object:
  shape: T
  params: {size: 0.04, thickness: 0.012}
  pose: [0.0, 0.027, 0.0]
hand:
  type: parallel_gripper
  params:
    width: 0.045
    finger_length: 0.06
    finger_thickness: 0.01
    palm_thickness: 0.01
    tip_length: 0.012
    tip_thickness: 0.006
    pad_thickness: 0.006
grid:
  resolution: [128, 128, 64]
sweep:
  # 1 mm steps around the documented width, then widths where the T leaves by sliding straight out
  # between the tips (negative controls). From 60 mm on it is not caged too, but only by turning on
  # its way out, which the physics tests' straight loads do not make it do (docs/physics.md)
  width: [0.039, 0.040, 0.041, 0.042, 0.043, 0.044, 0.045, 0.046, 0.047, 0.048, 0.049, 0.050, 0.051,
          0.052, 0.066, 0.068, 0.070]
