name: fig11_hollow_cylinder_finger_hand
description: >
  A short tube (44 mm across, bore 33 mm, 25 mm long) slid over the first link of one finger of the
  two-finger hand (20 x 20 mm links with edges 14.1 mm from the axis, foam cylinders 18 mm in radius),
  1.5 mm above the palm. The bore (16.5 mm in radius) is 2.4 mm clear of the link's edges and 1.5 mm
  inside its foam, so the tube squeezes foam wherever it slides or turns on the link; the palm closes
  it below and the finger's bend at joint 1 above (the tight tube cannot follow the bend). The sweep
  runs from a straight finger (theta1 = 0: the tube slides off over the fingertip) through grasps to
  fingers curled down onto the tube (interference).
expect: grasp
object:
  shape: hollow_cylinder
  params: {outer_radius: 0.022, inner_radius: 0.0165, height: 0.025}
  pose: {pos: [0.04, 0.0, 0.014], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: finger_hand
  params:
    fingers: 2
    theta1: 1.2
    theta2: 0.9
    soft_radius: 0.018
grid:
  resolution: [64, 64, 64]
  # the certified grasp takes 32-40 s on the 2-core machine (44-60 s before the kernel ran on both
  # cores; the same 1.1 million cells every time, the machine's speed varies by a third between hours);
  # the cap is raised so that a slow hour still decides it instead of stopping `unknown` at 60 s
  max_seconds: 120
sweep:
  theta1: {start: 0.0, stop: 2.4, num: 13}
  theta2: {start: 0.0, stop: 1.5, num: 11}
