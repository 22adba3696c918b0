# A ball (r 4 cm) on a thin post (r 1 cm, h 15 cm) standing on the table.
# Units: metres; angles in degrees.
name: ball_on_post
description: Sphere r 4 cm on a post (cylinder r 1 cm, h 15 cm)
units: m
pose:
  position: [0.40, 0.0, 0.0]
primitives:
  - type: sphere
    name: ball
    center: [0.0, 0.0, 0.188]   # the post's top end is inside the ball
    radius: 0.04
    axis: [0.0, 0.0, 1.0]
    polar_range_deg: [10.0, 160.0]  # stops short of the post
  - type: cylinder
    name: post
    center: [0.0, 0.0, 0.075]
    axis: [0.0, 0.0, 1.0]
    radius: 0.01
    height: 0.15
    explore_range: [0.05, 0.95]
