"""Cameras for renders: pinhole intrinsics, look-at poses, and a view that frames an object.

Conventions are OpenCV's (the stereo code uses them too): camera frame ``x`` right,
``y`` down, ``z`` forward; pixel ``(u, v)`` with the centre of the top-left pixel at
``(0, 0)``; ``world2camera`` maps world coordinates to camera coordinates.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pointshape.camera import check_intrinsics
from pointshape.errors import InputError

#: Directions from the object's centre toward the camera for the named views
#: (world frame, z up), and the world direction that appears up in the image.
_VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    # azimuth -45 deg (front right), elevation 30 deg: an isometric-ish view
    "iso": ((0.6123724, -0.6123724, 0.5), (0.0, 0.0, 1.0)),
    "front": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    "top": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
}
VIEW_NAMES = tuple(_VIEWS)


@dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera for one render.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        Intrinsics, pixels (OpenCV convention).
    world2camera : ndarray, shape (4, 4)
        Extrinsics: world coordinates to camera coordinates.
    width, height : int
        Image size in pixels.
    near, far : float
        Clipping distances along the optical axis, metres.
    """

    K: np.ndarray
    world2camera: np.ndarray
    width: int
    height: int
    near: float = 0.01
    far: float = 100.0

    def project(self, points: np.typing.ArrayLike) -> np.ndarray:
        """Pixel coordinates of world points, shape (n_points, 2)."""
        from pointshape.cloud import check_points

        pts = check_points(points, min_points=0)
        cam = pts @ self.world2camera[:3, :3].T + self.world2camera[:3, 3]
        uvw = cam @ self.K.T
        with np.errstate(divide="ignore", invalid="ignore"):
            return uvw[:, :2] / uvw[:, 2:3]


def check_image_size(width: int, height: int) -> tuple[int, int]:
    """Validate an image size in pixels (1 .. 8192 each)."""
    try:
        w, h = int(width), int(height)
    except (TypeError, ValueError):
        raise InputError(f"image size must be integers, got {width!r} x {height!r}") from None
    if w != width or h != height or not (1 <= w <= 8192 and 1 <= h <= 8192):
        raise InputError(f"image size must be whole pixels in 1..8192, got {width} x {height}")
    return w, h


def intrinsics_from_fov(width: int, height: int, fov_deg: float = 30.0) -> np.ndarray:
    """Square-pixel intrinsics with the vertical field of view ``fov_deg``, centred.

    Returns
    -------
    K : ndarray, shape (3, 3)
    """
    w, h = check_image_size(width, height)
    if not 1.0 <= float(fov_deg) <= 170.0:
        raise InputError(f"fov_deg must be in [1, 170] degrees, got {fov_deg}")
    f = (h / 2.0) / np.tan(np.radians(fov_deg) / 2.0)
    return np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])


def look_at(
    eye: np.typing.ArrayLike, center: np.typing.ArrayLike, up: np.typing.ArrayLike = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """``world2camera`` of a camera at ``eye`` looking at ``center`` with ``up`` up in the image.

    Parameters
    ----------
    eye, center, up : array-like, shape (3,)
        World coordinates (``up`` a direction).

    Returns
    -------
    world2camera : ndarray, shape (4, 4)
    """
    eye = np.asarray(eye, dtype=np.float64).reshape(-1)
    center = np.asarray(center, dtype=np.float64).reshape(-1)
    up = np.asarray(up, dtype=np.float64).reshape(-1)
    for name, v in (("eye", eye), ("center", center), ("up", up)):
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise InputError(f"Expected {name} as 3 finite numbers, got {v.tolist()}")
    z = center - eye
    if np.linalg.norm(z) < 1e-12:
        raise InputError("eye and center coincide: the view direction is undefined")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9 * max(np.linalg.norm(up), 1e-300):
        raise InputError(f"up {up.tolist()} is parallel to the view direction {z.tolist()}")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # image down
    world2camera = np.eye(4)
    world2camera[:3, :3] = np.vstack([x, y, z])
    world2camera[:3, 3] = -world2camera[:3, :3] @ eye
    return world2camera


def robust_bounds(points: np.typing.ArrayLike, trim: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box of the points, ignoring the fraction ``trim`` farthest from the median.

    A few outliers (lift-offs, approach paths) then do not shrink the object in the frame.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
    trim : float
        Fraction in [0, 0.5) of the points, farthest from the median, left out.

    Returns
    -------
    lo, hi : ndarray, shape (3,)
    """
    from pointshape.cloud import check_points

    pts = check_points(points, min_points=1)
    if not 0.0 <= trim < 0.5:
        raise InputError(f"trim must be in [0, 0.5), got {trim}")
    if trim > 0 and pts.shape[0] > 1:
        d = np.linalg.norm(pts - np.median(pts, axis=0), axis=1)
        keep = d <= np.quantile(d, 1.0 - trim)
        pts = pts[keep]
    return pts.min(axis=0), pts.max(axis=0)


def support_axes(
    normal: np.typing.ArrayLike,
    plane_point: np.typing.ArrayLike,
    center: np.typing.ArrayLike,
    sensor: np.typing.ArrayLike = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """View axes of a scan in its sensor's frame: up along a support plane, front from the sensor.

    A camera or depth scan's frame is not z-up (PCL's stereo scans: y down, z forward), so
    its named views would show a mug hanging below its table. Up is the support plane's
    normal turned toward the sensor's side of it, forward the direction from the sensor to
    ``center`` made level (the "front" view then looks from the sensor's side).

    Returns
    -------
    axes : ndarray, shape (3, 3)
        Rows: the world directions of the view frame's right, forward and up (a rotation).
    """
    up = np.asarray(normal, dtype=np.float64).reshape(3)
    up = up / np.linalg.norm(up)
    if up @ (np.asarray(sensor, dtype=np.float64) - np.asarray(plane_point, dtype=np.float64)) < 0:
        up = -up
    ahead = np.asarray(center, dtype=np.float64) - np.asarray(sensor, dtype=np.float64)
    forward = ahead - (ahead @ up) * up
    if np.linalg.norm(forward) < 1e-9 * max(np.linalg.norm(ahead), 1e-300):
        forward = np.cross(up, np.eye(3)[int(np.argmin(np.abs(up)))])  # looking straight down
    forward = forward / np.linalg.norm(forward)
    return np.array([np.cross(forward, up), forward, up])


def frame_view(
    points: np.typing.ArrayLike,
    view: str = "iso",
    width: int = 1280,
    height: int = 960,
    fov_deg: float = 30.0,
    fill: float = 0.85,
    trim: float = 0.01,
    axes: np.typing.ArrayLike | None = None,
) -> PinholeCamera:
    """A camera that looks at the points from a named direction and fills the frame with them.

    The box of the points (robust: :func:`robust_bounds`) is centred in the image and
    the camera backs off just far enough that all eight corners fit in ``fill`` of the
    frame's width and height.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        World coordinates (z up).
    view : {"iso", "front", "top"}
        From the front right and above (azimuth -45 deg, elevation 30 deg), from -y,
        or from above with +y up in the image.
    width, height : int
        Image size, pixels.
    fov_deg : float
        Vertical field of view.
    fill : float
        Fraction in (0, 1] of the frame the object's box may fill.
    trim : float
        Fraction of far points ignored (see :func:`robust_bounds`).
    axes : array-like, shape (3, 3), optional
        Rows: the world directions that the views take as right, forward (+y) and up (+z);
        default the world's own (z up). See :func:`support_axes`.

    Returns
    -------
    camera : PinholeCamera
    """
    if view not in _VIEWS:
        raise InputError(
            f"unknown view {view!r}; expected one of {', '.join(VIEW_NAMES)} or a camera mapping"
        )
    if not 0.0 < fill <= 1.0:
        raise InputError(f"fill must be in (0, 1], got {fill}")
    K = intrinsics_from_fov(width, height, fov_deg)
    lo, hi = robust_bounds(points, trim)
    half = np.maximum((hi - lo) / 2.0, 0.005)  # at least 1 cm across
    center = (lo + hi) / 2.0
    back, up = (np.asarray(v, dtype=np.float64) for v in _VIEWS[view])
    if axes is not None:
        A = np.asarray(axes, dtype=np.float64)
        if A.shape != (3, 3) or not np.allclose(A @ A.T, np.eye(3), atol=1e-6):
            raise InputError(f"axes must be a 3 x 3 rotation (rows right, forward, up), got {A}")
        back, up = back @ A, up @ A
    back = back / np.linalg.norm(back)
    R = look_at(center + back, center, up)[:3, :3]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    rel = (corners * half) @ R.T  # corners in camera axes, relative to the centre
    tan_x = (width / 2.0) / K[0, 0] * fill
    tan_y = (height / 2.0) / K[1, 1] * fill
    # a corner at (x, y, z) fits if |x| <= tan_x (d + z): d >= |x| / tan_x - z
    d = float(
        max(
            np.max(np.abs(rel[:, 0]) / tan_x - rel[:, 2]),
            np.max(np.abs(rel[:, 1]) / tan_y - rel[:, 2]),
        )
    )
    eye = center + back * d
    radius = float(np.linalg.norm(half))
    near = max(1e-3, 0.5 * (d - radius))
    far = 2.0 * (d + radius) + 1.0
    return PinholeCamera(K, look_at(eye, center, up), width, height, near, far)


def camera_from_mapping(
    spec: Mapping[str, Any], width: int, height: int, points: np.typing.ArrayLike | None = None
) -> PinholeCamera:
    """A camera from a mapping: ``{"K", "world2camera", "near"?, "far"?}`` (pinhole) or
    ``{"eye", "center", "up"?, "fov_deg"?}`` (look-at)."""
    unknown = set(spec) - {"K", "world2camera", "near", "far", "eye", "center", "up", "fov_deg"}
    if unknown:
        raise InputError(
            f"unknown camera key(s) {', '.join(sorted(unknown))}; expected K and "
            "world2camera, or eye, center, up and fov_deg"
        )
    near = float(spec.get("near", 0.01))
    far = float(spec.get("far", 100.0))
    if not 0.0 < near < far:
        raise InputError(f"camera clipping needs 0 < near < far, got near={near}, far={far}")
    if "K" in spec or "world2camera" in spec:
        from pointshape.frames import check_transform

        if "K" not in spec or "world2camera" not in spec:
            raise InputError("a pinhole camera needs both K (3x3) and world2camera (4x4)")
        return PinholeCamera(
            check_intrinsics(spec["K"]),
            check_transform(spec["world2camera"]),
            *check_image_size(width, height),
            near,
            far,
        )
    if "eye" not in spec or "center" not in spec:
        raise InputError("a look-at camera needs eye and center (and optionally up, fov_deg)")
    K = intrinsics_from_fov(width, height, float(spec.get("fov_deg", 30.0)))
    return PinholeCamera(
        K, look_at(spec["eye"], spec["center"], spec.get("up", (0, 0, 1))), width, height, near, far
    )
