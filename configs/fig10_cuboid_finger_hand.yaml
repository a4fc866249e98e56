name: fig10_cuboid_finger_hand
description: >
  A cuboid 40 x 40 x 30 mm on the palm of the three-finger hand with wide fingers (links 43, 45 and 35
  mm long, 65 mm wide along the joint axis and 20 mm deep, foam cylinders 20 mm in radius, bases on a
  40 mm circle), 1.5 mm above it. The first links' inner faces are 30 mm from the axis (its corners
  reach 28.3 mm), and the gaps between them narrow to 19 mm, less than the box's thinnest side (30 mm),
  so it cannot leave sideways in any orientation; the second links lie flat over its top (theta1 = 90 degrees), 1.5 mm above it, and
  their foam is pressed 8.5 mm into it; the tip links point up out of the way (theta2 = -1.2 rad). It
  can turn freely about the vertical, shift and tilt a little, and squeezes the foam wherever it goes.
  The sweep runs from second links raised over the box through this grasp to links pressing into it
  (interference), and from tip links pointing up to tip links bent down into the box.
expect: grasp
object:
  shape: cuboid
  params: {size: [0.04, 0.04, 0.03]}
  pose: {pos: [0.0, 0.0, 0.0165], quat: [1.0, 0.0, 0.0, 0.0]}
hand:
  type: finger_hand
  params:
    fingers: 3
    theta1: 1.5708
    theta2: -1.2
    link_lengths: [0.043, 0.045, 0.035]
    link_width: 0.065
    soft_radius: 0.02
grid:
  resolution: [64, 64, 64]
  # the rods' points (the foam cylinders' axes) as far apart as the samples instead of a quarter of
  # that: cheaper cells. The certified grasp takes 47-56 s on the 2-core machine (58-65 s without);
  # the cap is raised so that a slower machine still decides it (a cage over translations x SO(3),
  # the box free to turn about the vertical)
  hand_spacing: 1.0
  max_seconds: 120
sweep:
  # 67.5-112.5 degrees in steps of 11.25 (90 among them) x tip links from 86 degrees back to 17 forward
  theta1: {start: 1.1780972, stop: 1.9634954, num: 5}
  theta2: {start: -1.5, stop: 0.3, num: 7}
