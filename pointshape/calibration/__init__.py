"""Calibration: the stereo rig (chessboard calibration, vergence, rectification), the marker
of the tracker sensor, and rigid transforms between point sets (tracker to camera).

The public surface is this package; the modules behind it are cut by concept:

- :mod:`~pointshape.calibration.stereo`: chessboard stereo calibration (OpenCV).
- :mod:`~pointshape.calibration.rig`: :class:`StereoRig` (files, vergence, rectification).
- :mod:`~pointshape.calibration.rigid`: Arun's SVD least-squares rigid transform, RANSAC.
- :mod:`~pointshape.calibration.marker`: white-tape marker detection and triangulation.
- :mod:`~pointshape.calibration.tracker_camera`: the tracker-camera calibration (paper V-B):
  correspondences, sessions, ``tracker2camera``, error against N, overlays.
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
from pointshape.calibration.stereo import (
    StereoCalibration,
    board_points,
    calibrate_stereo,
    find_chessboard,
)
from pointshape.calibration.tracker_camera import (
    ErrorCurve,
    MarkerSession,
    Pairs,
    SessionObservations,
    TrackerCameraCalibration,
    calibrate_tracker_camera,
    calibration_summary,
    draw_disc,
    fingertip_overlay,
    format_pairs_csv,
    load_session,
    observe_session,
    overlay_points,
    pixels_of,
    plot_error_vs_n,
    random_workspace_points,
    read_pairs_csv,
    render_marker_pair,
    reprojection_error_vs_n,
    reprojection_errors,
    synthetic_rig,
    transform_error,
    write_pairs_csv,
    write_png,
    write_synthetic_session,
)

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
    # tracker-camera calibration
    "ErrorCurve",
    "MarkerSession",
    "Pairs",
    "SessionObservations",
    "TrackerCameraCalibration",
    "calibrate_tracker_camera",
    "calibration_summary",
    "draw_disc",
    "fingertip_overlay",
    "format_pairs_csv",
    "load_session",
    "observe_session",
    "overlay_points",
    "pixels_of",
    "plot_error_vs_n",
    "random_workspace_points",
    "read_pairs_csv",
    "render_marker_pair",
    "reprojection_error_vs_n",
    "reprojection_errors",
    "synthetic_rig",
    "transform_error",
    "write_pairs_csv",
    "write_png",
    "write_synthetic_session",
]
