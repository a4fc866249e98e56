name: fig11_dumbbell_finger_hand_map
description: >
  The scene of fig11_dumbbell_finger_hand (the dumbbell held by its waist in the two-finger hand) on a 4 x
  3 map of the finger angles around its documented grasp, small enough for a full cagejax run (sweep,
  candidates, physics, report) in about 3 min on 2 CPU cores (compilation cache filled). theta1 = 0: the
  fingers stand straight up, 35 mm apart between their faces, and the bar (20 mm) lifts out between them
  (not_caged: the negative control that physics must see escape). theta1 = 1.4 (80 deg): the second links
  rise off the bar; palm and fingers still close the arch over it (caged), but the bar can lie free of the
  foam (cage_only; at theta2 = -0.3 this takes most of the 60 s and can end unknown on a slower machine).
  theta1 = 1.55 (89 deg): the bar is in foam at every pose of its cage (grasp). theta1 = 1.7 (97 deg): the
  links press into the bar (interference). theta2 (-0.3, 0, 0.3 rad) tilts the short tip links and changes
  little here. Physics sees the same boundary: the grasps end held or squeezed (a push along the
  dumbbell's axis slides it 25 mm until a ball meets the fingers, still pressing the foam), the cage_only
  controls end displaced (after drops and shakes the bar rests free of the foam), the not_caged controls
  escape (lifted out by loads along +z and by shakes). max_seconds 60: a grasp certifies in about 35 s at
  this resolution, a cage_only point takes most of the 60 s, a not_caged one about 20 s.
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
  max_seconds: 60
sweep:
  theta1: [0.0, 1.4, 1.55, 1.7]
  theta2: {start: -0.3, stop: 0.3, num: 3}
candidates:
  controls: 5          # the three straight-finger escapes and two cage_only points at theta1 = 1.4
