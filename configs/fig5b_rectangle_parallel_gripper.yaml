# Paper Fig. 5(b): a planar parallel gripper (simulated in ODE in the paper). Fingers 6 cm long and
# 1 cm thick, 8 mm tips, 6 mm foam pads; the object sits at the pocket centre.
name: fig5b_rectangle_parallel_gripper
description: Rectangle 40 x 25 mm lying between the pads of a gripper closed to 44 mm.
expect: grasp
object:
  shape: rectangle
  params: {width: 0.04, height: 0.025}
  pose: [0.0, 0.027, 0.0]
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
  # 1 mm steps around the documented width, then widths where the rectangle leaves by sliding straight
  # out between the tips (negative controls). From 51 to 57 mm it is not caged too, but only by
  # turning on its way out, which the physics tests' straight loads do not make it do (docs/physics.md)
  width: [0.038, 0.039, 0.040, 0.041, 0.042, 0.043, 0.044, 0.045, 0.046, 0.047, 0.048, 0.049, 0.050,
          0.058, 0.060, 0.062]
