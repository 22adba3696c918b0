# Stereo scene: the tactile dataset's wine bottle on a textured table before a textured
# wall, seen by a verged stereo head like the paper's (two 640x480 Guppy-like cameras,
# 10 cm apart), plus a tracker-camera calibration session (paper V-B, Fig. 11).
# Units: metres, pixels, degrees. World frame: the object file's (z up, table at z = 0).
# Render with:
#   pointshape simulate-stereo configs/scenes/wine_bottle_table.yaml --out datasets/wine_bottle/stereo
name: wine_bottle_table
description: Wine bottle on a table, parallel and verged pairs, 25-position marker session
seed: 0
object: ../objects/wine_bottle.yaml     # the bottle the tactile dataset explores (at x = 0.40)
object_feature_m: 0.006                 # coarsest texture feature on the bottle
# tracker2world: the object file's (identity: the tracker frame is the world frame)

rig:
  image_size: [640, 480]
  fx: 800.0                 # fy defaults to fx, the principal point to the image centre
  baseline_m: 0.10
  position: [0.40, -0.72, 0.33]   # midpoint between the camera centres
  look_at: [0.40, 0.0, 0.15]      # the bottle's middle; 0.742 m from the head

table:
  center: [0.40, -0.10, 0.0]
  size: [1.2, 0.9]
  color: [0.55, 0.40, 0.25]
  feature_m: 0.008
  contrast: 0.6
wall:
  center: [0.40, 0.35, 0.45]
  size: [1.6, 0.9]
  color: [0.45, 0.50, 0.58]
  feature_m: 0.012
  contrast: 0.6

pairs:
  - name: bottle              # parallel cameras: the pair is rectified as it is
    vergence_deg: 0.0
    noise_std: 0.0
    depth: true
    disparity: true
  - name: bottle_verged       # verged 6.7 deg, fixating 0.85 m away, just behind the bottle:
    fixation_distance_m: 0.85 # the bottle is in front of the horopter, the wall behind it
    noise_std: 0.0
    depth: false
    horopter_mask: true

calibration:
  name: calibration
  n_positions: 25
  vergence_deg: 0.0           # the paper calibrates with parallel cameras
  depth_range_m: [0.50, 0.90]
  margin_px: 50
  min_height_m: 0.04
  tracker_noise_rms_m: 0.0008 # Liberty static floor
  orientation_noise_deg: 0.2
  sensor_size_m: [0.028, 0.023, 0.015]
  tape_size_m: 0.014
  marker_offset_m: [0.0, 0.0, 0.0]
  max_tilt_deg: 20
  noise_std: 0.0

png_compression: 9
