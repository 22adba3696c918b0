# The mug of configs/objects/mug.yaml turned so that its handle points away from the stereo
# head of configs/scenes/mug_table.yaml (+y, the head looks along +y): only touch sees the
# handle and the back. Units: metres; angles in degrees.
name: mug_handle_away
description: Mug (cylinder r 4 cm, h 10 cm) with its handle (torus segment R 3 cm, tube r 7 mm) facing away from the camera
units: m
pose:
  position: [0.40, 0.0, 0.0]
  euler_zyx_deg: [90.0, 0.0, 0.0]   # object +x (the handle) -> world +y
primitives:
  - type: cylinder
    name: body
    center: [0.0, 0.0, 0.05]
    axis: [0.0, 0.0, 1.0]
    radius: 0.04
    height: 0.10
    explore_range: [0.05, 0.98]
  - type: torus
    name: handle
    center: [0.04, 0.0, 0.05]   # on the mug's wall
    axis: [0.0, 1.0, 0.0]        # the handle lies in the object's x-z plane
    arc_mid: [1.0, 0.0, 0.0]     # it bulges out along object +x
    major_radius: 0.03
    minor_radius: 0.007
    arc_deg: 180.0
    arc_margin_deg: 20.0         # the ends, where the handle joins the wall, are not traced
