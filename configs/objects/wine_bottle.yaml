# A 75 cl wine bottle standing upright: body, shoulder and neck.
# Units: every length is in metres, every angle in degrees (keys ending in _deg).
# Primitives are given in the object frame (z up, origin on the table under the bottle);
# `pose` places the object in the world frame.
name: wine_bottle
description: Wine bottle (body cylinder r 3.7 cm h 21 cm, conical shoulder, neck r 1.5 cm h 9 cm)
units: m
pose:
  position: [0.40, 0.0, 0.0]
  euler_zyx_deg: [0.0, 0.0, 0.0]
primitives:
  - type: cylinder
    name: body
    center: [0.0, 0.0, 0.105]   # midpoint of the axis segment
    axis: [0.0, 0.0, 1.0]
    radius: 0.037
    height: 0.21
    explore_range: [0.05, 1.0]  # the lowest centimetre, on the table, is not touched
  - type: frustum
    name: shoulder
    center: [0.0, 0.0, 0.23]
    axis: [0.0, 0.0, 1.0]
    radius_bottom: 0.037
    radius_top: 0.015
    height: 0.04
  - type: cylinder
    name: neck
    center: [0.0, 0.0, 0.295]
    axis: [0.0, 0.0, 1.0]
    radius: 0.015
    height: 0.09
