# A verged stereo head like the paper's (two Guppy cameras, 640x480, on a robotic head).
# The geometry below is the head at zero vergence; `vergence_deg` then turns each camera by
# half the angle about its own vertical axis, toward the other one (StereoRig.with_vergence).
# Load with: pointshape.calibration.load_rig("configs/devices/stereo_rig.yaml")
name: guppy_head
description: >
  Two 640x480 cameras 10 cm apart, verged to fixate at about 0.6 m. The intrinsics are
  nominal (the paper gives none); replace `left`/`right`/`baseline_m` by
  `calibration: path/to/stereo_calibration.json` (relative to this file) for a calibrated head.
image_size: [640, 480]
left: {fx: 535.0, fy: 535.0, cx: 319.5, cy: 239.5, dist: [0.0, 0.0, 0.0, 0.0, 0.0]}
right: {fx: 535.0, fy: 535.0, cx: 319.5, cy: 239.5, dist: [0.0, 0.0, 0.0, 0.0, 0.0]}
baseline_m: 0.10
# vergence angle between the optical axes; fixation at B / (2 tan(v/2)) = 0.60 m for 9.53 deg
vergence_deg: 9.527
# fixation_distance_m: 0.60   # optional: overrides the distance derived from the vergence
# pose of the left camera (at zero vergence) in the world frame: translation + z-y'-x'' Euler
camera_left2world:
  translation_m: [0.0, 0.0, 0.0]
  euler_zyx_deg: [0.0, 0.0, 0.0]
alpha: 0.0
