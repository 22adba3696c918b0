# The default run (`make run`): the shipped wine-bottle recording (datasets/wine_bottle,
# 60 s at 15 Hz, Liberty ASCII in cm, sensor 6 mm above the skin as truth.json says).
name: wine_bottle
description: Shape of the wine bottle from the shipped grasp-exploration recording.
input: ../datasets/wine_bottle/recording.txt
steps:
  - op: read_tracker
    device: ../configs/devices/polhemus_liberty.yaml
    units: cm
    sample_rate_hz: 15
    sensor_offset_m: [0.0, 0.0, 0.006]
  - op: filter_outliers
    method: statistical
    nb_neighbors: 20
    std_ratio: 3.0
  - op: render
    name: trace
    color_by: station
    views: [iso, front]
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
