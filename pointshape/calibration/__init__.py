"""Calibration: the stereo rig (chessboard calibration, vergence, rectification), the marker
of the tracker sensor, and rigid transforms between point sets (tracker to camera).

The public surface is this package; the modules behind it are cut by concept:

- :mod:`~pointshape.calibration.stereo`: chessboard stereo calibration (OpenCV).
- :mod:`~pointshape.calibration.rig`: :class:`StereoRig` (files, vergence, rectification).
- :mod:`~pointshape.calibration.rigid`: Arun's SVD least-squares rigid transform, RANSAC.
- :mod:`~pointshape.calibration.marker`: white-tape marker detection and triangulation.
"""

from pointshape.calibration.marker import (
    MarkerCandidate,
    MarkerObservation,
    RigCameras,
    detect_marker,
    find_marker_candidates,
    locate_marker,
    project_points,
    read_rig_json,
    rig_cameras,
    triangulate_points,
)
from pointshape.calibration.rig import Rectification, RigConfig, StereoRig, load_rig
from pointshape.calibration.rigid import (
    check_spread,
    estimate_rigid_transform,
    ransac_rigid_transform,
    residuals,
    rms_error,
)
from pointshape.calibration.stereo import (
    StereoCalibration,
    board_points,
    calibrate_stereo,
    find_chessboard,
)

__all__ = [
    "MarkerCandidate", "MarkerObservation", "Rectification", "RigCameras", "RigConfig",
    "StereoCalibration", "StereoRig", "board_points", "calibrate_stereo", "check_spread",
    "detect_marker", "estimate_rigid_transform", "find_chessboard", "find_marker_candidates",
    "load_rig", "locate_marker", "project_points", "ransac_rigid_transform", "read_rig_json",
    "residuals", "rig_cameras", "rms_error", "triangulate_points",
]
