# Touch + stereo of one session into per-sensor and fused occupancy maps and meshes
# (paper section V; docs/fusion.md). Default input: the shipped wine-bottle session. For
# another session laid out like datasets/wine_bottle (recording.txt, stereo/PAIR/...):
#   pointshape run pipelines/fusion.yaml --input datasets/mug_session/recording.txt \
#     --set read_stereo.left=stereo/PAIR/left.png --set read_stereo.right=stereo/PAIR/right.png \
#     --set read_stereo.rig=stereo/PAIR/rig.json --out runs/mug_fusion
name: fusion
description: Per-sensor occupancy maps of touch and stereo, their Bayesian fusion and meshes.
input: ../datasets/wine_bottle/recording.txt
steps:
  # --- touch: every sample (free space of the fingers) and the mixture's inlier contacts
  - op: read_tracker
    device: ../configs/devices/polhemus_liberty.yaml
    units: cm
    sample_rate_hz: 15
    sensor_offset_m: [0.0, 0.0, 0.006]
    output: samples
  - op: filter_outliers
    cloud: samples
    output: points
    method: statistical
    nb_neighbors: 20
    std_ratio: 3.0
  - op: retrieve_shapes         # labels: contacts (>= 0) and mixture outliers (-1)
    k0: 20
    features: extended
  - op: touch_map               # grid: the contacts' box + 3 cm, 2 mm voxels
    voxel_size: 0.002
    roi_margin_m: 0.03
  # --- vision: one stereo pair (paths relative to the input's folder)
  - op: read_stereo
    left: stereo/bottle/left.png
    right: stereo/bottle/right.png
    rig: stereo/bottle/rig.json
    rectify: true
  - op: disparity
    method: sgbm
    num_disparities: 144
  - op: stereo_map
    sigma_d_px: 0.25
  - op: stereo_cloud            # the stereo points, for the baselines (stereo.ply)
    output: stereo
    frame: world
    max_depth_m: 1.5
  # --- fusion, meshes, files, pictures
  - op: fuse_maps
    smoothing_voxels: 1.0
  - op: export_fusion
  - op: export_cloud            # touch points (points.ply) and stereo points (stereo.ply):
    name: points                # what `evaluate reconstruction --baselines` compares with
    formats: [ply]
  - op: export_cloud
    cloud: stereo
    name: stereo
    formats: [ply]
  - op: render_fusion
    views: [iso, front]
