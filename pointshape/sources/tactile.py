"""Tactile points: tracker recording -> contact points -> world-frame point cloud.

The sensor sits on the fingernail; the point that touched the object is the skin
contact under it. With the sensor's local +z axis pointing from the fingernail through
the finger pad into the touched surface, a sensor mounted ``d`` metres above the skin
has the offset ``[0, 0, d]`` in its own frame (shared convention with ``pointshape.sim``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pointshape.cloud import check_points, to_cloud
from pointshape.errors import InputError
from pointshape.frames import check_transform, matrix_from_euler_zyx, transform_points
from pointshape.io.recording import TrackerRecording


def _check_offset(sensor_offset_m: np.typing.ArrayLike) -> np.ndarray:
    offset = np.asarray(sensor_offset_m, dtype=np.float64)
    if offset.shape != (3,):
        raise InputError(f"Expected sensor_offset_m of shape (3,), got shape {offset.shape}")
    if not np.all(np.isfinite(offset)):
        raise InputError(f"sensor_offset_m contains NaN or inf: {offset.tolist()}")
    return offset


def contact_points(
    position: np.typing.ArrayLike,
    euler_deg: np.typing.ArrayLike,
    sensor_offset_m: np.typing.ArrayLike,
) -> np.ndarray:
    """Skin contact points from sensor poses.

    .. math:: c_i = p_i + R(\\text{az}_i, \\text{el}_i, \\text{roll}_i)\\, o

    with ``R = frames.matrix_from_euler_zyx(euler_deg, degrees=True)`` (sensor axes to
    tracker axes) and ``o`` the offset in the sensor frame.

    Parameters
    ----------
    position : array-like, shape (n_points, 3)
        Sensor positions, tracker frame, metres.
    euler_deg : array-like, shape (n_points, 3)
        Polhemus Euler angles (azimuth, elevation, roll) of the sensors, degrees.
    sensor_offset_m : array-like, shape (3,)
        Vector from the sensor to the skin contact in the sensor frame, metres.

    Returns
    -------
    contacts : ndarray, shape (n_points, 3)
        Contact points, tracker frame, metres.

    Raises
    ------
    InputError
        Wrong shapes, NaN or inf.
    """
    p = check_points(position, min_points=0, name="position")
    e = np.asarray(euler_deg, dtype=np.float64)
    if e.shape != p.shape:
        raise InputError(
            f"Expected euler_deg of shape {p.shape} (one row per position), got shape {e.shape}"
        )
    if not np.all(np.isfinite(e)):
        raise InputError("euler_deg contains NaN or inf")
    offset = _check_offset(sensor_offset_m)
    if p.shape[0] == 0:
        return p.copy()
    R = matrix_from_euler_zyx(e, degrees=True).reshape(-1, 3, 3)
    return p + R @ offset


def recording_to_cloud(
    recording: TrackerRecording,
    tracker2world: np.typing.ArrayLike | None = None,
    sensor_offset_m: np.typing.ArrayLike | None = None,
):
    """The point cloud of a recording, world frame, metres.

    Parameters
    ----------
    recording : TrackerRecording
        Sensor samples in the tracker frame.
    tracker2world : array-like, shape (4, 4), optional
        Rigid transform tracker -> world; identity by default.
    sensor_offset_m : array-like, shape (3,), optional
        Sensor -> skin contact in the sensor frame (see :func:`contact_points`); ``None``
        keeps the sensor positions.

    Returns
    -------
    pcd : open3d.t.geometry.PointCloud
        One point per sample, with attributes ``station`` (int32, (n, 1)), ``time``
        (float64 seconds, (n, 1)), ``frame`` (int32, (n, 1)) and ``orientation``
        (float64, (n, 3)): the sensor's orientation **in the world frame**, like the
        positions, as z-y'-x'' Euler angles (azimuth, elevation, roll) in degrees:
        ``matrix_from_euler_zyx(orientation, degrees=True)`` maps sensor axes to world axes
        (``tracker2world``'s rotation times the recorded sensor-to-tracker rotation). With
        no rotation in ``tracker2world`` they are the recorded angles unchanged.
    """
    T = np.eye(4) if tracker2world is None else check_transform(tracker2world)
    position = check_points(recording.position, min_points=0, name="recording positions")
    if sensor_offset_m is not None:
        position = contact_points(position, recording.euler_deg, sensor_offset_m)
    world = transform_points(T, position)
    n = world.shape[0]
    euler = np.asarray(recording.euler_deg, dtype=np.float64).reshape(n, 3)
    if n and not np.array_equal(T[:3, :3], np.eye(3)):
        sensor2world = T[:3, :3] @ matrix_from_euler_zyx(euler, degrees=True).reshape(n, 3, 3)
        euler = np.degrees(Rotation.from_matrix(sensor2world).as_euler("ZYX"))
    return to_cloud(
        world,
        station=np.asarray(recording.station, dtype=np.int32).reshape(n, 1),
        time=np.asarray(recording.time, dtype=np.float64).reshape(n, 1),
        frame=np.asarray(recording.frame, dtype=np.int32).reshape(n, 1),
        orientation=euler,
    )
