# Paper Fig. 2: three iRobot Create robots (radius 0.17 m) with 3 cm urethane-foam rings grasp a
# triangle (side 0.40 m). The triangle is turned by 60° so that each robot faces an edge.
name: fig2_triangle_disc_robots
description: Equilateral triangle (side 0.40 m) caged by three foam-ringed mobile robots.
expect: grasp
object:
  shape: triangle
  params: {side: 0.40}
  pose: [0.0, 0.0, 1.0471975511965976]
hand:
  type: disc_robots
  params: {count: 3, robot_radius: 0.17, soft_thickness: 0.03, spread: 0.30}
grid:
  resolution: [128, 128, 64]
sweep:
  # 5 mm steps around the documented spread, then a few wider spreads: cage only (the foam no longer
  # squeezes) and not caged (negative controls the physics must see escape)
  spread: [0.270, 0.275, 0.280, 0.285, 0.290, 0.295, 0.300, 0.305, 0.310, 0.320, 0.340, 0.420, 0.440]
