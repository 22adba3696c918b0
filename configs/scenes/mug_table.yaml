# Stereo scene: the mug of datasets/mug_session (handle away from the head) on the textured
# table before the textured wall, seen by the same head as the wine-bottle scene (two
# 640x480 cameras, 10 cm apart, parallel), aimed at the mug. Units: metres, pixels, degrees.
# Render with:
#   pointshape simulate-stereo configs/scenes/mug_table.yaml --out datasets/mug_session/stereo
name: mug_table
description: Mug on a table, its handle facing away from the stereo head (only touch sees it)
seed: 0
object: ../objects/mug_handle_away.yaml
object_feature_m: 0.006

rig:
  image_size: [640, 480]
  fx: 800.0
  baseline_m: 0.10
  position: [0.40, -0.72, 0.33]   # as in wine_bottle_table
  look_at: [0.40, 0.0, 0.06]      # the mug's middle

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
  - name: mug                 # parallel cameras: the pair is rectified as it is
    vergence_deg: 0.0
    noise_std: 0.0
    depth: true               # depth.npy: truth; disparity = fx B / depth
    disparity: false          # left out to keep the session small (derive it from depth.npy)

calibration: null             # the rig.json of the pair holds camera_left2world and tracker2camera

png_compression: 9
