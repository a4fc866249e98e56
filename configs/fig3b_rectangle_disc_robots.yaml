# Paper Fig. 3(b): iRobot Create robots (radius 0.17 m) with 3 cm urethane-foam rings grasp a
# rectangular box (0.30 m x 0.28 m). The disc_robots family places robots on a regular polygon; three
# robots in a regular triangle cannot both clear a rectangle's corners and close the gap under it
# (the two conditions meet on the same line), so this scenario uses four robots facing the four sides.
name: fig3b_rectangle_disc_robots
description: Rectangle (0.30 m x 0.28 m) caged by four foam-ringed mobile robots facing its sides.
expect: grasp
object:
  shape: rectangle
  params: {width: 0.30, height: 0.28}
  pose: [0.0, 0.0, 0.0]
hand:
  type: disc_robots
  params: {count: 4, robot_radius: 0.17, soft_thickness: 0.03, spread: 0.33, phase: 0.0}
grid:
  resolution: [128, 128, 64]
sweep:
  # 5 mm steps around the documented spread, then a few wider spreads: cage only (the foam no longer
  # squeezes) and not caged (negative controls the physics must see escape)
  spread: [0.300, 0.305, 0.310, 0.315, 0.320, 0.325, 0.330, 0.335, 0.340, 0.345, 0.350, 0.355, 0.360,
           0.380, 0.480, 0.500]
