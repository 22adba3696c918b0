# Generic tactile shape pipeline for any Polhemus Liberty recording.
# Neutral defaults: device config as shipped (inches unless --units says otherwise),
# no sensor-to-skin offset, no dataset-specific tuning.
#   pointshape run pipelines/tactile_shape.yaml --input RECORDING.txt --units cm
name: tactile_shape
description: Tactile shape retrieval from a two-finger tracker recording.
steps:
  - op: read_tracker
    device: ../configs/devices/polhemus_liberty.yaml
  - op: filter_outliers
    method: statistical
    nb_neighbors: 20
    std_ratio: 3.0
  - op: render
    name: trace
    color_by: station
    views: [iso]
  - id: shapes
    op: retrieve_shapes         # MDL-GMM, mixture outliers, whole primitives, posterior, matching
    k0: 20
    features: extended
  - op: render
    name: primitives
    color_by: label             # points by primitive (-1 grey: outliers, unexplained)
    meshes: true
    views: [iso, front]
  - op: render
    cloud: components
    name: components
    color_by: label             # points by GMM component
    views: [iso]
  - op: export_meshes
    formats: [ply, obj]
  - op: export_cloud
    name: points
    formats: [ply, pcd]
