name: stereo_calibration
description: >
  Chessboard stereo calibration (OpenCV; what the Bouguet toolbox did in the paper) of the
  left<N>/right<N> pairs in the input folder: intrinsics, distortion, R, T, E, F, rectification.
  Writes stereo_calibration.yml (OpenCV FileStorage), stereo_calibration.json (rig keys, RMS,
  per-view errors) and rectified_pair.png (first used pair, rectified, with horizontal lines).
input: ../datasets/opencv_samples
steps:
  - op: calibrate_stereo
    board: [9, 6]      # inner corners: columns, rows
    square: 0.030      # metres (Bouguet's board)
  - op: export_image
    image: rectified_pair
    lines: 16
