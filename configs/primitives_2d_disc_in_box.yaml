# A fixture written as primitives: a pocket of five boxes (floor, two walls, two lips) with a foam
# pad on each wall and on the floor, holding a disc 40 mm across. The pocket is 44 mm wide and 42 mm
# high up to the lips; the pads are 4 mm thick, so the disc cannot fit between them (soft
# deformation). Each lip is centred on its wall's inner face, so its half width is its reach into
# the pocket: 6 mm on the left, 1 mm on the right, a 37 mm gap between them, narrower than the disc
# (caged). The sweep shortens the left lip (rigid.3.box.half_size.0): the gap 44 mm - 1 mm - reach
# reaches the disc's diameter at a reach of 3 mm, below which the disc escapes between the lips
# (not_caged) -- the closed form of docs/oracles.md (section B) with the lips in place of the
# gripper's tips.
# A cage rather than a clamp: pushed upwards, the disc rises (about 9 mm) until the lips' corners
# stop it, which the physics check (cagejax verify) reports as displaced.
name: primitives_2d_disc_in_box
description: Disc (radius 20 mm) in a padded box pocket written as rigid and soft primitives.
expect: grasp
object:
  shape: disc
  params: {radius: 0.02}
  pose: [0.0, 0.021, 0.0]          # pocket centre: 1 mm below the lips, 1 mm above the floor
hand:
  type: primitives
  params:
    rigid:
      - box: {center: [0.0, -0.005], half_size: [0.032, 0.005]}     # floor, top face on y = 0
      - box: {center: [-0.027, 0.019], half_size: [0.005, 0.029]}   # left wall, inner face x = -0.022
      - box: {center: [0.027, 0.019], half_size: [0.005, 0.029]}    # right wall, inner face x = 0.022
      - box: {center: [-0.022, 0.045], half_size: [0.006, 0.003]}   # left lip, reaches x = -0.016
      - box: {center: [0.022, 0.045], half_size: [0.001, 0.003]}    # right lip, reaches x = 0.021
    soft:                          # each pad runs back into the rigid part it is glued to
      - box: {center: [-0.0245, 0.021], half_size: [0.0065, 0.021]} # left pad, free face x = -0.018
      - box: {center: [0.0245, 0.021], half_size: [0.0065, 0.021]}  # right pad, free face x = 0.018
      - box: {center: [0.0, -0.003], half_size: [0.018, 0.007]}     # floor pad, free face y = 0.004
grid:
  resolution: [64, 64, 16]
sweep:                             # the left lip's reach: gaps 43, 42, 41, 39, 38, 37 mm
  rigid.3.box.half_size.0: [0.0, 0.001, 0.002, 0.004, 0.005, 0.006]
