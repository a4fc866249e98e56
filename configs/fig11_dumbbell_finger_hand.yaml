name: fig11_dumbbell_finger_hand
description: >
  A dumbbell (balls 40 mm across with centres 104 mm apart, bar 20 mm thick) held by its waist in a
  small two-finger hand (links 30, 30 and 10 mm long with a 15 x 15 mm section, foam cylinders 12 mm in
  radius, bases on a 25 mm circle, palm 33 mm in radius). The bar lies across the palm, 1.5 mm above
  it; the first links stand 7.5 mm from its sides and the second links, horizontal (theta1 = pi/2)
  and overlapping in the middle, pass 1 mm over it and 3.5 mm into their foam. Palm and fingers form a
  closed arch whose window (35 x 22 mm) the 40 mm balls cannot pass, one ball on each side, so the
  dumbbell is linked to the hand; the bar can rise or sink only 2.5 mm, less than the foam's 3.5 mm,
  so it always squeezes foam. The sweep runs from fingers leaning in (theta1 = 0.8: the arch opens and
  the bar rattles free of the foam) through grasps to fingers pressing down into the bar
  (interference).
expect: grasp
object:
  shape: dumbbell
  params: {ball_radius: 0.02, bar_radius: 0.01, bar_length: 0.104}
  pose: {pos: [0.0, 0.0, 0.0115], quat: [0.70710678, 0.70710678, 0.0, 0.0]}
hand:
  type: finger_hand
  params:
    fingers: 2
    theta1: 1.5708
    theta2: 0.0
    link_lengths: [0.03, 0.03, 0.01]
    link_width: 0.015
    link_depth: 0.015
    soft_radius: 0.012
    base_radius: 0.025
    palm_radius: 0.033
grid:
  resolution: [64, 64, 64]
sweep:
  theta1: {start: 0.8, stop: 2.2, num: 15}
  theta2: {start: -0.6, stop: 0.6, num: 13}
