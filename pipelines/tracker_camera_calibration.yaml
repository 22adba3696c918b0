# Tracker-camera calibration (paper section V-B) on the shipped simulated session:
# find the white-tape marker in each stereo pair and triangulate it, fit tracker2camera
# with Arun's SVD method (RANSAC drops wrong detections), measure the reprojection error
# against the number of points used (Fig. 12), and reproject the fingertip trace of the
# bottle recording into the left image of the bottle (Fig. 13).
#   pointshape run pipelines/tracker_camera_calibration.yaml --out outputs/tracker_camera
# Another session: --input SESSION_DIR (rig.json + positions CSV + left/right images).
name: tracker_camera_calibration
description: white-tape marker -> Arun (+RANSAC) -> reprojection error against N -> overlay
input: ../datasets/wine_bottle/stereo/calibration
seed: 0
steps:
  - op: detect_markers
    output: markers
    on_missing: skip
  - op: calibrate_tracker_camera
    markers: markers
    ransac_threshold_mm: 5.0
  - op: tracker_camera_error_vs_n
    markers: markers
    repeats: 20
    evaluate: all
  - op: fingertip_overlay
    image: ../datasets/wine_bottle/stereo/bottle/left.png
    recording: ../datasets/wine_bottle/recording.txt
    units: cm
