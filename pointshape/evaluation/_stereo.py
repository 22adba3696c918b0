"""Per-pixel errors of stereo points against a simulated pair's depth truth, by surface.

Used to find why stereo points on flat tops lie low (``docs/simulator.md``): each pixel's
stereo point (``fx B / d`` back-projected through ``K``) against the point of the
rendered depth truth at the same pixel, grouped into the object's lids (the flat ends of
its cylinders and frusta; inner part and outer rim band), its lateral surfaces and the
table around it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.errors import DataFormatError, InputError
from pointshape.evaluation._truth import TrueShape

#: Width of the lid's rim band (m).
RIM_BAND_M = 0.003
#: A truth point belongs to a surface within this distance (m).
ON_SURFACE_M = 1e-4
#: A pixel whose stereo depth is this much beyond the truth took the background's disparity.
LOST_M = 0.05
#: Table pixels: within this horizontal distance of the object's box (m).
TABLE_MARGIN_M = 0.15

#: OpenCV SGBM variants compared (``pointshape.sources.stereo.compute_disparity`` uses 3WAY).
MATCHERS = ("sgbm", "sgbm-8", "sgbm-raw", "sgbm-raw-flipped", "sgbm-raw-hh")


def _back_project(z: np.ndarray, K: np.ndarray, cam2world: np.ndarray) -> np.ndarray:
    h, w = z.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    P = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], -1)
    return P @ cam2world[:3, :3].T + cam2world[:3, 3]


def _regions(P: np.ndarray, truth: TrueShape, rim_band_m: float) -> dict[str, np.ndarray]:
    """Masks (flattened) of the truth points by surface."""
    from pointshape.sim.objects import Cylinder, Frustum

    obj = truth.object
    flat = P.reshape(-1, 3)
    out: dict[str, np.ndarray] = {}
    lid_in = np.zeros(len(flat), bool)
    lid_rim = np.zeros(len(flat), bool)
    side = np.zeros(len(flat), bool)
    on = np.abs(obj.sdf(flat)) < ON_SURFACE_M
    for p in obj.primitives:
        if not isinstance(p, Cylinder | Frustum):
            continue
        d = flat - p.center
        s = d @ p.axis
        rho = np.linalg.norm(d - s[:, None] * p.axis, axis=1)
        for sign in (-1.0, 1.0):
            r_end = float(p.radius_at(np.array([sign * p.height / 2]))[0])
            on_end = on & (np.abs(s - sign * p.height / 2) < ON_SURFACE_M) & (rho <= r_end)
            lid_in |= on_end & (rho < r_end - rim_band_m)
            lid_rim |= on_end & (rho >= r_end - rim_band_m)
        side |= on & (np.abs(rho - p.radius_at(s)) < ON_SURFACE_M) & (np.abs(s) < p.height / 2)
    lo, hi = truth.bounds
    near = np.all(
        (flat[:, :2] > lo[:2] - TABLE_MARGIN_M) & (flat[:, :2] < hi[:2] + TABLE_MARGIN_M), axis=1
    )
    out["lid"] = lid_in & ~lid_rim
    out["lid_rim"] = lid_rim
    out["side"] = side & ~lid_in & ~lid_rim
    out["table"] = near & (np.abs(flat[:, 2] - truth.support_z) < ON_SURFACE_M) & ~on
    return out


def stereo_depth_errors(
    disparity: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    camera_left2world: np.ndarray,
    baseline_m: float,
    truth: TrueShape,
    rim_band_m: float = RIM_BAND_M,
) -> dict[str, Any]:
    """Errors of a parallel pair's stereo points against its depth truth, by surface.

    Parameters
    ----------
    disparity, depth : ndarray, shape (h, w)
        Left-image disparity (px, NaN = none) of the pair as rendered (parallel cameras:
        already rectified) and the rendered depth truth (m along the optical axis, inf =
        nothing).
    K, camera_left2world : ndarray, shape (3, 3), (4, 4)
    baseline_m : float
    truth : TrueShape

    Returns
    -------
    errors : dict
        Per region (``lid``: flat ends more than ``rim_band_m`` inside their rim,
        ``lid_rim``, ``side``, ``table``): ``n_pixels``, ``z_error_m`` (median, p10, p90 of
        stereo z minus true z), ``disparity_error_px`` (median), ``gradient_px_per_row``
        (median vertical gradient of the true disparity), ``share_over_3mm`` (3-D error
        above 3 mm), ``share_far_side`` (of those, the share on the far half, y above the
        object's centre), ``share_lost_to_background`` (stereo depth more than
        :data:`LOST_M` beyond the truth: the pixel took the background's disparity) and
        ``far_side_of_lost``.
    """
    disparity = np.asarray(disparity, dtype=np.float64)
    depth = np.asarray(depth, dtype=np.float64)
    if disparity.shape != depth.shape or disparity.ndim != 2:
        raise InputError(f"disparity {disparity.shape} and depth {depth.shape} differ")
    fx = float(K[0, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        gt = fx * baseline_m / depth
        z_s = fx * baseline_m / disparity
    known = np.isfinite(depth) & np.isfinite(z_s) & (disparity > 0)
    Pt = _back_project(np.where(np.isfinite(depth), depth, 1.0), K, camera_left2world)
    Ps = _back_project(np.where(known, z_s, 1.0), K, camera_left2world)
    grad = np.gradient(np.where(np.isfinite(gt), gt, 0.0), axis=0)
    regions = _regions(Pt, truth, rim_band_m)
    centre_y = float(np.mean(truth.bounds, axis=0)[1])
    out: dict[str, Any] = {"rim_band_m": rim_band_m}
    for name, mask in regions.items():
        m = mask.reshape(depth.shape) & known
        if not m.any():
            out[name] = {"n_pixels": 0}
            continue
        ez = (Ps[..., 2] - Pt[..., 2])[m]
        e3 = np.linalg.norm(Ps - Pt, axis=-1)[m]
        big = e3 > 0.003
        lost = (z_s - depth)[m] > LOST_M
        out[name] = {
            "n_pixels": int(m.sum()),
            "z_error_m": {
                "median": float(np.median(ez)),
                "p10": float(np.percentile(ez, 10)),
                "p90": float(np.percentile(ez, 90)),
            },
            "disparity_error_px": float(np.median((disparity - gt)[m])),
            "gradient_px_per_row": float(np.median(grad[m])),
            "share_over_3mm": float(big.mean()),
            "share_far_side": float(np.mean(Pt[m][big][:, 1] > centre_y)) if big.any() else None,
            "share_lost_to_background": float(lost.mean()),
            "far_side_of_lost": float(np.mean(Pt[m][lost][:, 1] > centre_y))
            if lost.any()
            else None,
        }
    return out


def pair_disparity(left: np.ndarray, right: np.ndarray, matcher: str, num_disparities: int):
    """Disparity of a parallel pair by one of :data:`MATCHERS`.

    ``sgbm``: ``pointshape.sources.stereo.compute_disparity`` (OpenCV SGBM 3-way, the
    project's default, with its hole filling and median); ``sgbm-8``: the same with its
    ``sgbm_paths=8`` (OpenCV's 8-path mode); ``sgbm-raw``: OpenCV's 3-way SGBM
    with the same settings and no post-processing; ``sgbm-raw-flipped``: the same on the
    images turned upside down (its one vertical path then runs bottom-up), turned back;
    ``sgbm-raw-hh``: the 8-path mode.
    """
    import cv2

    from pointshape.sources.stereo import compute_disparity

    if matcher in ("sgbm", "sgbm-8"):
        paths = 8 if matcher == "sgbm-8" else 3
        return compute_disparity(left, right, "sgbm", num_disparities, sgbm_paths=paths)
    if matcher not in MATCHERS:
        raise InputError(f"matcher must be one of {', '.join(MATCHERS)}, got {matcher!r}")
    flip = matcher == "sgbm-raw-flipped"
    mode = cv2.STEREO_SGBM_MODE_HH if matcher == "sgbm-raw-hh" else cv2.STEREO_SGBM_MODE_SGBM_3WAY
    L, R = (left[::-1], right[::-1]) if flip else (left, right)
    pad = num_disparities
    L = cv2.copyMakeBorder(np.ascontiguousarray(L), 0, 0, pad, 0, cv2.BORDER_REPLICATE)
    R = cv2.copyMakeBorder(np.ascontiguousarray(R), 0, 0, pad, 0, cv2.BORDER_REPLICATE)
    bs, c = 3, (1 if L.ndim == 2 else L.shape[2])
    m = cv2.StereoSGBM.create(
        minDisparity=0,
        numDisparities=num_disparities,
        blockSize=bs,
        P1=8 * c * bs * bs,
        P2=32 * c * bs * bs,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=2,
        mode=mode,
    )
    raw = m.compute(L, R)[:, pad:]
    d = raw.astype(np.float32) / 16.0
    d[raw < 0] = np.nan
    return d[::-1] if flip else d


def evaluate_pair(
    pair_dir: str | Path, truth: TrueShape, matcher: str = "sgbm", num_disparities: int = 144
) -> dict[str, Any]:
    """:func:`stereo_depth_errors` of a simulated parallel pair folder (``left.png``,
    ``right.png``, ``rig.json``, ``depth.npy``).

    Raises
    ------
    DataFormatError
        A missing file, a verged rig (no depth-to-disparity truth), or mismatched sizes.
    """
    from pointshape.io.images import read_stereo_pair

    d = Path(pair_dir)
    for name in ("left.png", "right.png", "rig.json", "depth.npy"):
        if not (d / name).is_file():
            raise DataFormatError(
                "not found (expected a simulate-stereo pair folder)", path=d / name
            )
    try:
        rig = json.loads((d / "rig.json").read_text())
        K = np.asarray(rig["K_left"], dtype=np.float64)
        c2w = np.asarray(rig["camera_left2world"], dtype=np.float64)
        baseline = float(rig["baseline_m"])
        vergence = float(rig.get("vergence_deg") or 0.0)
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise DataFormatError(f"not a simulator rig.json ({exc})", path=d / "rig.json") from None
    if vergence != 0.0:
        raise DataFormatError(
            f"vergence {vergence:g} deg: only a parallel pair is scored per pixel",
            path=d / "rig.json",
        )
    left, right = read_stereo_pair(d / "left.png", d / "right.png")
    depth = np.load(d / "depth.npy", allow_pickle=False)
    if depth.shape != left.shape[:2]:
        raise DataFormatError(f"depth {depth.shape} but images {left.shape[:2]}", path=d)
    disp = pair_disparity(left, right, matcher, num_disparities)
    return {"pair": str(d), "matcher": matcher} | stereo_depth_errors(
        disp, depth, K, c2w, baseline, truth
    )
