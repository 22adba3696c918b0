"""Calibration: the stereo rig (chessboard calibration, vergence, rectification), the marker
of the tracker sensor, and rigid transforms between point sets (tracker to camera).

The public surface is this package; the modules behind it are cut by concept:

- :mod:`~pointshape.calibration.stereo`: chessboard stereo calibration (OpenCV).
- :mod:`~pointshape.calibration.rig`: re-exports the one rig type,
  :class:`pointshape.rig.StereoRig`, and its files (:mod:`pointshape.io.rig`).
- :mod:`~pointshape.calibration.rigid`: Arun's SVD least-squares rigid transform, RANSAC.
- :mod:`~pointshape.calibration.marker`: white-tape marker detection and triangulation.
- :mod:`~pointshape.calibration.session`: tracker-camera session folders, marker observation.
- :mod:`~pointshape.calibration.tracker_camera`: the tracker-camera calibration (paper V-B):
  ``tracker2camera``, reprojection errors, error against N.

Elsewhere: the pairs CSV (:mod:`pointshape.io.pairs`), the Fig. 12 / 13 figures
(:mod:`pointshape.render.calibration`), synthetic sessions
(:mod:`pointshape.sim.marker_session`).
"""

from pointshape.calibration.marker import (
    MarkerCandidate,
    MarkerObservation,
    detect_marker,
    find_marker_candidates,
    locate_marker,
    project_points,
    triangulate_points,
)
from pointshape.calibration.rig import (
    Rectification,
    RigConfig,
    StereoRig,
    as_rig,
    load_rig,
    read_rig_json,
    write_rig_json,
)
from pointshape.calibration.rigid import (
    check_spread,
    estimate_rigid_transform,
    ransac_rigid_transform,
    residuals,
    rms_error,
)
from pointshape.calibration.session import (
    MarkerSession,
    SessionObservations,
    load_session,
    observe_session,
)
from pointshape.calibration.stereo import (
    StereoCalibration,
    board_points,
    calibrate_stereo,
    find_chessboard,
)
from pointshape.calibration.tracker_camera import (
    ErrorCurve,
    TrackerCameraCalibration,
    calibrate_tracker_camera,
    calibration_summary,
    pixels_of,
    reprojection_error_vs_n,
    reprojection_errors,
    transform_error,
)
from pointshape.io.pairs import Pairs, format_pairs_csv, read_pairs_csv, write_pairs_csv

__all__ = [
    # stereo rig and chessboard calibration
    "Rectification",
    "RigConfig",
    "StereoCalibration",
    "StereoRig",
    "board_points",
    "calibrate_stereo",
    "find_chessboard",
    "as_rig",
    "load_rig",
    "read_rig_json",
    "write_rig_json",
    # rigid transforms
    "check_spread",
    "estimate_rigid_transform",
    "ransac_rigid_transform",
    "residuals",
    "rms_error",
    # marker
    "MarkerCandidate",
    "MarkerObservation",
    "detect_marker",
    "find_marker_candidates",
    "locate_marker",
    "project_points",
    "triangulate_points",
    # tracker-camera calibration (sessions, pairs files, the transform, error against N)
    "ErrorCurve",
    "MarkerSession",
    "Pairs",
    "SessionObservations",
    "TrackerCameraCalibration",
    "calibrate_tracker_camera",
    "calibration_summary",
    "format_pairs_csv",
    "load_session",
    "observe_session",
    "pixels_of",
    "read_pairs_csv",
    "reprojection_error_vs_n",
    "reprojection_errors",
    "transform_error",
    "write_pairs_csv",
]
