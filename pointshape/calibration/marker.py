"""Find the white-tape marker of the tracker sensor in stereo images and triangulate it.

The paper (section V-B, Fig. 11) puts white tape on the dark tracker sensor,
finds this bright "mark" in the left and right images and triangulates it into
the camera frame; each marker centre, paired with the tracker's reading of the
sensor at the same instant, is one correspondence of the tracker-camera
calibration.

Detection (OpenCV): a threshold halfway between the background level and the
brightest spot, connected components, shape and size filters (area, aspect
ratio and fill of the moment ellipse), and an intensity-weighted sub-pixel
centroid. Triangulation (OpenCV): undistort the two centroids with the rig's
intrinsics and distortion, then ``cv2.triangulatePoints`` with the normalised
projection matrices ``[I | 0]`` and ``[R | T]`` — the point comes out in the
``camera_left`` frame, in metres.

A *rig* here is a :class:`pointshape.rig.StereoRig` (OpenCV: ``x_right = R x_left + T``,
metres), or a mapping of its fields that :func:`pointshape.rig.as_rig` turns into one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from pointshape.errors import InputError
from pointshape.rig import Rectification, StereoRig, as_rig


def project_points(
    points: np.typing.ArrayLike, rig: StereoRig | Mapping[str, Any], camera: str = "left"
) -> np.ndarray:
    """Project points given in the camera_left frame into the left or right image.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        Metres, camera_left frame.
    rig : stereo rig
        See the module docstring.
    camera : {"left", "right"}

    Returns
    -------
    uv : ndarray, shape (n_points, 2)
        Pixel coordinates (with the camera's lens distortion applied).
    """
    import cv2

    cams = as_rig(rig)
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"Expected points of shape (n_points, 3), got shape {pts.shape}")
    if pts.shape[0] == 0:
        return np.zeros((0, 2))
    K, dist, R, t = cams.camera(camera)
    rvec, _ = cv2.Rodrigues(R)
    uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, t.reshape(3, 1), K, dist)
    return uv.reshape(-1, 2)


# --- detection ------------------------------------------------------------------------


@dataclass(frozen=True)
class MarkerCandidate:
    """A bright blob that passed (or failed) the marker filters.

    Attributes
    ----------
    centroid : ndarray, shape (2,)
        Intensity-weighted sub-pixel centre (u, v) in pixels (x right, y down).
    area : int
        Pixels above the threshold.
    bbox : tuple of int
        (x, y, width, height).
    aspect : float
        Ratio of the long to the short axis of the moment ellipse (1 for a disc).
    fill : float
        Area over the area of the moment ellipse (about 1 for a disc or ellipse,
        0.95 for a square, lower for ragged or hollow shapes).
    contrast : float
        Peak brightness above the background, 0..1 of the full scale.
    rejected : str
        Empty if the blob is a candidate, else why it was rejected.
    """

    centroid: np.ndarray
    area: int
    bbox: tuple[int, int, int, int]
    aspect: float
    fill: float
    contrast: float
    rejected: str = ""


class MarkerDetectionFields(BaseModel):
    """The marker detector's parameters, their defaults and bounds, written once.

    :class:`MarkerDetection` is the frozen object the detector takes; the
    ``detect_markers`` pipeline step has these fields as its YAML keys (it inherits them).
    """

    model_config = ConfigDict(extra="forbid")

    select: Literal["unique", "largest"] = Field(
        "unique", description="several candidates: raise (unique) or take the largest"
    )
    threshold: float | None = Field(
        None, gt=0, lt=1, description="grey level 0..1; default halfway between background and peak"
    )
    min_area: int = Field(6, ge=1, le=1_000_000, description="pixels")
    max_area: int | None = Field(
        None, ge=1, le=100_000_000, description="pixels (default: 5% of the image)"
    )
    max_aspect: float = Field(3.0, ge=1, le=100, description="long / short axis of the blob")
    min_fill: float = Field(0.6, ge=0, le=2, description="blob area / moment-ellipse area")
    min_contrast: float = Field(0.15, gt=0, le=1, description="peak minus background, 0..1")
    brightness: Literal["white", "gray"] = Field(
        "white", description="colour images: min of B, G, R (white tape) or luminance"
    )


class MarkerDetection(MarkerDetectionFields):
    """Frozen parameters of :func:`detect_marker` (see :class:`MarkerDetectionFields`).

    ``MarkerDetection.of(**overrides)`` builds one and turns a bad value into an
    :class:`InputError` naming the parameter.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    @classmethod
    def of(cls, detection: MarkerDetection | None = None, **overrides: Any) -> MarkerDetection:
        """``detection`` (default: the defaults) with ``overrides`` applied, validated."""
        base = {} if detection is None else detection.model_dump()
        try:
            return cls(**{**base, **overrides})
        except ValidationError as exc:
            err = exc.errors()[0]
            key = ".".join(str(k) for k in err["loc"]) or "marker detection"
            raise InputError(
                f"marker detection parameter {key}: {err['msg']} (got {err.get('input')!r})"
            ) from None


def read_gray(
    image: str | Path | np.typing.ArrayLike,
    name: str = "image",
    brightness: Literal["white", "gray"] = "white",
) -> np.ndarray:
    """Load an image (path or array) as float32 levels in [0, 1], shape (height, width).

    Parameters
    ----------
    image : path or array-like, shape (h, w), (h, w, 3) or (h, w, 4)
        Grey, BGR or BGRA (uint8, uint16 or float in [0, 1]).
    name : str
        How the image is called in messages.
    brightness : {"white", "gray"}
        How a colour image becomes one channel: ``"white"`` (default) takes the
        smallest of B, G, R, so only surfaces bright in every channel (white tape)
        stay bright while a brightly coloured background does not; ``"gray"`` is the
        usual luminance. Grey images are used as they are.

    Raises
    ------
    DataFormatError
        The file is missing or not a readable image.
    InputError
        The array is not (h, w), (h, w, 3) or (h, w, 4), or is empty.
    """
    import cv2

    if isinstance(image, (str, Path)):
        from pointshape.io.images import read_image

        img = read_image(image, "unchanged")
    else:
        img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[:, :, :3]
    if brightness not in ("white", "gray"):
        raise InputError(f"Expected brightness 'white' or 'gray', got {brightness!r}")
    if img.ndim == 3 and img.shape[2] == 3:
        if img.dtype == np.float64:
            img = img.astype(np.float32)
        img = img.min(axis=2) if brightness == "white" else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim != 2 or img.size == 0:
        raise InputError(f"Expected {name} of shape (h, w) or (h, w, 3), got shape {img.shape}")
    if img.dtype == np.uint8:
        return img.astype(np.float32) / 255.0
    if img.dtype == np.uint16:
        return img.astype(np.float32) / 65535.0
    if np.issubdtype(img.dtype, np.floating):
        img = img.astype(np.float32)
        if not np.all(np.isfinite(img)):
            raise InputError(f"{name} contains NaN or inf")
        return img
    raise InputError(f"Expected {name} of dtype uint8, uint16 or float, got {img.dtype}")


def _blobs(gray: np.ndarray, d: MarkerDetection) -> list[MarkerCandidate]:
    import cv2

    threshold, min_area, max_area = d.threshold, d.min_area, d.max_area
    max_aspect, min_fill, min_contrast = d.max_aspect, d.min_fill, d.min_contrast

    # background level: the median (of every 4th pixel in each direction, for speed)
    background = float(np.median(gray[::4, ::4]))
    peak = float(cv2.GaussianBlur(gray, (3, 3), 0).max())
    contrast = peak - background
    if contrast < min_contrast:
        return []
    level = background + 0.5 * contrast if threshold is None else float(threshold)
    mask = (gray > level).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if max_area is None:
        max_area = int(0.05 * gray.size)
    weights_full = np.clip(gray - background, 0.0, None)
    kernel = np.ones((3, 3), np.uint8)
    out = []
    for label in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[label])
        # region of interest with a 2-pixel margin (the edge ramp belongs to the blob)
        x0, y0 = max(x - 2, 0), max(y - 2, 0)
        x1, y1 = min(x + w + 2, gray.shape[1]), min(y + h + 2, gray.shape[0])
        comp = (labels[y0:y1, x0:x1] == label).astype(np.uint8)
        vv, uu = np.nonzero(comp)
        uu = uu + x0
        vv = vv + y0
        # moment ellipse of the thresholded blob; each pixel is a unit square (+1/12)
        cov = np.cov(np.vstack([uu, vv]).astype(np.float64), bias=True) + np.eye(2) / 12.0
        ev = np.linalg.eigvalsh(cov)
        aspect = float(np.sqrt(ev[1] / ev[0]))
        fill = float(area / (4.0 * np.pi * np.sqrt(ev[0] * ev[1])))
        # sub-pixel centre: grey-level weighted centroid over the blob grown by one pixel
        grown = cv2.dilate(comp, kernel).astype(bool)
        wv = weights_full[y0:y1, x0:x1] * grown
        gv, gu = np.mgrid[y0:y1, x0:x1]
        total = float(wv.sum())
        centroid = np.array([(wv * gu).sum() / total, (wv * gv).sum() / total])
        blob_contrast = float(gray[y : y + h, x : x + w].max() - background)
        reason = ""
        if area < min_area:
            reason = f"area {area} px < min_area {min_area}"
        elif area > max_area:
            reason = f"area {area} px > max_area {max_area}"
        elif aspect > max_aspect:
            reason = f"aspect {aspect:.2f} > max_aspect {max_aspect:g}"
        elif fill < min_fill:
            reason = f"fill {fill:.2f} < min_fill {min_fill:g}"
        out.append(
            MarkerCandidate(centroid, area, (x, y, w, h), aspect, fill, blob_contrast, reason)
        )
    return out


def find_marker_candidates(
    image: str | Path | np.typing.ArrayLike,
    detection: MarkerDetection | None = None,
    **overrides: Any,
) -> list[MarkerCandidate]:
    """Bright compact blobs that could be the white-tape marker, largest first.

    Parameters
    ----------
    image : path or array-like, shape (h, w) or (h, w, 3)
        Grey or BGR image (uint8, uint16, or float in [0, 1]).
    detection : MarkerDetection, optional
        The parameters (default: :class:`MarkerDetection`'s defaults):
        ``threshold`` (grey level in [0, 1] above which a pixel is bright; default
        halfway between the background, the median, and the brightest spot),
        ``min_area``/``max_area`` (blob area limits, pixels; ``max_area`` default 5% of the
        image), ``max_aspect`` (largest long/short axis ratio of the moment ellipse),
        ``min_fill`` (smallest blob area over its moment-ellipse area: rejects ragged
        blobs), ``min_contrast`` (smallest peak-minus-background brightness, 0..1),
        ``brightness`` (how a colour image becomes one channel, see :func:`read_gray`).
    **overrides
        Fields of :class:`MarkerDetection` to change (``min_area=1``, ...).

    Returns
    -------
    candidates : list of MarkerCandidate
        The blobs that passed every filter.
    """
    d = MarkerDetection.of(detection, **overrides)
    gray = read_gray(image, brightness=d.brightness)
    blobs = _blobs(gray, d)
    return sorted((b for b in blobs if not b.rejected), key=lambda b: -b.area)


def detect_marker(
    image: str | Path | np.typing.ArrayLike,
    detection: MarkerDetection | None = None,
    *,
    name: str | None = None,
    **overrides: Any,
) -> np.ndarray:
    """Sub-pixel centre (u, v) of the one white-tape marker in an image.

    Parameters
    ----------
    image : path or array-like, shape (h, w) or (h, w, 3)
    name : str, optional
        How the image is called in messages (default: its path, or "image").
    detection : MarkerDetection, optional
        See :func:`find_marker_candidates`; its ``select`` says what to do with several
        candidates: raise (``"unique"``, default) or take the largest.
    **overrides
        Fields of :class:`MarkerDetection` to change.

    Returns
    -------
    uv : ndarray, shape (2,)
        Pixel coordinates (x right, y down; pixel centres at integers).

    Raises
    ------
    DataFormatError
        Missing or unreadable image file.
    InputError
        No marker found, or (``select="unique"``) more than one candidate.
    """
    d = MarkerDetection.of(detection, **overrides)
    select, min_contrast = d.select, d.min_contrast
    if name is None:
        name = str(image) if isinstance(image, (str, Path)) else "image"
    gray = read_gray(image, name=name, brightness=d.brightness)
    blobs = _blobs(gray, d)
    good = sorted((b for b in blobs if not b.rejected), key=lambda b: -b.area)
    if not good:
        if not blobs:
            contrast = float(gray.max() - np.median(gray))
            raise InputError(
                f"{name}: no marker found: the brightest spot is only {contrast:.3f} above the "
                f"background (min_contrast {min_contrast:g}); is the white tape in view?"
            )
        biggest = max(blobs, key=lambda b: b.area)
        raise InputError(
            f"{name}: no marker found: {len(blobs)} bright blob(s) rejected by the shape/size "
            f"filters (largest at ({biggest.centroid[0]:.1f}, {biggest.centroid[1]:.1f}): "
            f"{biggest.rejected})"
        )
    if len(good) > 1 and select == "unique":
        where = ", ".join(
            f"({b.centroid[0]:.1f}, {b.centroid[1]:.1f}) {b.area} px" for b in good[:5]
        )
        raise InputError(
            f"{name}: ambiguous marker: {len(good)} candidates ({where}); mask the scene, "
            "tighten the size filters or use select='largest'"
        )
    return good[0].centroid.copy()


# --- triangulation --------------------------------------------------------------------


def _rect_matrices(
    rectification: Rectification | Sequence[np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if all(hasattr(rectification, k) for k in ("R1", "R2", "P1", "P2")):
        rectification = (rectification.R1, rectification.R2, rectification.P1, rectification.P2)
    try:
        R1, R2, P1, P2 = (np.asarray(m, dtype=np.float64) for m in rectification)
    except (TypeError, ValueError):
        raise InputError("Expected rectification as (R1, R2, P1, P2) or a Rectification") from None
    if R1.shape != (3, 3) or P1.shape != (3, 4) or P2.shape != (3, 4):
        raise InputError(
            f"Expected R1 (3, 3), P1 and P2 (3, 4), got {R1.shape}, {P1.shape}, {P2.shape}"
        )
    return R1, R2, P1, P2


def _check_uv(uv: np.typing.ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(uv, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"Expected {name} of shape (n_points, 2), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or inf")
    return arr


def triangulate_points(
    uv_left: np.typing.ArrayLike,
    uv_right: np.typing.ArrayLike,
    rig: StereoRig | Mapping[str, Any],
    rectification: Rectification | Sequence[np.ndarray] | None = None,
) -> np.ndarray:
    """Triangulate matching pixels of the left and right images into the camera_left frame.

    Parameters
    ----------
    uv_left, uv_right : array-like, shape (n_points, 2) or (2,)
        Pixel coordinates in the raw (distorted) images, or in the rectified
        images when ``rectification`` is given.
    rig : stereo rig
        See the module docstring.
    rectification : tuple (R1, R2, P1, P2) or Rectification, optional
        ``cv2.stereoRectify``'s outputs (or ``StereoRig.rectification``), when the
        pixels come from rectified images; the point is rotated back from the
        rectified into the camera_left frame (``x_left = R1^T x_rect``).

    Returns
    -------
    points : ndarray, shape (n_points, 3)
        Metres, camera_left frame.

    Raises
    ------
    InputError
        Bad shapes, NaN, or a point that ends up behind a camera (mismatched pixels).
    """
    import cv2

    cams = as_rig(rig)
    uvl = _check_uv(uv_left, "uv_left")
    uvr = _check_uv(uv_right, "uv_right")
    if uvl.shape != uvr.shape:
        raise InputError(f"uv_left has shape {uvl.shape} but uv_right has shape {uvr.shape}")
    if rectification is None:
        xl = cv2.undistortPoints(uvl.reshape(-1, 1, 2), cams.K_left, cams.dist_left).reshape(-1, 2)
        xr = cv2.undistortPoints(uvr.reshape(-1, 1, 2), cams.K_right, cams.dist_right)
        P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
        P2 = np.hstack([cams.R, cams.T.reshape(3, 1)])
        X = cv2.triangulatePoints(P1, P2, xl.T.copy(), xr.reshape(-1, 2).T.copy())
        R1 = np.eye(3)
    else:
        R1, _, P1, P2 = _rect_matrices(rectification)
        X = cv2.triangulatePoints(P1, P2, uvl.T.copy(), uvr.T.copy())
    w = X[3]
    if np.any(np.abs(w) < 1e-12):
        raise InputError("triangulation failed: the left and right rays are parallel")
    pts_rect = (X[:3] / w).T
    pts = pts_rect @ R1  # rows: R1^T x
    z_left = pts[:, 2]
    z_right = (pts @ cams.R.T + cams.T)[:, 2]
    behind = (z_left <= 0) | (z_right <= 0)
    if behind.any():
        i = int(np.flatnonzero(behind)[0])
        raise InputError(
            f"triangulated point {i} lies behind a camera (z_left {z_left[i]:.3f} m, z_right "
            f"{z_right[i]:.3f} m): the left and right pixels do not match"
        )
    return pts


@dataclass(frozen=True)
class MarkerObservation:
    """The marker seen in one stereo pair.

    Attributes
    ----------
    uv_left, uv_right : ndarray, shape (2,)
        Detected centres in pixels.
    point : ndarray, shape (3,)
        Triangulated centre, metres, camera_left frame.
    reprojection_px : ndarray, shape (2,)
        Distance between the detected centres and the projection of ``point``
        into the left and right images (large: the detections disagree with the
        rig's epipolar geometry).
    """

    uv_left: np.ndarray
    uv_right: np.ndarray
    point: np.ndarray
    reprojection_px: np.ndarray


def locate_marker(
    left: str | Path | np.typing.ArrayLike,
    right: str | Path | np.typing.ArrayLike,
    rig: StereoRig | Mapping[str, Any],
    rectification: Rectification | Sequence[np.ndarray] | None = None,
    detection: MarkerDetection | None = None,
    **overrides: Any,
) -> MarkerObservation:
    """Detect the marker in a left/right pair and triangulate its centre (camera_left frame).

    Parameters
    ----------
    left, right : path or array-like
        The two images (raw, or rectified with ``rectification``).
    rig : stereo rig
    rectification : tuple (R1, R2, P1, P2), optional
        See :func:`triangulate_points`.
    detection : MarkerDetection, optional
        The detector's parameters (see :func:`detect_marker`).
    **overrides
        Fields of :class:`MarkerDetection` to change (``select``, ``min_area``, ...).

    Raises
    ------
    DataFormatError, InputError
        Missing/unreadable image, no or ambiguous marker (naming the image),
        left/right size mismatch, failed triangulation.
    """
    names = {}
    for side, img in (("left", left), ("right", right)):
        names[side] = f"{side} image {img}" if isinstance(img, (str, Path)) else f"{side} image"
    d = MarkerDetection.of(detection, **overrides)
    gl = read_gray(left, names["left"], d.brightness)
    gr = read_gray(right, names["right"], d.brightness)
    if gl.shape != gr.shape:
        raise InputError(
            f"left and right images differ in size: {gl.shape[1]}x{gl.shape[0]} vs "
            f"{gr.shape[1]}x{gr.shape[0]} ({names['left']}, {names['right']})"
        )
    cams = as_rig(rig)
    if cams.image_size is not None and (gl.shape[1], gl.shape[0]) != cams.image_size:
        raise InputError(
            f"{names['left']} is {gl.shape[1]}x{gl.shape[0]} but the rig's image_size is "
            f"{cams.image_size[0]}x{cams.image_size[1]}"
        )
    uvl = detect_marker(gl, d, name=names["left"])
    uvr = detect_marker(gr, d, name=names["right"])
    point = triangulate_points(uvl, uvr, cams, rectification)[0]
    if rectification is None:
        err = np.array(
            [
                np.linalg.norm(project_points(point[None], cams, side)[0] - uv)
                for side, uv in (("left", uvl), ("right", uvr))
            ]
        )
    else:
        R1, _, P1, P2 = _rect_matrices(rectification)
        xr = R1 @ point
        err = np.array(
            [
                np.linalg.norm((P @ np.r_[xr, 1.0])[:2] / (P @ np.r_[xr, 1.0])[2] - uv)
                for P, uv in ((P1, uvl), (P2, uvr))
            ]
        )
    return MarkerObservation(uvl, uvr, point, err)
