# The default run (`make run`): the shipped wine-bottle session in datasets/wine_bottle.
#  - touch: recording.txt, 60 s at 15 Hz, Liberty ASCII in cm, sensor 6 mm above the skin
#    (as truth.json says) -> filter -> MDL-GMM -> whole primitives (body and neck cylinders)
#  - vision: stereo/bottle, a rendered stereo pair of the same bottle and its calibrated rig
#    -> disparity -> coloured points in the same world frame, drawn beside the touch points
#  - the fingertip trace reprojected into the left image (the paper's Fig. 13)
name: wine_bottle
description: Shape of the wine bottle from the shipped grasp-exploration and stereo session.
input: ../datasets/wine_bottle/recording.txt
steps:
  - op: read_tracker
    device: ../configs/devices/polhemus_liberty.yaml
    units: cm
    sample_rate_hz: 15
    sensor_offset_m: [0.0, 0.0, 0.006]
    output: samples             # every sample (the fusion's swept free space needs them all)
  - op: filter_outliers
    cloud: samples
    output: points
    method: statistical
    nb_neighbors: 20
    std_ratio: 3.0
  - op: render
    name: trace
    color_by: station           # thumb red, index blue
    views: [iso, front]
    frame_trim: 0.05            # frame the bottle, not the approach paths
  - id: shapes
    op: retrieve_shapes         # MDL-GMM, mixture outliers, whole primitives, posterior, matching
    k0: 20
    features: extended
  - op: render
    name: primitives
    color_by: label             # points by primitive (-1 grey: outliers, unexplained)
    meshes: true
    views: [iso, front]
    frame_trim: 0.05
  - op: render
    cloud: components
    name: components
    color_by: label             # points by GMM component
    views: [iso]
    frame_trim: 0.05
  - op: export_meshes
    formats: [ply, obj]
  - op: export_cloud
    name: points
    formats: [ply, pcd]
  # --- vision: the same bottle seen by the calibrated stereo rig -------------------------
  - op: read_stereo             # paths relative to the input's folder
    left: stereo/bottle/left.png
    right: stereo/bottle/right.png
    rig: stereo/bottle/rig.json
    rectify: true
  - op: disparity
    method: sgbm
    num_disparities: 144
  - op: stereo_cloud
    output: stereo
    frame: world
    max_depth_m: 1.5
  - op: export_image
    image: disparity
  - op: export_cloud
    cloud: stereo
    name: stereo
    formats: [ply]
  - op: render
    cloud: points
    overlay: [stereo]           # touch (red/blue) beside vision (image colours), one frame
    name: touch_and_vision
    color_by: station
    views: [iso]
    frame_trim: 0.02
  # --- fusion (docs/fusion.md): touch and stereo occupancy maps on the contacts' box + 3 cm,
  # fused by Bayes' rule; meshes, maps and fused.bt (the rest of the fusion steps at the end)
  - op: touch_map
  - op: stereo_map
  - op: fingertip_overlay       # Fig. 13: fingertips in the left image, thumb red, index blue
    image: ../datasets/wine_bottle/stereo/bottle/left.png
    recording: ../datasets/wine_bottle/recording.txt
    units: cm
  # --- horopter (paper V-A, Fig. 9): the verged pair keeps only what is nearer than the
  # fixation point (the bottle), the background goes black --------------------------------
  - op: read_stereo
    id: verged
    left: stereo/bottle_verged/left.png
    right: stereo/bottle_verged/right.png
    rig: stereo/bottle_verged/rig.json
    rectify: true
  - op: disparity
    id: verged_disparity
    method: sgbm
    num_disparities: 144
  - op: horopter                # fixation distance from the rig (vergence)
  - op: export_image
    image: segmented
    name: horopter_segmented
  # --- fusion, continued: fuse, the meshes and occupancy files, pictures -------------------
  - op: fuse_maps
  - op: export_fusion
  - op: render_fusion
    views: [iso, front]
