# A flat board 30 x 20 x 1.5 cm held tilted: both faces and the rim are explored.
# Units: metres; angles in degrees.
name: board
description: Board 30 x 20 x 1.5 cm (a plane), tilted 15 deg
units: m
pose:
  position: [0.40, 0.0, 0.10]
  euler_zyx_deg: [30.0, 0.0, 15.0]
primitives:
  - type: plane
    name: board
    center: [0.0, 0.0, 0.0]     # centre of the slab
    normal: [0.0, 0.0, 1.0]
    axis_u: [1.0, 0.0, 0.0]     # direction of extent[0]
    extent: [0.30, 0.20]
    thickness: 0.015
    rim_share: 0.25             # a quarter of the time on the rim, the rest on the faces
