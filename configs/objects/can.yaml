# A 33 cl drink can standing upright; only its side is explored.
# Units: metres; angles in degrees.
name: can
description: Drink can (cylinder r 3.3 cm, h 11.5 cm), upright
units: m
pose:
  position: [0.40, 0.0, 0.0]
primitives:
  - type: cylinder
    name: can
    center: [0.0, 0.0, 0.0575]
    axis: [0.0, 0.0, 1.0]
    radius: 0.033
    height: 0.115
    explore_range: [0.05, 0.95]
