# Paper Fig. 3(a): three iRobot Create robots (radius 0.17 m) with 3 cm urethane-foam rings grasp an
# elliptical object (semi-axes 0.21 m x 0.18 m, major axis along x).
name: fig3a_ellipse_disc_robots
description: Ellipse (0.42 m x 0.36 m) caged by three foam-ringed mobile robots.
expect: grasp
object:
  shape: ellipse
  params: {a: 0.21, b: 0.18}
  pose: [0.0, 0.0, 0.0]
hand:
  type: disc_robots
  params: {count: 3, robot_radius: 0.17, soft_thickness: 0.03, spread: 0.376}
grid:
  resolution: [128, 128, 64]
sweep:
  spread: {start: 0.346, stop: 0.436, num: 19}   # 5 mm steps from interference past not_caged (negative controls)
