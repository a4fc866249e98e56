# A fixture written as primitives: a pocket of five boxes (floor, two walls, two lips) with a foam pad
# on each wall, holding a disc 40 mm across. The pocket is 44 mm wide and 50 mm high; the pads are
# 4 mm thick, so the disc cannot fit between them (soft deformation). Each lip is centred on its
# wall's inner face, so its half width is its reach into the pocket: 6 mm on the left, 1 mm on the
# right, a 37 mm gap between them, narrower than the disc (caged). The sweep shortens the left lip
# (rigid.3.box.half_size.0): the gap 44 mm - 1 mm - reach reaches the disc's diameter at a reach of
# 3 mm, below which the disc escapes between the lips (not_caged) -- the closed form of
# docs/oracles.md (section B) with the lips in place of the gripper's tips.
name: primitives_2d_disc_in_box
description: Disc (radius 20 mm) in a padded box pocket written as rigid and soft primitives.
expect: grasp
object:
  shape: disc
  params: {radius: 0.02}
  pose: [0.0, 0.025, 0.0]          # pocket centre
hand:
  type: primitives
  params:
    rigid:
      - box: {center: [0.0, -0.005], half_size: [0.032, 0.005]}     # floor, top face on y = 0
      - box: {center: [-0.027, 0.028], half_size: [0.005, 0.028]}   # left wall, inner face x = -0.022
      - box: {center: [0.027, 0.028], half_size: [0.005, 0.028]}    # right wall, inner face x = 0.022
      - box: {center: [-0.022, 0.053], half_size: [0.006, 0.003]}   # left lip, reaches x = -0.016
      - box: {center: [0.022, 0.053], half_size: [0.001, 0.003]}    # right lip, reaches x = 0.021
    soft:
      - box: {center: [-0.0245, 0.025], half_size: [0.0065, 0.025]} # left pad (through the wall), free face x = -0.018
      - box: {center: [0.0245, 0.025], half_size: [0.0065, 0.025]}  # right pad (through the wall), free face x = 0.018
grid:
  resolution: [64, 64, 16]
sweep:                             # the left lip's reach: gaps 43, 42, 41, 39, 38, 37 mm
  rigid.3.box.half_size.0: [0.0, 0.001, 0.002, 0.004, 0.005, 0.006]
