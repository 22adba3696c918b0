# A ball (r 6 cm) resting on the table; the part near the table is not reached.
# Units: metres; angles in degrees.
name: ball
description: Ball, sphere r 6 cm
units: m
pose:
  position: [0.40, 0.0, 0.0]
primitives:
  - type: sphere
    name: ball
    center: [0.0, 0.0, 0.06]
    radius: 0.06
    axis: [0.0, 0.0, 1.0]       # polar angle 0 = top
    polar_range_deg: [10.0, 150.0]
