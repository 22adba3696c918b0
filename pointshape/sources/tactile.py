"""Tactile points: tracker recording -> contact points -> world-frame point cloud.

The sensor sits on the fingernail; the point that touched the object is the skin
contact under it. With the sensor's local +z axis pointing from the fingernail through
the finger pad into the touched surface, a sensor mounted ``d`` metres above the skin
has the offset ``[0, 0, d]`` in its own frame (shared convention with ``pointshape.sim``).
"""

from __future__ import annotations

from dataclasses import dataclass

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


# --- evidence for fusion --------------------------------------------------------------------

#: Tracker error model of the Polhemus Liberty (paper section III-A; the simulator's
#: ``pointshape.sim.noise`` uses the same numbers): 3-D RMS error
#: ``sqrt(floor^2 + (slope * speed)^2)``, floor 0.8 mm, slope 0.0221 cm per 10 cm/s.
FLOOR_RMS_M = 8e-4
RMS_PER_SPEED_S = 2.21e-3


@dataclass(frozen=True)
class ContactSet:
    """Touch evidence of surface: contact points, inward normals, per-point uncertainty.

    Attributes
    ----------
    points : ndarray, shape (n, 3)
        Skin contact points, world frame, metres.
    normals : ndarray, shape (n, 3)
        Unit vectors into the touched object (the sensor's +z axis).
    sigma : ndarray, shape (n,)
        Per-axis standard deviation of each point, metres (tracker error model).
    """

    points: np.ndarray
    normals: np.ndarray
    sigma: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        n = np.asarray(self.normals, dtype=np.float64).reshape(-1, 3)
        s = np.asarray(self.sigma, dtype=np.float64).reshape(-1)
        if not (n.shape == p.shape and s.shape == (p.shape[0],)):
            raise InputError(
                f"Expected points and normals of shape (n, 3) and sigma of shape (n,), "
                f"got {p.shape}, {n.shape}, {s.shape}"
            )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n)) and np.all(np.isfinite(s))):
            raise InputError("contacts contain NaN or inf")
        norm = np.linalg.norm(n, axis=1)
        if np.any(norm < 1e-9) or np.any(s <= 0):
            raise InputError("contact normals must be non-zero and sigma > 0")
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "normals", n / norm[:, None])
        object.__setattr__(self, "sigma", s)

    def __len__(self) -> int:
        return int(self.points.shape[0])


@dataclass(frozen=True)
class SweptVolume:
    """Touch evidence of free space: capsules the fingers and sensors passed through.

    Attributes
    ----------
    starts, ends : ndarray, shape (m, 3)
        Segment end points, world frame, metres (a segment may be a single point).
    radius : ndarray, shape (m,)
        Capsule radius of each segment, metres (0: the segment alone).
    """

    starts: np.ndarray
    ends: np.ndarray
    radius: np.ndarray | float = 0.0

    def __post_init__(self) -> None:
        a = np.asarray(self.starts, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(self.ends, dtype=np.float64).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(self.radius, dtype=np.float64), (a.shape[0],)).copy()
        if a.shape != b.shape:
            raise InputError(f"segment starts {a.shape} and ends {b.shape} differ")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(r))):
            raise InputError("segments contain NaN or inf")
        if np.any(r < 0):
            raise InputError(f"capsule radii must be >= 0 m, got minimum {float(r.min()):g}")
        object.__setattr__(self, "starts", a)
        object.__setattr__(self, "ends", b)
        object.__setattr__(self, "radius", r)

    def __len__(self) -> int:
        return int(self.starts.shape[0])


def tracker_sigma(
    speed: np.typing.ArrayLike,
    floor_rms_m: float = FLOOR_RMS_M,
    rms_per_speed_s: float = RMS_PER_SPEED_S,
) -> np.ndarray:
    """Per-axis position standard deviation (m) at ``speed`` (m/s): 3-D RMS / sqrt(3)."""
    v = np.asarray(speed, dtype=np.float64)
    if floor_rms_m <= 0 or rms_per_speed_s < 0:
        raise InputError(
            f"floor_rms_m must be > 0 and rms_per_speed_s >= 0, got {floor_rms_m}, "
            f"{rms_per_speed_s}"
        )
    return np.sqrt(floor_rms_m**2 + (rms_per_speed_s * v) ** 2) / np.sqrt(3.0)


def touch_evidence(
    contacts: np.typing.ArrayLike,
    euler_deg: np.typing.ArrayLike,
    sensor_offset_m: np.typing.ArrayLike,
    station: np.typing.ArrayLike,
    time: np.typing.ArrayLike,
    in_contact: np.typing.ArrayLike,
    tracker2world: np.typing.ArrayLike | None = None,
    clearance_m: float = 0.002,
    floor_rms_m: float = FLOOR_RMS_M,
    rms_per_speed_s: float = RMS_PER_SPEED_S,
    max_step_m: float = 0.03,
) -> tuple[ContactSet, SweptVolume]:
    """Contacts and swept free space of a recording, for fusion.

    - Contacts: the samples flagged ``in_contact`` (e.g. the mixture's inliers), their
      inward normal the sensor's +z axis, their uncertainty the tracker error model at
      each sample's speed (from consecutive sensor positions of its station).
    - Free space: the path of each sensor between consecutive samples (the sensor sits on
      the nail, outside the object, even in contact) as a capsule of radius
      ``|sensor_offset_m| - clearance_m``: the fingertip around the sensor, which reaches
      down to ``clearance_m`` above the skin point; and for every sample the finger
      segment from the sensor toward the skin point, stopping ``clearance_m`` before it.
      Steps longer than ``max_step_m`` (a gap in the recording) are left out.

    Parameters
    ----------
    contacts : array-like, shape (n, 3)
        Skin points (``recording_to_cloud`` with the sensor offset), world frame.
    euler_deg : array-like, shape (n, 3)
        Sensor Euler angles, tracker frame (the cloud's ``orientation`` attribute).
    sensor_offset_m : array-like, shape (3,)
        Sensor -> skin contact, sensor frame.
    station, time : array-like, shape (n,)
    in_contact : array-like of bool, shape (n,)
    tracker2world : array-like, shape (4, 4), optional
    clearance_m : float
        Free space stops this far before a contact along the finger.
    max_step_m : float
        Longest sensor step taken as swept free space.
    floor_rms_m, rms_per_speed_s : float
        Tracker error model (3-D RMS floor and slope).

    Returns
    -------
    ContactSet, SweptVolume
    """
    c = check_points(contacts, min_points=0, name="contacts")
    n = c.shape[0]
    e = np.asarray(euler_deg, dtype=np.float64).reshape(-1, 3)
    st = np.asarray(station).reshape(-1)
    t = np.asarray(time, dtype=np.float64).reshape(-1)
    touch = np.asarray(in_contact, dtype=bool).reshape(-1)
    if not (e.shape[0] == st.shape[0] == t.shape[0] == touch.shape[0] == n):
        raise InputError(
            f"Expected one orientation, station, time and contact flag per point ({n}), got "
            f"{e.shape[0]}, {st.shape[0]}, {t.shape[0]}, {touch.shape[0]}"
        )
    if not (np.isfinite(clearance_m) and clearance_m >= 0):
        raise InputError(f"clearance_m must be >= 0, got {clearance_m}")
    offset = _check_offset(sensor_offset_m)
    T = np.eye(4) if tracker2world is None else check_transform(tracker2world)
    R = (
        T[:3, :3] @ matrix_from_euler_zyx(e, degrees=True).reshape(-1, 3, 3)
        if n
        else np.zeros((0, 3, 3))
    )
    sensors = c - R @ offset
    axis = R[:, :, 2]  # the finger's +z, into the surface
    speed = np.zeros(n)
    starts, ends = [], []
    for s in np.unique(st):
        idx = np.flatnonzero(st == s)
        idx = idx[np.argsort(t[idx], kind="stable")]
        if len(idx) > 1:
            d = np.linalg.norm(np.diff(sensors[idx], axis=0), axis=1)
            dt = np.maximum(np.diff(t[idx]), 1e-9)
            v = d / dt
            speed[idx] = np.concatenate([[v[0]], np.maximum(v[:-1], v[1:]), [v[-1]]])
            ok = d <= max_step_m
            starts.append(sensors[idx[:-1]][ok])
            ends.append(sensors[idx[1:]][ok])
    rho = max(float(np.linalg.norm(offset)) - clearance_m, 0.0)
    radius = [np.full(len(a), rho) for a in starts]
    depth = np.linalg.norm(c - sensors, axis=1)
    stop = np.maximum(depth - clearance_m, 0.0)
    starts.append(sensors)
    ends.append(sensors + axis * stop[:, None])
    radius.append(np.zeros(n))
    normals = axis[touch] if n else np.zeros((0, 3))
    sigma = tracker_sigma(speed[touch], floor_rms_m, rms_per_speed_s)
    return (
        ContactSet(c[touch], normals, sigma),
        SweptVolume(np.concatenate(starts), np.concatenate(ends), np.concatenate(radius)),
    )


def select_contacts(
    points: np.typing.ArrayLike,
    candidates: np.typing.ArrayLike,
    anchors: np.typing.ArrayLike,
    near_m: float = 0.01,
) -> np.ndarray:
    """Contacts among the samples: the ``candidates`` (e.g. the mixture's inliers) linked to
    an ``anchor`` (e.g. a point of a retrieved primitive) by a chain of candidates, each
    within ``near_m`` of the next.

    The mixture keeps dense clusters of samples as inliers, such as a hand resting before
    the approach; linking them to the retrieved object drops those, and keeps parts that
    no primitive explains (a mug's handle, a bottle's shoulder) when traced continuously.

    Returns
    -------
    mask : ndarray of bool, shape (n,)
    """
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    p = check_points(points, min_points=0, name="points")
    cand = np.asarray(candidates, dtype=bool).reshape(-1)
    anc = np.asarray(anchors, dtype=bool).reshape(-1)
    if not (cand.shape == anc.shape == (p.shape[0],)):
        raise InputError(
            f"Expected one candidate and anchor flag per point ({p.shape[0]}), got "
            f"{cand.shape[0]}, {anc.shape[0]}"
        )
    if not (np.isfinite(near_m) and near_m >= 0):
        raise InputError(f"near_m must be >= 0, got {near_m}")
    idx = np.flatnonzero(cand)
    if not anc.any() or idx.size == 0:
        return cand.copy()
    graph = cKDTree(p[idx]).sparse_distance_matrix(
        cKDTree(p[idx]), near_m, output_type="coo_matrix"
    )
    _, comp = connected_components(graph, directed=False)
    linked = np.isin(comp, np.unique(comp[anc[idx]]))
    out = np.zeros(p.shape[0], dtype=bool)
    out[idx[linked]] = True
    return out
