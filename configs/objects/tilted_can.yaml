# The drink can with its axis tilted 25 degrees from vertical (leaning), turned 30 degrees.
# Units: metres; angles in degrees.
name: tilted_can
description: Drink can (cylinder r 3.3 cm, h 11.5 cm), axis tilted 25 deg
units: m
pose:
  position: [0.40, 0.02, 0.03]
  euler_zyx_deg: [30.0, 25.0, 0.0]   # azimuth about z, then elevation about the new y
primitives:
  - type: cylinder
    name: can
    center: [0.0, 0.0, 0.0575]
    axis: [0.0, 0.0, 1.0]
    radius: 0.033
    height: 0.115
    explore_range: [0.05, 0.95]
