# A small box (12 x 8 x 6 cm), turned 20 degrees about the vertical; all six faces are pinched.
# Units: metres; angles in degrees.
name: box
description: Box 12 x 8 x 6 cm
units: m
pose:
  position: [0.40, 0.0, 0.0]
  euler_zyx_deg: [20.0, 0.0, 0.0]
primitives:
  - type: box
    name: box
    center: [0.0, 0.0, 0.03]
    size: [0.12, 0.08, 0.06]
