"""Stereo source: disparity, depth, 3-D points and horopter segmentation (paper section V-A).

The chain, for a rectified pair (``StereoRig.rectify`` makes one from raw images):

1. :func:`compute_disparity`: matching cost and aggregation by OpenCV, then the
   clean-up the paper describes (its SVS library: "reduces ... the mismatched errors
   at half occluded areas", then "a median filter to interpolate the dense disparity
   map"): left-right consistency check, speckle filter, hole filling, median filter.

   - ``method="sgbm"`` (default): OpenCV ``StereoSGBM`` (semi-global matching, 3-way),
   - ``method="bm"``: OpenCV ``StereoBM``, i.e. SAD block matching as in the paper.

   Both use the same post-processing; both give sub-pixel (1/16 px) disparities.
2. :func:`depth_from_disparity` and :func:`points_from_disparity` (``cv2.reprojectImageTo3D``
   with the rig's ``Q``): points in the rectified left frame, then the left camera frame
   (``R1^T``), then the world frame (``camera_left2world``).
3. :func:`cloud_from_disparity`: the points and their colours as an Open3D tensor cloud.
4. :func:`horopter_mask`: the pixels in front of the horopter of the verged cameras
   (inside the Vieth-Mueller circle), cleaned by median and speckle filters;
   :func:`segment_image` blacks out the rest as in the paper's Fig. 9.

Disparity maps are float32 arrays in pixels with NaN where there is no estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from pointshape.errors import InputError
from pointshape.rig import subtended_cos

if TYPE_CHECKING:
    from pointshape.calibration.rig import StereoRig

__all__ = [
    "DEFAULT_BLOCK_SIZE",
    "DEFAULT_SIGMA_DISPARITY_PX",
    "RayBundle",
    "cloud_from_disparity",
    "compute_disparity",
    "depth_from_disparity",
    "depth_sigma",
    "disparity_errors",
    "fill_disparity_holes",
    "horopter_disparity",
    "horopter_mask",
    "num_disparities_for",
    "points_from_disparity",
    "rays_from_disparity",
    "rig_file_has_pose",
    "segment_image",
    "stereobm_reference",
]

Method = Literal["sgbm", "bm"]
#: Default matching window per method (pixels); tuned on the Middlebury aloe and
#: motorcycle pairs (docs/stereo.md).
DEFAULT_BLOCK_SIZE = {"sgbm": 3, "bm": 9}


def _cv2():
    import cv2

    return cv2


def _check_pair(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    left, right = np.asarray(left), np.asarray(right)
    for name, img in (("left", left), ("right", right)):
        if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
            raise InputError(
                f"Expected the {name} image of shape (h, w) or (h, w, 3), got shape {img.shape}"
            )
        if img.size == 0:
            raise InputError(f"the {name} image is empty")
    if left.shape != right.shape:
        raise InputError(
            f"left and right images differ: left {left.shape}, right {right.shape} "
            "(a rectified pair needs equal sizes and channels)"
        )
    return _to_u8(left), _to_u8(right)


def _to_u8(img: np.ndarray) -> np.ndarray:
    cv2 = _cv2()
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.dtype == np.uint8:
        return np.ascontiguousarray(img)
    if img.dtype == np.uint16:
        return (img >> 8).astype(np.uint8)
    if np.issubdtype(img.dtype, np.floating):
        finite = img[np.isfinite(img)]
        hi = 1.0 if finite.size and finite.max() <= 1.0 else 255.0
        return np.clip(np.nan_to_num(img) / hi * 255.0, 0, 255).astype(np.uint8)
    raise InputError(f"Expected uint8, uint16 or float images, got dtype {img.dtype}")


def _gray(img: np.ndarray) -> np.ndarray:
    cv2 = _cv2()
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def _is_gray(img: np.ndarray) -> bool:
    return bool(
        np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 1], img[..., 2])
    )


def fill_disparity_holes(disparity: np.ndarray, max_width: int | None = None) -> np.ndarray:
    """Fill unknown pixels along each row with the smaller of the nearest known disparities
    to the left and to the right (the background side).

    Unknown pixels after the LR check are mostly half-occlusions, which belong to the
    farther surface (Hirschmueller 2008, sec. 3.5, scan-line variant). A half-occlusion
    is at most as wide as the disparity range, so ``max_width`` (use the range) leaves
    wider holes, such as sky or a blank wall, unknown instead of smearing them.
    Written by hand: OpenCV has no such filter outside the contrib modules; vectorised
    with running maxima/minima of column indices.

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
        Pixels, NaN = unknown.
    max_width : int, optional
        Widest run of unknown pixels that is filled (default: any).

    Returns
    -------
    filled : ndarray of float32, shape (h, w)
        Pixels the row pass leaves unknown (rows with no estimate, as at the top and
        bottom border of block matching, or holes wider than ``max_width`` along the row)
        are then filled the same way along their column.
    """
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim != 2:
        raise InputError(f"Expected a disparity map of shape (h, w), got shape {d.shape}")
    if max_width is not None and max_width < 0:
        raise InputError(f"max_width must be >= 0, got {max_width}")
    full, ok = _fill(d, max_width)
    return np.where(ok, full, np.nan).astype(np.float32)


def _fill(d: np.ndarray, max_width: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Unlimited fill (rows, then columns for rows with no estimate) and the mask of pixels
    that are known or lie in a hole no wider than ``max_width``."""
    full, gap = _fill_rows(d)
    finite = np.isfinite(full)
    ok = finite if max_width is None else finite & (gap <= max_width)
    if not ok.all():
        # what the rows could not fill (rows with no estimate, as at the top and bottom
        # border of block matching, or holes too wide along the row): along the columns
        full_c, gap_c = (a.T for a in _fill_rows(np.where(ok, full, np.nan).T))
        fin_c = np.isfinite(full_c)
        ok_c = ~ok & (fin_c if max_width is None else fin_c & (gap_c <= max_width))
        full = np.where(ok_c | ~finite, full_c, full)
        ok = ok | ok_c
    return full, ok


def _fill_rows(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fill every unknown pixel from the nearer-background side of its row; also return the
    width of the unknown run each pixel lies in (0 for known pixels)."""
    h, w = d.shape
    known = np.isfinite(d)
    cols = np.arange(w)[None, :]
    left_idx = np.maximum.accumulate(np.where(known, cols, -1), axis=1)
    right_idx = np.minimum.accumulate(np.where(known, cols, w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(h)[:, None]
    left_val = np.where(left_idx >= 0, d[rows, np.clip(left_idx, 0, w - 1)], np.inf)
    right_val = np.where(right_idx < w, d[rows, np.clip(right_idx, 0, w - 1)], np.inf)
    out = np.where(known, d, np.minimum(left_val, right_val)).astype(np.float32)
    out[~np.isfinite(out)] = np.nan
    gap = np.where(known, 0, right_idx - left_idx - 1)
    return out, gap


def compute_disparity(
    left: np.ndarray,
    right: np.ndarray,
    method: Method = "sgbm",
    num_disparities: int = 64,
    block_size: int | None = None,
    *,
    min_disparity: int = 0,
    lr_max_diff: int | None = 1,
    uniqueness_ratio: int = 10,
    speckle_window: int = 100,
    speckle_range: int = 2,
    fill_holes: bool = True,
    max_hole_px: int | None = None,
    median_size: int = 5,
    full_width: bool = True,
    p1: int | None = None,
    p2: int | None = None,
    sgbm_paths: int = 3,
) -> np.ndarray:
    """Disparity of a rectified pair, in left-image pixels.

    Parameters
    ----------
    left, right : ndarray, shape (h, w) or (h, w, 3)
        Rectified images (BGR if colour); SGBM uses the colour, BM the grey values.
    method : {"sgbm", "bm"}
        ``"sgbm"``: OpenCV ``StereoSGBM`` (3-way), the default; ``"bm"``: OpenCV
        ``StereoBM`` (sum of absolute differences), the paper's method.
    num_disparities : int
        Disparity search range, a positive multiple of 16.
    block_size : int, optional
        Odd matching window; default :data:`DEFAULT_BLOCK_SIZE` (3 for SGBM, 9 for BM).
    min_disparity : int
        Smallest disparity searched.
    lr_max_diff : int or None
        Left-right consistency check tolerance in pixels (OpenCV ``disp12MaxDiff``);
        None switches the check off.
    uniqueness_ratio : int
        Percent by which the best cost must beat the second best.
    speckle_window, speckle_range : int
        Regions of fewer than ``speckle_window`` pixels whose disparity varies by at most
        ``speckle_range`` are dropped (0 = off).
    fill_holes : bool
        Fill unknown pixels from the background side (:func:`fill_disparity_holes`).
    max_hole_px : int, optional
        Widest hole filled, pixels (default ``num_disparities``: the widest a
        half-occlusion can be).
    median_size : int
        Median filter size, 0 (off), 3 or 5.
    full_width : bool
        Pad both images on the left by ``min_disparity + num_disparities`` columns, so that
        OpenCV also matches the leftmost columns (it leaves them empty otherwise).
    p1, p2 : int, optional
        SGBM smoothness penalties; default ``8 c b^2`` and ``32 c b^2`` (c channels,
        b block size), OpenCV's recommendation.
    sgbm_paths : {3, 5, 8}
        SGBM's aggregation: 3 (``MODE_SGBM_3WAY``, the default and the fastest), 5
        (``MODE_SGBM``, one pass) or 8 (``MODE_HH``, two passes over the full image). The
        3-way mode aggregates vertically only from the top, so where disparity changes
        down the image it lags (about 0.25 mm on the simulated mug's lid); 8 paths remove
        that at about 3 times the time and many times the memory.

    Returns
    -------
    disparity : ndarray of float32, shape (h, w)
        Pixels (1/16 px resolution), NaN where there is no estimate.
    """
    cv2 = _cv2()
    left, right = _check_pair(left, right)
    if method not in DEFAULT_BLOCK_SIZE:
        raise InputError(f"method must be 'sgbm' or 'bm', got {method!r}")
    if num_disparities <= 0 or num_disparities % 16:
        raise InputError(
            f"num_disparities must be a positive multiple of 16, got {num_disparities}"
        )
    bs = DEFAULT_BLOCK_SIZE[method] if block_size is None else int(block_size)
    lo = 5 if method == "bm" else 1
    if bs % 2 == 0 or not lo <= bs <= 255:
        raise InputError(f"block_size must be odd and in [{lo}, 255] for {method}, got {bs}")
    if median_size not in (0, 1, 3, 5):
        raise InputError(f"median_size must be 0, 1, 3 or 5, got {median_size}")
    modes = {
        3: cv2.STEREO_SGBM_MODE_SGBM_3WAY,
        5: cv2.STEREO_SGBM_MODE_SGBM,
        8: cv2.STEREO_SGBM_MODE_HH,
    }
    if sgbm_paths not in modes:
        raise InputError(f"sgbm_paths must be 3, 5 or 8, got {sgbm_paths!r}")
    if max_hole_px is not None and max_hole_px < 0:
        raise InputError(f"max_hole_px must be >= 0, got {max_hole_px}")
    if min(speckle_window, speckle_range, uniqueness_ratio) < 0:
        raise InputError("speckle_window, speckle_range and uniqueness_ratio must be >= 0")
    if left.ndim == 3 and _is_gray(left) and _is_gray(right):
        # grey images stored as colour: one channel gives the same costs (SGBM sums them
        # over channels and scales P1, P2 by the channel count), a third of the work
        left, right = left[..., 0].copy(), right[..., 0].copy()
    h, w = left.shape[:2]
    pad = max(min_disparity + num_disparities, 0) if full_width else 0
    if not full_width and min_disparity + num_disparities >= w:
        raise InputError(
            f"num_disparities {num_disparities} (+ min_disparity) leaves no "
            f"column of a {w}-pixel-wide image to match; use full_width=True"
        )
    if pad:
        left = cv2.copyMakeBorder(left, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        right = cv2.copyMakeBorder(right, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
    lr = -1 if lr_max_diff is None else int(lr_max_diff)
    if method == "sgbm":
        c = 1 if left.ndim == 2 else left.shape[2]
        matcher = cv2.StereoSGBM.create(
            minDisparity=min_disparity,
            numDisparities=num_disparities,
            blockSize=bs,
            P1=8 * c * bs * bs if p1 is None else int(p1),
            P2=32 * c * bs * bs if p2 is None else int(p2),
            disp12MaxDiff=lr,
            uniquenessRatio=uniqueness_ratio,
            speckleWindowSize=speckle_window,
            speckleRange=speckle_range,
            mode=modes[sgbm_paths],
        )
        raw = matcher.compute(left, right)
    else:
        matcher = cv2.StereoBM.create(numDisparities=num_disparities, blockSize=bs)
        matcher.setMinDisparity(min_disparity)
        matcher.setUniquenessRatio(uniqueness_ratio)
        matcher.setSpeckleWindowSize(speckle_window)
        matcher.setSpeckleRange(speckle_range)
        matcher.setDisp12MaxDiff(lr)
        raw = matcher.compute(_gray(left), _gray(right))
    disp = raw[:, pad:].astype(np.float32) / 16.0
    disp[raw[:, pad:] < (min_disparity * 16)] = np.nan  # OpenCV marks "no match" below min
    if not (fill_holes or median_size > 1):
        return disp
    max_width = num_disparities if max_hole_px is None else int(max_hole_px)
    full, ok = _fill(disp, max_width)
    if not fill_holes:
        ok = np.isfinite(disp)
    if median_size > 1:
        # unknown pixels take part with their filled values (not as zeros), then stay unknown
        full = cv2.medianBlur(np.nan_to_num(full, nan=0.0).astype(np.float32), median_size)
    return np.where(ok, full, np.nan).astype(np.float32)


def num_disparities_for(rig: StereoRig, min_depth_m: float) -> int:
    """Smallest valid ``num_disparities`` (a multiple of 16) that reaches ``min_depth_m``.

    Parameters
    ----------
    rig : StereoRig
    min_depth_m : float
        Nearest depth to match, metres (rectified left frame).

    Returns
    -------
    num_disparities : int
    """
    if not (math.isfinite(min_depth_m) and min_depth_m > 0):
        raise InputError(f"min_depth_m must be a positive number of metres, got {min_depth_m}")
    d_max = float(rig.disparity_at_depth(min_depth_m))
    return max(16, int(math.ceil((d_max + 1.0) / 16.0)) * 16)


def stereobm_reference(
    left: np.ndarray, right: np.ndarray, num_disparities: int = 64
) -> np.ndarray:
    """OpenCV ``StereoBM`` with its defaults (21-px window), the peer to beat.

    Only ``num_disparities`` is set (OpenCV's default range is too small for most
    pairs); no post-processing. Returns float32 pixels, NaN = no estimate.
    """
    cv2 = _cv2()
    left, right = _check_pair(left, right)
    raw = cv2.StereoBM.create(numDisparities=num_disparities, blockSize=21).compute(
        _gray(left), _gray(right)
    )
    disp = raw.astype(np.float32) / 16.0
    disp[raw < 0] = np.nan
    return disp


def _check_disparity(disparity: np.ndarray) -> np.ndarray:
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim != 2 or d.size == 0:
        raise InputError(f"Expected a disparity map of shape (h, w), got shape {d.shape}")
    return d


def _check_Q(Q: np.ndarray) -> np.ndarray:
    Q = np.asarray(Q, dtype=np.float64)
    if Q.shape != (4, 4) or not np.all(np.isfinite(Q)):
        raise InputError(f"Expected a finite Q matrix of shape (4, 4), got shape {Q.shape}")
    if Q[3, 2] == 0:
        raise InputError("Q[3, 2] is 0: Q has no baseline (not a stereoRectify Q)")
    return Q


def depth_from_disparity(disparity: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Depth (metres, rectified left frame) of each pixel.

    .. math:: Z = \\frac{Q_{23}}{Q_{32}\\, d + Q_{33}}

    (``f B / d`` when both principal points are equal, as ``StereoRig`` rectifies).

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
        Pixels, NaN = unknown.
    Q : ndarray, shape (4, 4)
        ``StereoRig.Q``.

    Returns
    -------
    depth : ndarray of float32, shape (h, w)
        NaN where the disparity is unknown or puts the point at or behind infinity.
    """
    d = _check_disparity(disparity)
    Q = _check_Q(Q)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = Q[3, 2] * d.astype(np.float64) + Q[3, 3]
        z = Q[2, 3] / w
    z[~(np.isfinite(z) & (z > 0))] = np.nan
    return z.astype(np.float32)


def points_from_disparity(
    disparity: np.ndarray,
    Q: np.ndarray,
    mask: np.ndarray | None = None,
    min_depth_m: float = 0.0,
    max_depth_m: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """3-D points of the known pixels (``cv2.reprojectImageTo3D``), rectified left frame.

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
    Q : ndarray, shape (4, 4)
    mask : ndarray of bool, shape (h, w), optional
        Pixels to keep (e.g. the horopter mask).
    min_depth_m, max_depth_m : float
        Depth range kept.

    Returns
    -------
    points : ndarray of float64, shape (n, 3)
        Metres.
    pixels : ndarray of int, shape (n, 2)
        ``(row, column)`` of each point.
    """
    cv2 = _cv2()
    d = _check_disparity(disparity)
    Q = _check_Q(Q)
    keep = np.isfinite(d)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != d.shape:
            raise InputError(f"mask has shape {mask.shape}, the disparity map {d.shape}")
        keep &= mask
    xyz = cv2.reprojectImageTo3D(np.where(keep, d, 0).astype(np.float32), Q.astype(np.float64))
    z = xyz[..., 2]
    # X, Y, Z share the divisor W, so a finite Z means a finite point
    keep &= np.isfinite(z) & (z > max(min_depth_m, 0.0)) & (z <= max_depth_m)
    rows, cols = np.nonzero(keep)
    return xyz[rows, cols].astype(np.float64), np.stack([rows, cols], axis=1)


def cloud_from_disparity(
    disparity: np.ndarray,
    rig: StereoRig,
    image: np.ndarray | None = None,
    mask: np.ndarray | None = None,
    frame: Literal["world", "camera_left", "rectified"] = "world",
    min_depth_m: float = 0.0,
    max_depth_m: float = math.inf,
):
    """Disparity to an Open3D tensor point cloud (metres) with colours.

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
        Of the rectified pair of ``rig``.
    rig : StereoRig
    image : ndarray, shape (h, w) or (h, w, 3), optional
        The rectified left image (BGR); gives the ``colors`` attribute (RGB in [0, 1]).
    mask : ndarray of bool, shape (h, w), optional
    frame : {"world", "camera_left", "rectified"}
        Frame of the returned points: through ``rig.camera_left2world``, the left
        camera frame (``R1^T`` of the rectification), or the rectified left frame.
    min_depth_m, max_depth_m : float

    Returns
    -------
    open3d.t.geometry.PointCloud
    """
    from pointshape.cloud import to_cloud
    from pointshape.frames import transform_points

    pts, pix = points_from_disparity(disparity, rig.Q, mask, min_depth_m, max_depth_m)
    if frame not in ("world", "camera_left", "rectified"):
        raise InputError(f"frame must be 'world', 'camera_left' or 'rectified', got {frame!r}")
    to_frame = np.eye(4)
    if frame != "rectified":
        to_frame = rig.rectification.rectified2camera_left
    if frame == "world":
        to_frame = rig.camera_left2world @ to_frame
    if not np.array_equal(to_frame, np.eye(4)):
        pts = transform_points(to_frame, pts)
    attrs = {}
    if image is not None:
        img = np.asarray(image)
        if img.shape[:2] != np.shape(disparity):
            raise InputError(
                f"image has shape {img.shape[:2]}, the disparity map {np.shape(disparity)}"
            )
        img = _to_u8(img)
        vals = img[pix[:, 0], pix[:, 1]]
        rgb = np.repeat(vals[:, None], 3, axis=1) if vals.ndim == 1 else vals[:, ::-1]
        attrs["colors"] = rgb.astype(np.float32) / 255.0
    return to_cloud(pts, **attrs)


# --- horopter -------------------------------------------------------------------------------


def horopter_disparity(rig: StereoRig, fixation_distance_m: float | None = None) -> float:
    """Disparity (rectified pair, pixels) of the fixation distance: the horopter's disparity
    on the midline. Pixels with a larger disparity are nearer than the fixation point."""
    f = _fixation(rig, fixation_distance_m)
    return float(rig.disparity_at_depth(f))


def _fixation(rig: StereoRig, fixation_distance_m: float | None) -> float:
    f = rig.fixation_distance if fixation_distance_m is None else float(fixation_distance_m)
    if not (f > 0 and math.isfinite(f)):
        raise InputError(
            f"no finite fixation distance (got {f}): the rig has vergence "
            f"{rig.vergence_deg} deg and no fixation_distance_m; give fixation_distance_m"
        )
    return f


def horopter_mask(
    disparity: np.ndarray,
    rig: StereoRig,
    fixation_distance_m: float | None = None,
    surface: Literal["vieth_mueller", "fronto_parallel"] = "vieth_mueller",
    median_size: int = 5,
    min_region_px: int = 100,
) -> np.ndarray:
    """Pixels in front of the horopter of the verged cameras (paper section V-A, Fig. 9).

    With the fixation point ``F`` on the midline at ``fixation_distance_m`` from the
    baseline, the Vieth-Mueller circle through ``F`` and both camera centres is the
    set of points that subtend the vergence angle ``gamma_F`` at the two centres
    (inscribed-angle theorem); points inside it subtend a larger angle (they have
    positive, crossed disparity) and are kept:

    .. math::
        \\gamma(X) = \\angle(X - C_l, X - C_r) > \\gamma_F = 2 \\arctan \\frac{B}{2 Z_F}

    ``surface="fronto_parallel"`` instead keeps the pixels whose rectified disparity
    exceeds that of the fixation distance (:func:`horopter_disparity`): the plane
    ``Z = Z_F``, equal to the circle on the midline.

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
        Of the rectified pair of ``rig``, NaN = unknown (never kept).
    rig : StereoRig
    fixation_distance_m : float, optional
        Default ``rig.fixation_distance`` (from the rig config or its vergence).
    surface : {"vieth_mueller", "fronto_parallel"}
    median_size : int
        Median filter of the mask (odd; 0 or 1 = off), against salt-and-pepper noise.
    min_region_px : int
        Connected regions of the mask smaller than this are dropped (speckles).

    Returns
    -------
    mask : ndarray of bool, shape (h, w)
    """
    cv2 = _cv2()
    d = _check_disparity(disparity)
    zf = _fixation(rig, fixation_distance_m)
    if median_size not in (0, 1) and (median_size % 2 == 0 or median_size < 0):
        raise InputError(f"median_size must be 0, 1 or an odd number >= 3, got {median_size}")
    if min_region_px < 0:
        raise InputError(f"min_region_px must be >= 0, got {min_region_px}")
    known = np.isfinite(d)
    if surface == "fronto_parallel":
        mask = known & (np.where(known, d, -np.inf) > horopter_disparity(rig, zf))
    elif surface == "vieth_mueller":
        Q = rig.Q
        xyz = cv2.reprojectImageTo3D(np.where(known, d, 0).astype(np.float32), Q)
        b = float(1.0 / Q[3, 2])  # signed baseline in the rectified frame: C_r = (b, 0, 0)
        gamma_f = 2.0 * math.atan(abs(b) / (2.0 * zf))
        a = xyz.astype(np.float64)
        with np.errstate(invalid="ignore", over="ignore"):
            cosg = subtended_cos(a, [b, 0.0, 0.0])
        ok = known & np.isfinite(cosg) & (a[..., 2] > 0)
        mask = ok & (np.where(ok, cosg, 1.0) < math.cos(gamma_f))
    else:
        raise InputError(f"surface must be 'vieth_mueller' or 'fronto_parallel', got {surface!r}")
    m8 = mask.astype(np.uint8) * 255
    if median_size > 1:
        m8 = cv2.medianBlur(m8, median_size)
    if min_region_px > 1:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m8, connectivity=8)
        small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] < min_region_px)
        small = small[small != 0]
        if small.size:
            m8[np.isin(labels, small)] = 0
    return m8 > 0


def segment_image(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The image with every pixel outside ``mask`` set to black (the paper's Fig. 9, right).

    Parameters
    ----------
    image : ndarray, shape (h, w) or (h, w, c)
    mask : ndarray of bool, shape (h, w)

    Returns
    -------
    segmented : ndarray, same shape and dtype as ``image``
    """
    img = np.asarray(image)
    mask = np.asarray(mask, dtype=bool)
    if img.shape[:2] != mask.shape:
        raise InputError(f"mask has shape {mask.shape}, the image {img.shape[:2]}")
    out = img.copy()
    out[~mask] = 0
    return out


def disparity_errors(disparity: np.ndarray, ground_truth: np.ndarray) -> dict[str, float]:
    """Score a disparity map against ground truth (Middlebury "all" pixels).

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
        Estimate, NaN = no estimate.
    ground_truth : ndarray, shape (h, w)
        Pixels, NaN or inf = unknown.

    Returns
    -------
    scores : dict
        ``bad1_all``, ``bad2_all``: fraction of known ground-truth pixels whose estimate
        is off by more than 1 / 2 px, a pixel without an estimate counting as wrong;
        ``coverage``: fraction of known ground-truth pixels with an estimate; ``mae``:
        mean absolute error over pixels with both (px); ``n_known``: number of
        known ground-truth pixels.
    """
    d = _check_disparity(disparity)
    gt = np.asarray(ground_truth, dtype=np.float32)
    if gt.shape != d.shape:
        raise InputError(f"ground truth has shape {gt.shape}, the disparity map {d.shape}")
    known = np.isfinite(gt)
    n = int(known.sum())
    if n == 0:
        raise InputError("the ground truth has no known pixel")
    est = np.isfinite(d) & known
    err = np.abs(d[est] - gt[est])
    wrong1 = n - int(est.sum()) + int((err > 1.0).sum())
    wrong2 = n - int(est.sum()) + int((err > 2.0).sum())
    return {
        "bad1_all": wrong1 / n,
        "bad2_all": wrong2 / n,
        "coverage": float(est.sum()) / n,
        "mae": float(err.mean()) if err.size else math.nan,
        "n_known": n,
    }


# --- rays for fusion ------------------------------------------------------------------------

#: Default disparity uncertainty (1 sigma, pixels) of the SGBM matcher with its
#: sub-pixel refinement, for :func:`rays_from_disparity` (docs/fusion.md).
DEFAULT_SIGMA_DISPARITY_PX = 0.25


@dataclass(frozen=True)
class RayBundle:
    """Stereo evidence for fusion: rays from the camera centre to the 3-D points.

    Attributes
    ----------
    origins : ndarray, shape (n, 3)
        Ray start (the left camera centre), world frame, metres.
    endpoints : ndarray, shape (n, 3)
        The 3-D point of each ray, world frame, metres.
    sigma_depth : ndarray, shape (n,)
        Standard deviation of the endpoint's distance along its ray, metres:
        :math:`\\sigma_z \\, r / z` with :math:`\\sigma_z = z^2 \\sigma_d / (f B)`.
    """

    origins: np.ndarray
    endpoints: np.ndarray
    sigma_depth: np.ndarray

    def __post_init__(self) -> None:
        o = np.asarray(self.origins, dtype=np.float64).reshape(-1, 3)
        e = np.asarray(self.endpoints, dtype=np.float64).reshape(-1, 3)
        s = np.asarray(self.sigma_depth, dtype=np.float64).reshape(-1)
        if o.shape[0] == 1 and e.shape[0] != 1:
            o = np.broadcast_to(o, e.shape)
        if not (o.shape == e.shape and s.shape == (e.shape[0],)):
            raise InputError(
                f"Expected origins and endpoints of shape (n, 3) and sigma_depth of shape "
                f"(n,), got {o.shape}, {e.shape}, {s.shape}"
            )
        if not (np.all(np.isfinite(o)) and np.all(np.isfinite(e)) and np.all(np.isfinite(s))):
            raise InputError("rays contain NaN or inf")
        if np.any(s <= 0):
            raise InputError(f"sigma_depth must be > 0 m, got minimum {float(s.min()):g}")
        object.__setattr__(self, "origins", o)
        object.__setattr__(self, "endpoints", e)
        object.__setattr__(self, "sigma_depth", s)

    def __len__(self) -> int:
        return int(self.endpoints.shape[0])


def depth_sigma(depth_m: np.ndarray, focal_px: float, baseline_m: float, sigma_d_px: float):
    """Depth uncertainty of stereo, :math:`\\sigma_z = z^2 \\sigma_d / (f B)` (metres)."""
    if not (sigma_d_px > 0 and focal_px > 0 and baseline_m > 0):
        raise InputError(
            f"sigma_d_px, focal_px and baseline_m must be > 0, got {sigma_d_px}, "
            f"{focal_px}, {baseline_m}"
        )
    z = np.asarray(depth_m, dtype=np.float64)
    return z * z * float(sigma_d_px) / (float(focal_px) * float(baseline_m))


def rays_from_disparity(
    disparity: np.ndarray,
    rig: StereoRig,
    sigma_d_px: float = DEFAULT_SIGMA_DISPARITY_PX,
    mask: np.ndarray | None = None,
    min_depth_m: float = 0.0,
    max_depth_m: float = math.inf,
) -> RayBundle:
    """A :class:`RayBundle` from a disparity map: one ray per known pixel, world frame.

    The rays start at the left camera centre (``rig.camera_left2world``); each endpoint
    is the pixel's 3-D point (:func:`points_from_disparity`), and its uncertainty along
    the ray comes from the disparity's, :math:`\\sigma_z = z^2 \\sigma_d / (f B)` with the
    rectified focal length ``f`` and baseline ``B``, times ``r / z`` (range over depth).

    Parameters
    ----------
    disparity : ndarray, shape (h, w)
        Of the rectified pair of ``rig``.
    rig : StereoRig
    sigma_d_px : float
        Disparity standard deviation, pixels.
    mask : ndarray of bool, shape (h, w), optional
    min_depth_m, max_depth_m : float

    Returns
    -------
    RayBundle
    """
    from pointshape.frames import transform_points

    if not (math.isfinite(sigma_d_px) and sigma_d_px > 0):
        raise InputError(f"sigma_d_px must be a positive number of pixels, got {sigma_d_px}")
    pts, _ = points_from_disparity(disparity, rig.Q, mask, min_depth_m, max_depth_m)
    rect = rig.rectification
    sigma_z = depth_sigma(pts[:, 2], rect.focal_px, rect.baseline_m, sigma_d_px)
    sigma_r = sigma_z * np.linalg.norm(pts, axis=1) / pts[:, 2]
    to_world = rig.camera_left2world @ rect.rectified2camera_left
    world = transform_points(to_world, pts) if len(pts) else pts.reshape(0, 3)
    origin = np.asarray(rig.camera_left2world)[:3, 3]
    return RayBundle(np.broadcast_to(origin, world.shape).copy(), world, sigma_r)


def rig_file_has_pose(path) -> bool:
    """Whether a rig file gives ``camera_left2world`` (the left camera's pose in the world).

    Rigs without it default to the identity, which puts the camera at the world origin;
    fusing such rays with touch in the tracker's world frame would be wrong.
    """
    import json
    from pathlib import Path

    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() == ".json":
        data = json.loads(text)
    else:
        import yaml

        data = yaml.safe_load(text)
    return isinstance(data, dict) and data.get("camera_left2world") is not None
