"""Tracker-camera calibration (paper section V-B): correspondences -> ``tracker2camera``.

The chain:

1. a *session* (:mod:`pointshape.calibration.session`): stereo pairs of the tracker sensor
   with its white-tape marker, each with the tracker's reading of the sensor position at
   the same instant; ``observe_session`` finds and triangulates the marker -> pairs
   (tracker point, camera point), :class:`~pointshape.io.pairs.Pairs`;
2. :func:`calibrate_tracker_camera`: Arun's least-squares rigid transform
   (:mod:`pointshape.calibration.rigid`), optionally RANSAC against bad pairs;
3. :func:`reprojection_errors`: tracker points -> camera_left -> left/right
   pixels, against the detected marker pixels;
4. :func:`reprojection_error_vs_n`: the paper's Fig. 12 (error against the
   number of points used); the figures are drawn by :mod:`pointshape.render.calibration`.

Files: the pairs CSV is :mod:`pointshape.io.pairs`; synthetic sessions are
:mod:`pointshape.sim.marker_session`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pointshape.calibration.marker import project_points
from pointshape.calibration.rigid import (
    estimate_rigid_transform,
    ransac_rigid_transform,
    residuals,
)
from pointshape.errors import InputError
from pointshape.io.pairs import Pairs
from pointshape.rig import StereoRig, as_rig

__all__ = [
    "ErrorCurve",
    "TrackerCameraCalibration",
    "calibrate_tracker_camera",
    "calibration_summary",
    "inlier_error_vs_n",
    "pixels_of",
    "reprojection_error_vs_n",
    "reprojection_errors",
    "transform_error",
]

# --- calibration ----------------------------------------------------------------------


@dataclass
class TrackerCameraCalibration:
    """Result of :func:`calibrate_tracker_camera`.

    Attributes
    ----------
    tracker2camera : ndarray, shape (4, 4)
        Maps tracker coordinates to camera_left coordinates (metres).
    inlier_mask : ndarray of bool, shape (n_pairs,)
        Pairs used in the final fit (all without RANSAC).
    rms_m : float
        RMS distance of the inliers after the fit (metres).
    residuals_m : ndarray, shape (n_pairs,)
        Distance of every pair after the fit (metres).
    """

    tracker2camera: np.ndarray
    inlier_mask: np.ndarray
    rms_m: float
    residuals_m: np.ndarray

    @property
    def R(self) -> np.ndarray:
        return self.tracker2camera[:3, :3]

    @property
    def t(self) -> np.ndarray:
        return self.tracker2camera[:3, 3]

    def to_json(self) -> dict[str, Any]:
        """``R``, ``t``, ``tracker2camera``, ``rms_m``, ``n_pairs``, ``n_inliers``, ``outliers``."""
        return {
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "tracker2camera": self.tracker2camera.tolist(),
            "rms_m": self.rms_m,
            "n_pairs": int(self.inlier_mask.size),
            "n_inliers": int(self.inlier_mask.sum()),
            "outliers": [int(i) for i in np.flatnonzero(~self.inlier_mask)],
        }


def calibrate_tracker_camera(
    tracker_points: np.typing.ArrayLike,
    camera_points: np.typing.ArrayLike,
    *,
    ransac_threshold_m: float | None = None,
    max_trials: int = 1000,
    random_state: int | np.random.Generator | None = 0,
) -> TrackerCameraCalibration:
    """Estimate ``tracker2camera`` from corresponding points (Arun's SVD method).

    Parameters
    ----------
    tracker_points : array-like, shape (n_pairs, 3)
        Sensor positions, metres, tracker frame.
    camera_points : array-like, shape (n_pairs, 3)
        Triangulated marker centres, metres, camera_left frame.
    ransac_threshold_m : float, optional
        With a value, RANSAC drops pairs farther than this after the fit.
    max_trials : int
        RANSAC samples at most.
    random_state : int, Generator or None
        Seed of RANSAC.

    Returns
    -------
    TrackerCameraCalibration

    Raises
    ------
    InputError
        Fewer than 3 pairs, NaN, collinear points, RANSAC without consensus.
    """
    if ransac_threshold_m is None:
        A2B = estimate_rigid_transform(tracker_points, camera_points)
        mask = np.ones(np.asarray(tracker_points).shape[0], bool)
    else:
        A2B, mask = ransac_rigid_transform(
            tracker_points,
            camera_points,
            ransac_threshold_m,
            max_trials=max_trials,
            random_state=random_state,
        )
    r = residuals(A2B, tracker_points, camera_points)
    return TrackerCameraCalibration(A2B, mask, float(np.sqrt(np.mean(r[mask] ** 2))), r)


def reprojection_errors(
    tracker2camera: np.typing.ArrayLike,
    tracker_points: np.typing.ArrayLike,
    uv_left: np.typing.ArrayLike,
    uv_right: np.typing.ArrayLike,
    rig: StereoRig,
) -> np.ndarray:
    """Pixel distance between projected tracker points and the detected marker centres.

    Each tracker point goes through ``tracker2camera`` into camera_left and is
    projected into the left and right images (with distortion).

    Parameters
    ----------
    tracker2camera : array-like, shape (4, 4)
    tracker_points : array-like, shape (n_points, 3)
    uv_left, uv_right : array-like, shape (n_points, 2)
        Detected marker centres.
    rig : stereo rig

    Returns
    -------
    errors : ndarray, shape (n_points, 2)
        Left and right error of each point, pixels.
    """
    T = np.asarray(tracker2camera, dtype=np.float64)
    pts = np.asarray(tracker_points, dtype=np.float64)
    uvl = np.asarray(uv_left, dtype=np.float64)
    uvr = np.asarray(uv_right, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"Expected tracker2camera of shape (4, 4), got shape {T.shape}")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"Expected tracker_points of shape (n_points, 3), got {pts.shape}")
    for name, uv in (("uv_left", uvl), ("uv_right", uvr)):
        if uv.shape != (pts.shape[0], 2):
            raise InputError(f"Expected {name} of shape ({pts.shape[0]}, 2), got {uv.shape}")
    cam = pts @ T[:3, :3].T + T[:3, 3]
    el = np.linalg.norm(project_points(cam, rig, "left") - uvl, axis=1)
    er = np.linalg.norm(project_points(cam, rig, "right") - uvr, axis=1)
    return np.c_[el, er]


def transform_error(A2B: np.typing.ArrayLike, reference: np.typing.ArrayLike) -> dict[str, float]:
    """Difference of two rigid transforms: ``rotation_deg`` (angle of R_ref^T R), ``translation_m``.

    Parameters
    ----------
    A2B, reference : array-like, shape (4, 4)
    """
    A = np.asarray(A2B, dtype=np.float64)
    B = np.asarray(reference, dtype=np.float64)
    dR = B[:3, :3].T @ A[:3, :3]
    cos = np.clip((np.trace(dR) - 1.0) / 2.0, -1.0, 1.0)
    return {
        "rotation_deg": float(np.degrees(np.arccos(cos))),
        "translation_m": float(np.linalg.norm(A[:3, 3] - B[:3, 3])),
    }


def calibration_summary(
    calibration: TrackerCameraCalibration,
    pairs: Pairs,
    rig: StereoRig | None = None,
    reference: np.typing.ArrayLike | None = None,
) -> dict[str, Any]:
    """The calibration as JSON, with reprojection errors (given a rig) and truth errors.

    Parameters
    ----------
    calibration : TrackerCameraCalibration
    pairs : Pairs
        The pairs it was fitted to. Without detected pixels, the camera points'
        projections stand in for them (``"pixels": "projected"``).
    rig : stereo rig, optional
    reference : array-like, shape (4, 4), optional
        The true ``tracker2camera`` (simulated sessions).

    Returns
    -------
    summary : dict
        :meth:`TrackerCameraCalibration.to_json` plus ``reprojection`` (``mean_px``,
        ``left_mean_px``, ``right_mean_px``, ``max_px``, over the inliers) and
        ``truth`` (``rotation_deg``, ``translation_m``).
    """
    out = calibration.to_json()
    if rig is not None:
        uvl, uvr, kind = pixels_of(pairs, rig)
        m = calibration.inlier_mask
        e = reprojection_errors(calibration.tracker2camera, pairs.tracker[m], uvl[m], uvr[m], rig)
        out["reprojection"] = {
            "mean_px": float(e.mean()),
            "left_mean_px": float(e[:, 0].mean()),
            "right_mean_px": float(e[:, 1].mean()),
            "max_px": float(e.max()),
            "pixels": kind,
        }
    if reference is not None:
        out["truth"] = transform_error(calibration.tracker2camera, reference)
    return out


def pixels_of(pairs: Pairs, rig: StereoRig) -> tuple[np.ndarray, np.ndarray, str]:
    """Detected pixels of the pairs, or the projections of their camera points if none.

    Returns
    -------
    uv_left, uv_right : ndarray, shape (n_pairs, 2)
    kind : {"detected", "projected"}
    """
    if pairs.uv_left is not None and pairs.uv_right is not None:
        return pairs.uv_left, pairs.uv_right, "detected"
    return (
        project_points(pairs.camera, rig, "left"),
        project_points(pairs.camera, rig, "right"),
        "projected",
    )


# --- error against the number of points (Fig. 12) -------------------------------------


@dataclass
class ErrorCurve:
    """Reprojection error against the number of points used in the calibration.

    Attributes
    ----------
    n : ndarray of int, shape (k,)
        Number of points used.
    n_trials : ndarray of int, shape (k,)
        Random subsets fitted at each ``n``.
    mean_px, std_px, median_px, min_px, max_px : ndarray, shape (k,)
        Statistics over the trials of each trial's mean reprojection error
        (mean over evaluation points and both cameras), pixels.
    rotation_deg, translation_m : ndarray, shape (k,), or None
        Mean error of the fitted transform against the reference, when given.
    evaluate : str
        ``"all"`` (every position) or ``"held_out"`` (positions not used in the fit).
    """

    n: np.ndarray
    n_trials: np.ndarray
    mean_px: np.ndarray
    std_px: np.ndarray
    median_px: np.ndarray
    min_px: np.ndarray
    max_px: np.ndarray
    rotation_deg: np.ndarray | None
    translation_m: np.ndarray | None
    evaluate: str

    _COLUMNS = (
        "n",
        "n_trials",
        "mean_px",
        "std_px",
        "median_px",
        "min_px",
        "max_px",
        "rotation_deg",
        "translation_m",
    )

    def rows(self) -> list[dict[str, float | int]]:
        """One dict per ``n`` (the table)."""
        out = []
        for i in range(self.n.size):
            row: dict[str, float | int] = {"n": int(self.n[i]), "n_trials": int(self.n_trials[i])}
            for c in self._COLUMNS[2:]:
                arr = getattr(self, c)
                if arr is not None:
                    row[c] = float(arr[i])
            out.append(row)
        return out

    def at(self, n: int) -> dict[str, float | int]:
        """The row for ``n`` points."""
        hit = np.flatnonzero(self.n == n)
        if hit.size == 0:
            raise InputError(f"no row for n={n}; the curve has n={self.n.min()}..{self.n.max()}")
        return self.rows()[int(hit[0])]

    def table(self) -> dict[str, dict[str, float | int]]:
        """The rows at the smallest N, at 25 (or the largest N below it) and at the largest N:
        ``{"n_min": ..., "n_25": ..., "n_all": ...}`` (the summary of ``result.json``)."""
        n = [int(v) for v in self.n]
        k = min(25, n[-1])
        out = {"n_min": self.at(n[0])}
        if k in n:
            out[f"n_{k}"] = self.at(k)
        out["n_all"] = self.at(n[-1])
        return out

    def to_csv(self) -> str:
        rows = self.rows()
        cols = [c for c in self._COLUMNS if c in rows[0]]
        lines = [",".join(cols)]
        for r in rows:
            lines.append(
                ",".join(str(r[c]) if c in ("n", "n_trials") else f"{r[c]:.6g}" for c in cols)
            )
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict[str, Any]:
        return {"evaluate": self.evaluate, "rows": self.rows()}


def reprojection_error_vs_n(
    tracker_points: np.typing.ArrayLike,
    camera_points: np.typing.ArrayLike,
    uv_left: np.typing.ArrayLike,
    uv_right: np.typing.ArrayLike,
    rig: StereoRig,
    *,
    n_values: Sequence[int] | None = None,
    n_repeats: int = 20,
    evaluate: Literal["all", "held_out"] = "all",
    reference: np.typing.ArrayLike | None = None,
    random_state: int | None = 0,
) -> ErrorCurve:
    """Calibrate from random subsets of N pairs and measure the reprojection error (Fig. 12).

    For each N, ``n_repeats`` random subsets of N pairs (seeded) are fitted with
    :func:`~pointshape.calibration.rigid.estimate_rigid_transform` (a degenerate
    subset is drawn again), and each fit is scored by the mean pixel distance
    between the projected tracker points and the detected marker centres over
    both cameras. At N = all there is one subset, so one trial.

    Parameters
    ----------
    tracker_points, camera_points : array-like, shape (n_pairs, 3)
    uv_left, uv_right : array-like, shape (n_pairs, 2)
    rig : stereo rig
    n_values : sequence of int, optional
        The N to try (default 3, 4, ..., n_pairs).
    n_repeats : int
        Subsets per N.
    evaluate : {"all", "held_out"}
        Score every position, or only those not used in the fit (at N = n_pairs
        there are none, and all are used).
    reference : array-like, shape (4, 4), optional
        True ``tracker2camera``; adds rotation/translation errors to the table.
    random_state : int or None

    Returns
    -------
    ErrorCurve
    """
    # shapes and NaN checked once here: inside the loop below an InputError means a
    # degenerate subset and is retried, so a bad array would end in a misleading message
    residuals(np.eye(4), tracker_points, camera_points)
    tracker = np.asarray(tracker_points, dtype=np.float64)
    camera = np.asarray(camera_points, dtype=np.float64)
    n_pairs = tracker.shape[0]
    if n_pairs < 3:
        raise InputError(f"Expected at least 3 pairs for the error curve, got {n_pairs}")
    if evaluate not in ("all", "held_out"):
        raise InputError(f"Expected evaluate 'all' or 'held_out', got {evaluate!r}")
    if int(n_repeats) < 1:
        raise InputError(f"Expected n_repeats >= 1, got {n_repeats}")
    values = list(range(3, n_pairs + 1)) if n_values is None else sorted({int(v) for v in n_values})
    bad = [v for v in values if not 3 <= v <= n_pairs]
    if bad or not values:
        raise InputError(f"Expected N values in 3..{n_pairs} (the number of pairs), got {bad}")
    cams = as_rig(rig)
    reprojection_errors(np.eye(4), camera, uv_left, uv_right, cams)  # validates the shapes
    rng = np.random.default_rng(random_state)
    ref = None if reference is None else np.asarray(reference, dtype=np.float64)
    stats: dict[str, list[float]] = {
        k: [] for k in ("mean", "std", "median", "min", "max", "rot", "trans")
    }
    trials_done = []
    for N in values:
        trials = 1 if N == n_pairs else int(n_repeats)
        scores, rots, transs = [], [], []
        attempts = 0
        while len(scores) < trials:
            attempts += 1
            if attempts > 50 * trials:
                raise InputError(f"could not draw {trials} non-degenerate subsets of {N} pairs")
            subset = rng.choice(n_pairs, size=N, replace=False)
            try:
                A2B = estimate_rigid_transform(tracker[subset], camera[subset])
            except InputError:
                continue
            if evaluate == "held_out" and N < n_pairs:
                ev = np.setdiff1d(np.arange(n_pairs), subset)
            else:
                ev = np.arange(n_pairs)
            e = reprojection_errors(
                A2B, tracker[ev], np.asarray(uv_left)[ev], np.asarray(uv_right)[ev], cams
            )
            scores.append(float(e.mean()))
            if ref is not None:
                d = transform_error(A2B, ref)
                rots.append(d["rotation_deg"])
                transs.append(d["translation_m"])
        s = np.asarray(scores)
        stats["mean"].append(s.mean())
        stats["std"].append(s.std())
        stats["median"].append(float(np.median(s)))
        stats["min"].append(s.min())
        stats["max"].append(s.max())
        if ref is not None:
            stats["rot"].append(float(np.mean(rots)))
            stats["trans"].append(float(np.mean(transs)))
        trials_done.append(trials)
    return ErrorCurve(
        n=np.asarray(values),
        n_trials=np.asarray(trials_done),
        mean_px=np.asarray(stats["mean"]),
        std_px=np.asarray(stats["std"]),
        median_px=np.asarray(stats["median"]),
        min_px=np.asarray(stats["min"]),
        max_px=np.asarray(stats["max"]),
        rotation_deg=None if ref is None else np.asarray(stats["rot"]),
        translation_m=None if ref is None else np.asarray(stats["trans"]),
        evaluate=evaluate,
    )


def inlier_error_vs_n(
    pairs: Pairs,
    rig: StereoRig,
    inliers: np.typing.ArrayLike | None = None,
    *,
    n_min: int = 3,
    n_max: int | None = None,
    n_repeats: int = 20,
    evaluate: Literal["all", "held_out"] = "all",
    reference: np.typing.ArrayLike | None = None,
    random_state: int | None = 0,
) -> ErrorCurve:
    """The error-against-N curve (Fig. 12) of a calibration's inlier pairs: what the
    ``calibrate tracker-camera`` command and the ``tracker_camera_error_vs_n`` step both run.

    Parameters
    ----------
    pairs : Pairs
        The correspondences; their detected pixels, else the projections of the camera
        points (:func:`pixels_of`).
    rig : StereoRig
    inliers : array-like of bool, shape (n_pairs,), optional
        The pairs to use (``TrackerCameraCalibration.inlier_mask``); default all.
    n_min, n_max : int
        Range of N (``n_max`` default and cap: the number of inliers).
    n_repeats, evaluate, reference, random_state
        See :func:`reprojection_error_vs_n`.

    Raises
    ------
    InputError
        ``n_min`` above the number of inliers (or ``n_max``), or a mask of the wrong length.
    """
    keep = np.ones(len(pairs), bool) if inliers is None else np.asarray(inliers, dtype=bool)
    if keep.shape != (len(pairs),):
        raise InputError(f"Expected an inlier mask of shape ({len(pairs)},), got {keep.shape}")
    n = int(keep.sum())
    top = n if n_max is None else min(int(n_max), n)
    if n_min > top:
        raise InputError(f"n_min {n_min} > n_max {top} (inlier pairs: {n})")
    uvl, uvr, _ = pixels_of(pairs, rig)
    return reprojection_error_vs_n(
        pairs.tracker[keep],
        pairs.camera[keep],
        uvl[keep],
        uvr[keep],
        rig,
        n_values=range(int(n_min), top + 1),
        n_repeats=n_repeats,
        evaluate=evaluate,
        reference=reference,
        random_state=random_state,
    )
