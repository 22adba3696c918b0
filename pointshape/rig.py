"""The stereo rig: two calibrated cameras, their vergence, rectification and world pose.

One rig type for the whole package (calibration, the marker triangulation, the stereo
source, the simulator): :class:`StereoRig`. Its dictionary form (:meth:`StereoRig.to_dict`,
:meth:`StereoRig.from_dict`) is the rig JSON; files are read and written in one place,
:mod:`pointshape.io.rig` (JSON and the YAML device config).

Conventions (OpenCV's, which the stereo simulator and the calibration files use):

- pixel coordinates ``(u, v)`` with ``u`` to the right, ``v`` down; camera frames with
  ``x`` right, ``y`` down, ``z`` forward (the optical axis); metres.
- ``R``, ``T`` map the left camera frame into the right one:
  :math:`x_{right} = R\\,x_{left} + T`; for side-by-side cameras ``T`` is about
  ``(-baseline, 0, 0)``.
- ``camera_left2world`` (4x4) maps left-camera coordinates to the world frame;
  ``tracker2camera`` (4x4, optional) maps tracker coordinates to the left camera.

Vergence (the paper's robotic head): each camera turns by half the vergence angle
about its own vertical (``y``) axis, toward the other camera, so their optical axes
meet at the fixation point on the midline, ``B / (2 tan(v / 2))`` in front of the
baseline. :meth:`StereoRig.with_vergence` applies such a turn and recomputes the
rectification (``cv2.stereoRectify``), which turns both views back to parallel.

This module is part of the ground of the house: it imports only ``errors``, ``camera`` and
``frames``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pointshape.camera import check_intrinsics
from pointshape.errors import DataFormatError, InputError
from pointshape.frames import (
    check_matrix,
    check_transform,
    invert_transform,
    transform_from,
    transform_points,
)

__all__ = [
    "Rectification",
    "Side",
    "StereoRig",
    "as_rig",
    "check_dist",
    "matrix_about_y",
    "subtended_cos",
]

#: Which camera of the pair.
Side = Literal["left", "right"]


def matrix_about_y(angle_rad: float) -> np.ndarray:
    """Rotation matrix about the ``y`` axis: turns ``z`` toward ``x`` for a positive angle.

    Returns
    -------
    R : ndarray, shape (3, 3)
    """
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def check_dist(d: Any, name: str) -> np.ndarray:
    """OpenCV distortion coefficients as float64, shape (k,), k in 4, 5, 8, 12, 14."""
    d = np.asarray(d, dtype=np.float64).reshape(-1)
    if d.size not in (4, 5, 8, 12, 14):
        raise InputError(
            f"Expected {name} with 4, 5, 8, 12 or 14 coefficients (OpenCV), got {d.size}"
        )
    if not np.all(np.isfinite(d)):
        raise InputError(f"{name} contains NaN or inf")
    return d


@dataclass(frozen=True)
class Rectification:
    """Result of ``cv2.stereoRectify`` for a rig.

    Attributes
    ----------
    R1, R2 : ndarray, shape (3, 3)
        Rotations from the left / right camera frame to the rectified frames.
    P1, P2 : ndarray, shape (3, 4)
        Projection matrices of the rectified cameras (rectified left frame).
    Q : ndarray, shape (4, 4)
        Disparity-to-depth matrix: ``[X Y Z W]^T = Q [u v d 1]^T``, in the
        rectified left frame, metres.
    roi_left, roi_right : tuple of int
        Valid pixel rectangles ``(x, y, w, h)`` of the rectified images.
    """

    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    roi_left: tuple[int, int, int, int]
    roi_right: tuple[int, int, int, int]

    @property
    def focal_px(self) -> float:
        """Focal length of the rectified cameras, pixels."""
        return float(self.P1[0, 0])

    @property
    def baseline_m(self) -> float:
        """Distance between the rectified camera centres, metres."""
        return float(abs(self.P2[0, 3] / self.P2[0, 0]))

    @property
    def rectified2camera_left(self) -> np.ndarray:
        """4x4 transform from the rectified left frame (where ``Q`` puts points) to the left
        camera frame."""
        T = np.eye(4)
        T[:3, :3] = self.R1.T
        return T


@dataclass(eq=False)
class StereoRig:
    """Two calibrated cameras (OpenCV conventions, metres), their vergence and world pose.

    Parameters
    ----------
    image_size : (int, int) or None
        ``(width, height)`` in pixels; None only for a camera model read without one
        (:func:`as_rig`): triangulation needs no image size, rectification does.
    K_left, K_right : array-like, shape (3, 3)
        Camera matrices.
    dist_left, dist_right : array-like, shape (k,)
        OpenCV distortion coefficients (k = 4, 5, 8, 12 or 14).
    R : array-like, shape (3, 3)
        Rotation from the left to the right camera frame.
    T : array-like, shape (3,)
        Translation from the left to the right camera frame, metres.
    vergence_deg : float
        Current vergence angle (angle between the optical axes), degrees.
    fixation_distance_m : float, optional
        Distance of the fixation point from the baseline; default: from the vergence,
        ``B / (2 tan(v / 2))`` (infinite at zero vergence).
    camera_left2world : array-like, shape (4, 4)
        Pose of the left camera in the world frame (default identity).
    tracker2camera : array-like, shape (4, 4), optional
        Tracker frame to left camera frame.
    alpha : float
        Free scaling of the rectification (``cv2.stereoRectify``): 0 keeps only valid
        pixels, 1 keeps every source pixel.

    Notes
    -----
    The rectification and remap tables are computed once and cached: treat a rig as
    immutable and make changed ones with :meth:`with_vergence` or ``dataclasses.replace``.
    """

    image_size: tuple[int, int] | None
    K_left: np.ndarray
    dist_left: np.ndarray
    K_right: np.ndarray
    dist_right: np.ndarray
    R: np.ndarray
    T: np.ndarray
    vergence_deg: float = 0.0
    fixation_distance_m: float | None = None
    camera_left2world: np.ndarray = field(default_factory=lambda: np.eye(4))
    tracker2camera: np.ndarray | None = None
    alpha: float = 0.0
    _rect: Rectification | None = field(default=None, init=False, repr=False, compare=False)
    _maps: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.image_size is not None:
            size = tuple(int(v) for v in np.asarray(self.image_size).reshape(-1))
            if len(size) != 2 or min(size) <= 0:
                raise InputError(f"image_size must be [width, height] > 0, got {self.image_size}")
            self.image_size = (size[0], size[1])
        self.K_left = check_intrinsics(self.K_left, "K_left")
        self.K_right = check_intrinsics(self.K_right, "K_right")
        self.dist_left = check_dist(self.dist_left, "dist_left")
        self.dist_right = check_dist(self.dist_right, "dist_right")
        try:
            self.R = check_matrix(self.R)
        except InputError as exc:
            raise InputError(f"R (left to right camera): {exc}") from None
        T = np.asarray(self.T, dtype=np.float64).reshape(-1)
        if T.shape != (3,) or not np.all(np.isfinite(T)):
            raise InputError(f"Expected T of 3 finite numbers (metres), got {np.asarray(self.T)}")
        if np.linalg.norm(T) <= 0:
            raise InputError("T is zero: the two cameras are at the same place (no baseline)")
        self.T = T
        self.vergence_deg = float(self.vergence_deg)
        if not -90.0 < self.vergence_deg < 90.0:
            raise InputError(f"vergence_deg must be in (-90, 90) degrees, got {self.vergence_deg}")
        if self.fixation_distance_m is not None:
            f = float(self.fixation_distance_m)
            if not f > 0:
                raise InputError(f"fixation_distance_m must be > 0, got {f}")
            self.fixation_distance_m = f
        self.camera_left2world = check_transform(self.camera_left2world)
        if self.tracker2camera is not None:
            self.tracker2camera = check_transform(self.tracker2camera)
        if not -1.0 <= float(self.alpha) <= 1.0:
            raise InputError(f"alpha must be in [-1, 1], got {self.alpha}")

    # --- geometry -------------------------------------------------------------------------

    @property
    def baseline_m(self) -> float:
        """Distance between the camera centres, metres."""
        return float(np.linalg.norm(self.T))

    @property
    def left2right(self) -> np.ndarray:
        """4x4 transform ``camera_left2camera_right``."""
        return transform_from(self.R, self.T)

    @property
    def camera_right2world(self) -> np.ndarray:
        """Pose of the right camera in the world frame, 4x4."""
        return self.camera_left2world @ invert_transform(self.left2right)

    def camera(self, side: Side) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(K, dist, R, t)`` of camera ``"left"`` or ``"right"``; R, t map camera_left to it."""
        if side == "left":
            return self.K_left, self.dist_left, np.eye(3), np.zeros(3)
        if side == "right":
            return self.K_right, self.dist_right, self.R, self.T
        raise InputError(f"Expected camera 'left' or 'right', got {side!r}")

    def camera2world(self, side: Side) -> np.ndarray:
        """``camera_left2world`` or ``camera_right2world``, shape (4, 4)."""
        if side == "left":
            return self.camera_left2world
        if side == "right":
            return self.camera_right2world
        raise InputError(f"side must be 'left' or 'right', got {side!r}")

    def world2camera(self, side: Side) -> np.ndarray:
        """World to the left or right camera frame, shape (4, 4)."""
        return invert_transform(self.camera2world(side))

    @property
    def head2world(self) -> np.ndarray:
        """The head frame in the world, shape (4, 4): origin midway between the camera
        centres, ``x`` toward the right camera, ``z`` along the bisector of the optical axes.

        Exact for a rig whose two cameras are toed in symmetrically by ``vergence_deg``
        (the simulator's and :meth:`with_vergence`'s); for a calibrated rig with another
        ``R`` it is the left camera turned back by half the vergence and moved half the
        baseline to the right.
        """
        left2head = np.eye(4)
        left2head[:3, :3] = matrix_about_y(math.radians(self.vergence_deg) / 2.0)
        left2head[0, 3] = -self.baseline_m / 2.0
        return self.camera_left2world @ invert_transform(left2head)

    def project(self, points_world: np.typing.ArrayLike, side: Side = "left") -> np.ndarray:
        """Pixel coordinates (OpenCV convention, lens distortion applied) of world points.

        Parameters
        ----------
        points_world : array-like, shape (n, 3)
        side : {"left", "right"}

        Returns
        -------
        uv : ndarray, shape (n, 2)
        """
        cam = transform_points(self.world2camera(side), points_world)
        K, dist, _, _ = self.camera(side)
        if not np.any(dist):
            uvw = cam @ K.T
            return uvw[:, :2] / uvw[:, 2:3]
        import cv2

        uv, _ = cv2.projectPoints(cam.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, dist)
        return uv.reshape(-1, 2)

    @property
    def fixation_distance(self) -> float:
        """Fixation distance in metres: the stored one, else ``B / (2 tan(v/2))``, else inf."""
        if self.fixation_distance_m is not None:
            return self.fixation_distance_m
        if self.vergence_deg > 0:
            return self.baseline_m / (2.0 * math.tan(math.radians(self.vergence_deg) / 2.0))
        return math.inf

    def with_vergence(self, vergence_deg: float) -> StereoRig:
        """The same rig with both cameras turned to a new vergence angle.

        Each camera turns by half the change about its own vertical axis (its centre
        stays put), the left one toward the right camera (+y rotation) and the right one
        toward the left. With ``D = matrix_about_y(change / 2)``:

        .. math::
            R' = D R D, \\quad T' = D T, \\quad
            \\text{camera\\_left2world}' = \\text{camera\\_left2world}\\, D,
            \\quad \\text{tracker2camera}' = D^T\\, \\text{tracker2camera}

        The fixation distance follows the new vergence (a stored one is dropped) and
        the rectification is recomputed.

        Parameters
        ----------
        vergence_deg : float
            New vergence angle, degrees (0 = parallel optical axes).

        Returns
        -------
        rig : StereoRig
        """
        vergence_deg = float(vergence_deg)
        if not -90.0 < vergence_deg < 90.0:
            raise InputError(f"vergence_deg must be in (-90, 90) degrees, got {vergence_deg}")
        half = math.radians(vergence_deg - self.vergence_deg) / 2.0
        D = matrix_about_y(half)  # new left camera frame -> old left camera frame
        D4 = np.eye(4)
        D4[:3, :3] = D
        # right: new -> old is matrix_about_y(-half), so old -> new is its transpose, D
        return replace(
            self,
            R=D @ self.R @ D,
            T=D @ self.T,
            vergence_deg=vergence_deg,
            fixation_distance_m=None,
            camera_left2world=self.camera_left2world @ D4,
            tracker2camera=None
            if self.tracker2camera is None
            else invert_transform(D4) @ self.tracker2camera,
        )

    # --- rectification --------------------------------------------------------------------

    @property
    def rectification(self) -> Rectification:
        """``cv2.stereoRectify`` with zero disparity at infinity (computed once)."""
        if self._rect is None:
            import cv2

            if self.image_size is None:
                raise InputError("the rig has no image_size: it cannot be rectified")
            R1, R2, P1, P2, Q, roi1, roi2 = cv2.stereoRectify(
                self.K_left,
                self.dist_left,
                self.K_right,
                self.dist_right,
                self.image_size,
                self.R,
                self.T.reshape(3, 1),
                flags=cv2.CALIB_ZERO_DISPARITY,
                alpha=float(self.alpha),
            )
            self._rect = Rectification(
                R1, R2, P1, P2, Q, tuple(map(int, roi1)), tuple(map(int, roi2))
            )
        return self._rect

    @property
    def Q(self) -> np.ndarray:
        """Disparity-to-depth matrix of the rectified pair, shape (4, 4)."""
        return self.rectification.Q

    def rectify_maps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Remap tables ``(left_x, left_y, right_x, right_y)`` (``cv2.initUndistortRectifyMap``)."""
        if self._maps is None:
            import cv2

            r = self.rectification
            lx, ly = cv2.initUndistortRectifyMap(
                self.K_left, self.dist_left, r.R1, r.P1, self.image_size, cv2.CV_16SC2
            )
            rx, ry = cv2.initUndistortRectifyMap(
                self.K_right, self.dist_right, r.R2, r.P2, self.image_size, cv2.CV_16SC2
            )
            self._maps = (lx, ly, rx, ry)
        return self._maps

    def rectify(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Undistort and rectify an image pair (rows of the result are epipolar lines).

        Parameters
        ----------
        left, right : ndarray, shape (h, w) or (h, w, 3)
            Images of size ``image_size``.

        Returns
        -------
        left_rect, right_rect : ndarray, same shapes
        """
        import cv2

        lx, ly, rx, ry = self.rectify_maps()
        w, h = self.image_size
        for name, img in (("left", left), ("right", right)):
            if np.asarray(img).shape[:2] != (h, w):
                got = np.asarray(img).shape
                raise InputError(
                    f"{name} image has shape {got[:2]} (h, w); the rig's image_size is {w}x{h}"
                )
        return (
            cv2.remap(left, lx, ly, cv2.INTER_LINEAR),
            cv2.remap(right, rx, ry, cv2.INTER_LINEAR),
        )

    def rectify_points(self, points_px: np.ndarray, side: str = "left") -> np.ndarray:
        """Map raw pixel coordinates to rectified ones (``cv2.undistortPoints`` with R, P).

        Parameters
        ----------
        points_px : array-like, shape (n, 2)
        side : {"left", "right"}

        Returns
        -------
        rectified : ndarray, shape (n, 2)
        """
        import cv2

        pts = np.asarray(points_px, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise InputError(f"Expected points_px of shape (n, 2), got shape {pts.shape}")
        if side not in ("left", "right"):
            raise InputError(f"side must be 'left' or 'right', got {side!r}")
        r = self.rectification
        K, d, Rr, P = (
            (self.K_left, self.dist_left, r.R1, r.P1)
            if side == "left"
            else (self.K_right, self.dist_right, r.R2, r.P2)
        )
        out = cv2.undistortPoints(pts.reshape(-1, 1, 2), K, d, R=Rr, P=P)
        return out.reshape(-1, 2)

    def disparity_at_depth(self, depth_m: float | np.ndarray) -> float | np.ndarray:
        """Disparity (pixels, rectified pair) of a point at depth ``depth_m`` in the rectified
        left frame; 0 (or the principal-point offset) at infinity.

        From ``Q``: :math:`Z = Q_{23} / (Q_{32} d + Q_{33})`.
        """
        Q = self.Q
        z = np.asarray(depth_m, dtype=np.float64)
        with np.errstate(divide="ignore"):
            d = (Q[2, 3] / z - Q[3, 3]) / Q[3, 2]
        return float(d) if d.ndim == 0 else d

    # --- files ----------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The rig as JSON-ready lists (the keys the simulator writes)."""
        out: dict[str, Any] = {
            "image_size": None if self.image_size is None else list(self.image_size),
            "K_left": self.K_left.tolist(),
            "dist_left": self.dist_left.tolist(),
            "K_right": self.K_right.tolist(),
            "dist_right": self.dist_right.tolist(),
            "R": self.R.tolist(),
            "T": self.T.tolist(),
            "baseline_m": self.baseline_m,
            "vergence_deg": self.vergence_deg,
            "fixation_distance_m": (
                None if not math.isfinite(self.fixation_distance) else self.fixation_distance
            ),
            "camera_left2world": self.camera_left2world.tolist(),
        }
        if self.tracker2camera is not None:
            out["tracker2camera"] = self.tracker2camera.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | Path = "<dict>") -> StereoRig:
        """Build a rig from the JSON keys; errors name ``source`` and the key."""
        if not isinstance(data, dict):
            raise DataFormatError(
                f"expected a JSON object with rig keys, got {type(data).__name__}", path=source
            )
        required = ("image_size", "K_left", "dist_left", "K_right", "dist_right", "R", "T")
        missing = [k for k in required if k not in data]
        if missing:
            raise DataFormatError(
                f"rig is missing key(s) {', '.join(missing)}; a rig needs {', '.join(required)}",
                path=source,
            )
        kwargs = {k: data[k] for k in required}
        for k in ("vergence_deg", "fixation_distance_m", "camera_left2world", "tracker2camera"):
            if data.get(k) is not None:
                kwargs[k] = data[k]
        try:
            return cls(**kwargs)
        except (InputError, TypeError, ValueError) as exc:
            raise DataFormatError(f"invalid rig: {exc}", path=source) from None


def subtended_cos(points: np.ndarray, right_centre: np.typing.ArrayLike) -> np.ndarray:
    """Cosine of the angle the two camera centres subtend at each point (the horopter test).

    The left centre is the origin of the points' frame, the right one ``right_centre``; a
    point is in front of the Vieth-Mueller circle through the fixation point when this
    angle exceeds the vergence angle (inscribed-angle theorem).

    Parameters
    ----------
    points : ndarray, shape (..., 3)
    right_centre : array-like, shape (3,)

    Returns
    -------
    cos : ndarray, shape (...)
        NaN where a point sits on a camera centre.
    """
    a = np.asarray(points, dtype=np.float64)
    c = a - np.asarray(right_centre, dtype=np.float64)
    return (a * c).sum(axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(c, axis=-1))


#: Keys a rig mapping needs for :func:`as_rig` (and their shapes).
_CAMERA_KEYS = {"K_left": (3, 3), "K_right": (3, 3), "R": (3, 3), "T": (3,)}


def as_rig(rig: StereoRig | Mapping[str, Any], source: str = "rig") -> StereoRig:
    """A :class:`StereoRig` from a rig or from a mapping of its fields (the rig JSON keys).

    Lenient where :meth:`StereoRig.from_dict` is strict: only ``K_left``, ``K_right``, ``R``
    and ``T`` are needed; distortion defaults to zeros and ``image_size`` to None.

    Raises
    ------
    InputError
        A field is missing, has the wrong shape, or holds NaN/inf (the message names
        ``source`` and the key).
    """
    if isinstance(rig, StereoRig):
        return rig
    if not isinstance(rig, Mapping):
        raise InputError(f"{source}: expected a StereoRig or a mapping, got {type(rig).__name__}")
    arrays: dict[str, Any] = {}
    for key, shape in _CAMERA_KEYS.items():
        value = rig.get(key)
        if value is None:
            raise InputError(f"{source}: missing {key!r} (expected shape {shape})")
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{source}: {key!r} is not numeric (expected shape {shape})") from None
        if key == "T":
            arr = arr.reshape(-1)
        if arr.shape != shape:
            raise InputError(f"{source}: {key!r} has shape {arr.shape}, expected {shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{source}: {key!r} contains NaN or inf")
        arrays[key] = arr
    for key in ("dist_left", "dist_right"):
        value = rig.get(key)
        arr = np.zeros(5) if value is None else np.asarray(value, dtype=np.float64).reshape(-1)
        if arr.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(arr)):
            raise InputError(
                f"{source}: {key!r} must hold 4, 5, 8, 12 or 14 finite numbers, got {arr.size}"
            )
        arrays[key] = arr
    size = rig.get("image_size")
    if size is not None:
        size = tuple(int(v) for v in np.asarray(size).reshape(-1))
        if len(size) != 2 or min(size) <= 0:
            raise InputError(f"{source}: 'image_size' must be [width, height], got {list(size)}")
    extra = {
        k: rig[k]
        for k in ("vergence_deg", "camera_left2world", "tracker2camera")
        if rig.get(k) is not None
    }
    try:
        return StereoRig(image_size=size, **arrays, **extra)
    except InputError as exc:
        raise exc.add_context(key=source) from None
