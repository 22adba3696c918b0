"""Tracker-camera calibration (paper section V-B): correspondences -> ``tracker2camera``.

The chain:

1. a *session*: stereo pairs of the tracker sensor with its white-tape marker,
   each with the tracker's reading of the sensor position at the same instant;
2. :func:`observe_session`: find the marker in both images and triangulate it
   (:mod:`pointshape.calibration.marker`) -> pairs (tracker point, camera point);
3. :func:`calibrate_tracker_camera`: Arun's least-squares rigid transform
   (:mod:`pointshape.calibration.rigid`), optionally RANSAC against bad pairs;
4. :func:`reprojection_errors`: tracker points -> camera_left -> left/right
   pixels, against the detected marker pixels;
5. :func:`reprojection_error_vs_n`: the paper's Fig. 12 (error against the
   number of points used), and :func:`fingertip_overlay` for Fig. 13.

Session folder (what :func:`load_session` reads; :func:`write_synthetic_session`
writes one)::

    rig.json        stereo rig: image_size, K_left, dist_left, K_right, dist_right,
                    R, T (x_right = R x_left + T, metres), optionally tracker2camera
                    (the truth, for simulated sessions)
    *.csv           one row per position: tracker_x, tracker_y, tracker_z (metres,
                    tracker frame) and the image files in columns left, right
                    (relative to the CSV; or left_image, right_image); optional
                    marker_x, marker_y, marker_z or camera_x, camera_y, camera_z
                    (true marker centre, camera_left frame: simulated sessions)
    left_000.png, right_000.png, ...

Pairs CSV (what ``pointshape calibrate tracker-camera --pairs`` reads): header
``tracker_x,tracker_y,tracker_z,camera_x,camera_y,camera_z`` (metres; any order,
extra columns allowed), optionally ``left_u,left_v,right_u,right_v`` (detected
marker pixels).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pointshape.calibration.marker import locate_marker, project_points
from pointshape.calibration.rigid import (
    check_spread,
    estimate_rigid_transform,
    ransac_rigid_transform,
    residuals,
)
from pointshape.errors import DataFormatError, InputError
from pointshape.io.outdir import atomic_write_bytes, atomic_write_text
from pointshape.io.rig import write_rig_json
from pointshape.rig import StereoRig, as_rig

TRACKER_COLUMNS = ("tracker_x", "tracker_y", "tracker_z")
CAMERA_COLUMNS = ("camera_x", "camera_y", "camera_z")
PIXEL_COLUMNS = ("left_u", "left_v", "right_u", "right_v")
MARKER_COLUMNS = ("marker_x", "marker_y", "marker_z")

#: Colours (BGR, as OpenCV draws) of the paper's Fig. 13: thumb red, index blue.
THUMB_BGR = (0, 0, 255)
INDEX_BGR = (255, 0, 0)


# --- correspondences files ------------------------------------------------------------


@dataclass
class Pairs:
    """Corresponding points of a tracker-camera calibration.

    Attributes
    ----------
    tracker : ndarray, shape (n_pairs, 3)
        Sensor positions, metres, tracker frame.
    camera : ndarray, shape (n_pairs, 3)
        Marker centres, metres, camera_left frame.
    uv_left, uv_right : ndarray, shape (n_pairs, 2), or None
        Detected marker pixels, when known.
    lines : ndarray of int, shape (n_pairs,)
        1-based line of each pair in the file it came from (0 if none).
    source : Path or None
    """

    tracker: np.ndarray
    camera: np.ndarray
    uv_left: np.ndarray | None = None
    uv_right: np.ndarray | None = None
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    source: Path | None = None

    def __len__(self) -> int:
        return int(self.tracker.shape[0])


def _read_csv_table(
    path: Path, required: Sequence[str], optional: Sequence[str] = ()
) -> tuple[dict[str, list[str]], list[int], dict[str, int]]:
    """Rows of a headed CSV as columns of strings; errors name the file and line."""
    if not path.is_file():
        raise DataFormatError("no such file", path=path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFormatError(f"cannot read the file as UTF-8 text: {exc}", path=path) from None
    rows = list(csv.reader(io.StringIO(text)))
    header_line = next((i for i, r in enumerate(rows) if any(c.strip() for c in r)), None)
    if header_line is None:
        raise DataFormatError(
            f"empty file; expected a header with {', '.join(required)}", path=path
        )
    header = [c.strip().lower() for c in rows[header_line]]
    missing = [c for c in required if c not in header]
    if missing:
        raise DataFormatError(
            f"header lacks column(s) {', '.join(missing)}; expected {','.join(required)} "
            f"(got {','.join(header)})",
            path=path,
            line=header_line + 1,
        )
    dup = sorted({c for c in header if c and header.count(c) > 1})
    if dup:
        raise DataFormatError(
            f"duplicate column(s) {', '.join(dup)}", path=path, line=header_line + 1
        )
    index = {c: header.index(c) for c in (*required, *optional) if c in header}
    cols: dict[str, list[str]] = {c: [] for c in index}
    lines = []
    for i in range(header_line + 1, len(rows)):
        row = rows[i]
        if not any(c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if len(row) != len(header):
            raise DataFormatError(
                f"expected {len(header)} fields like the header, got {len(row)}",
                path=path,
                line=i + 1,
            )
        for c, j in index.items():
            cols[c].append(row[j].strip())
        lines.append(i + 1)
    return cols, lines, index


def _numeric(
    cols: dict[str, list[str]], names: Sequence[str], lines: list[int], path: Path
) -> np.ndarray:
    out = np.empty((len(lines), len(names)))
    for k, name in enumerate(names):
        for r, text in enumerate(cols[name]):
            try:
                value = float(text)
            except ValueError:
                raise DataFormatError(
                    f"column {name}: expected a number (metres), got {text!r}",
                    path=path,
                    line=lines[r],
                ) from None
            if not math.isfinite(value):
                raise DataFormatError(
                    f"column {name}: expected a finite number, got {text!r}",
                    path=path,
                    line=lines[r],
                )
            out[r, k] = value
    return out


def read_pairs_csv(path: str | Path) -> Pairs:
    """Read tracker-camera correspondences from a CSV (see the module docstring).

    Raises
    ------
    DataFormatError
        Missing file, no header, missing columns, a row of the wrong length, a
        non-numeric / NaN / inf value (each with file:line), fewer than 3 rows,
        or collinear / coincident points.
    """
    path = Path(path)
    cols, lines, index = _read_csv_table(path, (*TRACKER_COLUMNS, *CAMERA_COLUMNS), PIXEL_COLUMNS)
    if len(lines) < 3:
        raise DataFormatError(
            f"expected at least 3 correspondences (rows), got {len(lines)}; Arun's method "
            "needs 3 non-collinear points (the paper uses 25 or more)",
            path=path,
        )
    tracker = _numeric(cols, TRACKER_COLUMNS, lines, path)
    camera = _numeric(cols, CAMERA_COLUMNS, lines, path)
    uv_left = uv_right = None
    present = [c for c in PIXEL_COLUMNS if c in index]
    if present:
        if len(present) != len(PIXEL_COLUMNS):
            raise DataFormatError(
                f"pixel columns must come as all of {','.join(PIXEL_COLUMNS)}, got only "
                f"{','.join(present)}",
                path=path,
                line=1,
            )
        pix = _numeric(cols, PIXEL_COLUMNS, lines, path)
        uv_left, uv_right = pix[:, :2], pix[:, 2:]
    for name, pts in (("tracker", tracker), ("camera", camera)):
        try:
            check_spread(pts, None, f"{name} points")
        except InputError as exc:
            raise DataFormatError(str(exc), path=path) from None
    return Pairs(tracker, camera, uv_left, uv_right, np.asarray(lines), path)


def format_pairs_csv(pairs: Pairs) -> str:
    """The pairs as CSV text (the format :func:`read_pairs_csv` reads), metres and pixels."""
    header = [*TRACKER_COLUMNS, *CAMERA_COLUMNS]
    with_px = pairs.uv_left is not None and pairs.uv_right is not None
    if with_px:
        header += list(PIXEL_COLUMNS)
    out = [",".join(header)]
    for i in range(len(pairs)):
        vals = [*pairs.tracker[i], *pairs.camera[i]]
        row = [f"{v:.9f}" for v in vals]
        if with_px:
            row += [f"{v:.4f}" for v in (*pairs.uv_left[i], *pairs.uv_right[i])]
        out.append(",".join(row))
    return "\n".join(out) + "\n"


def write_pairs_csv(path: str | Path, pairs: Pairs) -> Path:
    """Write :func:`format_pairs_csv` atomically."""
    return atomic_write_text(path, format_pairs_csv(pairs))


# --- sessions -------------------------------------------------------------------------


@dataclass
class MarkerSession:
    """A calibration session: stereo pairs of the marker and the tracker positions.

    Attributes
    ----------
    folder : Path
    rig : StereoRig
        The session's stereo rig.
    tracker : ndarray, shape (n_positions, 3)
        Tracker readings, metres, tracker frame.
    left, right : list of Path
        Image files, one pair per position.
    marker_truth : ndarray, shape (n_positions, 3), or None
        True marker centres (camera_left frame), for simulated sessions.
    tracker2camera_truth : ndarray, shape (4, 4), or None
    csv_path : Path
    lines : ndarray of int, shape (n_positions,)
        Line of each position in ``csv_path``.
    rig_path : Path
        The rig file read.
    """

    folder: Path
    rig: StereoRig
    tracker: np.ndarray
    left: list[Path]
    right: list[Path]
    marker_truth: np.ndarray | None
    tracker2camera_truth: np.ndarray | None
    csv_path: Path
    lines: np.ndarray
    rig_path: Path


def _find_one(folder: Path, pattern: str, want: str, test) -> Path:
    found = [p for p in sorted(folder.glob(pattern)) if p.is_file() and test(p)]
    if not found:
        raise DataFormatError(f"no {want} in the session folder", path=folder)
    if len(found) > 1:
        raise DataFormatError(
            f"several {want} files in the session folder ({', '.join(p.name for p in found)}); "
            "keep one",
            path=folder,
        )
    return found[0]


def _is_rig_json(p: Path) -> bool:
    try:
        return '"K_left"' in p.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return False


def _is_positions_csv(p: Path) -> bool:
    try:
        with open(p, encoding="utf-8-sig", errors="replace") as fh:
            return "tracker_x" in fh.readline().lower()
    except OSError:
        return False


def load_session(folder: str | Path, rig: str | Path | None = None) -> MarkerSession:
    """Read a calibration session folder (see the module docstring).

    Parameters
    ----------
    folder : path
        The session folder.
    rig : path, optional
        The rig JSON (default: ``rig.json`` in the folder, or its only JSON file
        with ``K_left``).

    Raises
    ------
    DataFormatError
        Missing folder, rig or CSV, bad CSV rows (file:line), missing images.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFormatError("no such session folder", path=folder)
    if rig is None:
        rig_path = folder / "rig.json"
        if not rig_path.is_file():
            rig_path = _find_one(folder, "*.json", "rig JSON (with K_left)", _is_rig_json)
    else:
        rig_path = Path(rig)
    from pointshape.calibration.rig import load_rig

    rig_data = load_rig(rig_path)
    csv_path = folder / "positions.csv"
    if not csv_path.is_file():
        csv_path = _find_one(folder, "*.csv", "positions CSV (with tracker_x)", _is_positions_csv)
    cols, lines, index = _read_csv_table(
        csv_path,
        TRACKER_COLUMNS,
        ("left", "right", "left_image", "right_image", "index", *MARKER_COLUMNS, *CAMERA_COLUMNS),
    )
    if not lines:
        raise DataFormatError("no positions (rows) in the session CSV", path=csv_path)
    tracker = _numeric(cols, TRACKER_COLUMNS, lines, csv_path)
    images: dict[str, list[Path]] = {}
    for side in ("left", "right"):
        key = side if side in index else f"{side}_image" if f"{side}_image" in index else None
        if key is not None:
            names = cols[key]
        else:
            ids = cols["index"] if "index" in index else [str(i) for i in range(len(lines))]
            names = []
            for r, text in enumerate(ids):
                try:
                    names.append(f"{side}_{int(text):03d}.png")
                except ValueError:
                    raise DataFormatError(
                        f"column index: expected an integer, got {text!r}",
                        path=csv_path,
                        line=lines[r],
                    ) from None
        paths = []
        for r, name in enumerate(names):
            p = (csv_path.parent / name) if not Path(name).is_absolute() else Path(name)
            if not p.is_file():
                raise DataFormatError(
                    f"{side} image {p} of this position does not exist",
                    path=csv_path,
                    line=lines[r],
                )
            paths.append(p)
        images[side] = paths
    truth = None
    for truth_cols in (MARKER_COLUMNS, CAMERA_COLUMNS):
        if truth is None and all(c in index for c in truth_cols):
            truth = _numeric(cols, truth_cols, lines, csv_path)
    return MarkerSession(
        folder,
        rig_data,
        tracker,
        images["left"],
        images["right"],
        truth,
        rig_data.tracker2camera,
        csv_path,
        np.asarray(lines),
        rig_path,
    )


@dataclass
class SessionObservations:
    """What :func:`observe_session` found.

    Attributes
    ----------
    pairs : Pairs
        Tracker points, triangulated marker centres and detected pixels of the
        positions where the marker was found in both images.
    index : ndarray of int, shape (n_pairs,)
        Position (row of the session CSV, 0-based) of each pair.
    triangulation_px : ndarray, shape (n_pairs, 2)
        Left/right distance between the detected centres and the reprojection of
        the triangulated point (a check of the detections against the rig).
    skipped : list of dict
        ``{"index", "line", "reason"}`` of every position left out.
    """

    pairs: Pairs
    index: np.ndarray
    triangulation_px: np.ndarray
    skipped: list[dict[str, Any]]


def observe_session(
    session: MarkerSession,
    on_missing: Literal["skip", "raise"] = "skip",
    **detect_kwargs: Any,
) -> SessionObservations:
    """Detect and triangulate the marker in every stereo pair of a session.

    Parameters
    ----------
    session : MarkerSession
    on_missing : {"skip", "raise"}
        A pair where the marker is not found (or is ambiguous) is skipped and
        reported (default) or raises.
    **detect_kwargs
        Passed to :func:`pointshape.calibration.marker.detect_marker`.

    Raises
    ------
    InputError
        ``on_missing="raise"`` and a pair fails, or fewer than 3 pairs remain.
    DataFormatError
        An unreadable image.
    """
    if on_missing not in ("skip", "raise"):
        raise InputError(f"Expected on_missing 'skip' or 'raise', got {on_missing!r}")
    cams = as_rig(session.rig)
    keep, cam_pts, uvl, uvr, tri, skipped = [], [], [], [], [], []
    for i, (lp, rp) in enumerate(zip(session.left, session.right, strict=True)):
        try:
            obs = locate_marker(lp, rp, cams, **detect_kwargs)
        except DataFormatError:
            raise
        except InputError as exc:
            if on_missing == "raise":
                raise InputError(f"{session.csv_path}:{session.lines[i]}: {exc}") from None
            skipped.append({"index": i, "line": int(session.lines[i]), "reason": str(exc)})
            continue
        keep.append(i)
        cam_pts.append(obs.point)
        uvl.append(obs.uv_left)
        uvr.append(obs.uv_right)
        tri.append(obs.reprojection_px)
    if len(keep) < 3:
        first = f"; first problem: {skipped[0]['reason']}" if skipped else ""
        raise InputError(
            f"{session.folder}: the marker was found in only {len(keep)} of "
            f"{len(session.left)} stereo pairs; at least 3 are needed{first}"
        )
    idx = np.asarray(keep)
    pairs = Pairs(
        session.tracker[idx],
        np.asarray(cam_pts),
        np.asarray(uvl),
        np.asarray(uvr),
        session.lines[idx],
        session.csv_path,
    )
    return SessionObservations(pairs, idx, np.asarray(tri), skipped)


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


def plot_error_vs_n(curve: ErrorCurve, path: str | Path, title: str | None = None) -> Path:
    """Plot the reprojection error against N (like the paper's Fig. 12) into a PNG, atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    try:
        ax.fill_between(
            curve.n,
            curve.min_px,
            curve.max_px,
            color="tab:blue",
            alpha=0.15,
            label="min-max over subsets",
        )
        ax.errorbar(
            curve.n,
            curve.mean_px,
            yerr=curve.std_px,
            fmt="o-",
            color="tab:blue",
            ms=4,
            capsize=2,
            label="mean ± std",
        )
        ax.set_xlabel("number of points used in the calibration")
        ax.set_ylabel("reprojection error (pixels)")
        ax.set_title(title or "Tracker-camera calibration: reprojection error against N")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
    finally:
        plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


# --- overlays (Fig. 13) ---------------------------------------------------------------


def overlay_points(
    image: np.typing.ArrayLike,
    groups: Sequence[tuple[np.typing.ArrayLike, tuple[int, int, int]]],
    rig: StereoRig,
    camera: str = "left",
    radius_px: int = 3,
) -> tuple[np.ndarray, list[int]]:
    """Draw 3-D points (camera_left frame) projected into an image.

    Parameters
    ----------
    image : array-like, shape (h, w) or (h, w, 3)
        The image (grey or BGR, uint8); a copy is drawn on.
    groups : sequence of (points (n, 3), colour BGR)
        Point sets in the camera_left frame, metres, each in its colour.
    rig : stereo rig
    camera : {"left", "right"}
    radius_px : int

    Returns
    -------
    drawn : ndarray of uint8, shape (h, w, 3)
        BGR image.
    n_visible : list of int
        Points of each group that landed in the image in front of the camera.
    """
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8:
        if np.issubdtype(img.dtype, np.floating):
            img = np.clip(img * 255.0, 0, 255).astype(np.uint8)
        else:
            raise InputError(f"Expected a uint8 or float image, got {img.dtype}")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"Expected an image of shape (h, w) or (h, w, 3), got {img.shape}")
    img = np.ascontiguousarray(img.copy())
    cams = as_rig(rig)
    _, _, R, t = cams.camera(camera)
    h, w = img.shape[:2]
    counts = []
    for pts, colour in groups:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        front = (pts @ R.T + t)[:, 2] > 0
        uv = project_points(pts[front], cams, camera)
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        for u, v in uv[inside]:
            cv2.circle(
                img,
                (int(round(u * 16)), int(round(v * 16))),
                radius_px * 16,
                tuple(int(c) for c in colour),
                -1,
                cv2.LINE_AA,
                shift=4,
            )
        counts.append(int(inside.sum()))
    return img, counts


def fingertip_overlay(
    image: np.typing.ArrayLike,
    thumb_tracker: np.typing.ArrayLike,
    index_tracker: np.typing.ArrayLike,
    tracker2camera: np.typing.ArrayLike,
    rig: StereoRig,
    camera: str = "left",
    radius_px: int = 2,
) -> tuple[np.ndarray, list[int]]:
    """The paper's Fig. 13: fingertip points (tracker frame) in the image, thumb red, index blue.

    Parameters
    ----------
    image : array-like, shape (h, w) or (h, w, 3)
    thumb_tracker, index_tracker : array-like, shape (n, 3)
        Fingertip positions, metres, tracker frame.
    tracker2camera : array-like, shape (4, 4)
    rig : stereo rig
    camera : {"left", "right"}
    radius_px : int

    Returns
    -------
    drawn : ndarray of uint8, shape (h, w, 3)
    n_visible : list of int
        Thumb and index points drawn.
    """
    T = np.asarray(tracker2camera, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"Expected tracker2camera of shape (4, 4), got shape {T.shape}")

    def to_cam(p):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        return p @ T[:3, :3].T + T[:3, 3]

    return overlay_points(
        image,
        [(to_cam(thumb_tracker), THUMB_BGR), (to_cam(index_tracker), INDEX_BGR)],
        rig,
        camera,
        radius_px,
    )


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Encode an image (BGR or grey, uint8) as PNG and write it atomically."""
    import cv2

    ok, buf = cv2.imencode(".png", np.asarray(image))
    if not ok:
        raise InputError(f"cannot encode an image of shape {np.shape(image)} as PNG")
    return atomic_write_bytes(path, buf.tobytes())


# --- synthetic sessions (tests, trying settings) --------------------------------------


def synthetic_rig(
    image_size: tuple[int, int] = (640, 480),
    focal_px: float = 800.0,
    baseline_m: float = 0.10,
    vergence_deg: float = 0.0,
):
    """A stereo rig like the paper's (two 640x480 Guppy cameras 10 cm apart), no distortion.

    Parallel cameras turned to ``vergence_deg`` with ``StereoRig.with_vergence``
    (each toed in by half of it).

    Returns
    -------
    rig : StereoRig
    """

    w, h = image_size
    K = np.array([[focal_px, 0.0, (w - 1) / 2], [0.0, focal_px, (h - 1) / 2], [0.0, 0.0, 1.0]])
    rig = StereoRig(
        image_size=(w, h),
        K_left=K,
        dist_left=np.zeros(5),
        K_right=K.copy(),
        dist_right=np.zeros(5),
        R=np.eye(3),
        T=np.array([-baseline_m, 0.0, 0.0]),
    )
    return rig.with_vergence(vergence_deg) if vergence_deg else rig


def draw_disc(
    image: np.ndarray,
    center: np.typing.ArrayLike,
    radius_px: float,
    level: float,
    supersample: int = 8,
) -> np.ndarray:
    """Paint an exactly anti-aliased disc into a float image, in place (and return it).

    Each pixel gets the disc's area coverage (sampled on a ``supersample`` grid)
    blended toward ``level``. Written by hand because ``cv2.circle`` with
    ``LINE_AA`` and sub-pixel ``shift`` misplaces the disc by up to ~0.1 px,
    which is more than the detector's error and would blur the tests.

    Parameters
    ----------
    image : ndarray of float32, shape (h, w)
    center : array-like, shape (2,)
        (u, v) in pixels, pixel centres at integers.
    radius_px : float
    level : float
        Brightness of the disc (0..1).
    supersample : int

    Returns
    -------
    image : ndarray, shape (h, w)
    """
    u, v = (float(c) for c in np.asarray(center, dtype=np.float64).reshape(2))
    h, w = image.shape
    x0, x1 = max(int(np.floor(u - radius_px)) - 1, 0), min(int(np.ceil(u + radius_px)) + 2, w)
    y0, y1 = max(int(np.floor(v - radius_px)) - 1, 0), min(int(np.ceil(v + radius_px)) + 2, h)
    if x0 >= x1 or y0 >= y1:
        return image
    s = int(supersample)
    offs = (np.arange(s) + 0.5) / s - 0.5
    xs = (np.arange(x0, x1)[:, None] + offs[None, :]).reshape(-1)
    ys = (np.arange(y0, y1)[:, None] + offs[None, :]).reshape(-1)
    inside = ((xs[None, :] - u) ** 2 + (ys[:, None] - v) ** 2) <= radius_px**2
    cover = inside.reshape(y1 - y0, s, x1 - x0, s).mean(axis=(1, 3)).astype(np.float32)
    roi = image[y0:y1, x0:x1]
    roi += cover * (np.float32(level) - roi)
    return image


def render_marker_pair(
    point: np.typing.ArrayLike,
    rig: StereoRig,
    radius_m: float = 0.006,
    noise: float = 0.01,
    rng: np.random.Generator | None = None,
    extra_blobs: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw the marker (a bright anti-aliased disc on a dark sensor body) at a 3-D point.

    A lightweight 2-D stand-in for the rendered session, for tests: the disc is
    drawn at the exact projection of ``point`` with the projected radius.

    Parameters
    ----------
    point : array-like, shape (3,)
        Marker centre, metres, camera_left frame.
    rig : stereo rig (with ``image_size``)
    radius_m : float
        Marker radius.
    noise : float
        Standard deviation of the Gaussian image noise (0..1 scale).
    rng : Generator, optional
    extra_blobs : int
        Bright distractors to add (to test ambiguity).

    Returns
    -------
    left, right : ndarray of uint8, shape (h, w)
    """
    import cv2

    cams = as_rig(rig)
    if cams.image_size is None:
        raise InputError("render_marker_pair needs the rig's image_size")
    rng = np.random.default_rng(0) if rng is None else rng
    w, h = cams.image_size
    p = np.asarray(point, dtype=np.float64).reshape(1, 3)
    out = []
    for side in ("left", "right"):
        K, _, R, t = cams.camera(side)
        z = float((p @ R.T + t)[0, 2])
        uv = project_points(p, cams, side)[0]
        r_px = K[0, 0] * radius_m / z
        img = np.full((h, w), 0.05, np.float32)
        c = (int(round(uv[0] * 256)), int(round(uv[1] * 256)))
        half = int(round(2.2 * r_px * 256))
        cv2.rectangle(
            img,
            (c[0] - half, c[1] - half),
            (c[0] + half, c[1] + int(1.5 * half)),
            0.12,
            -1,
            cv2.LINE_AA,
            shift=8,
        )
        draw_disc(img, uv, r_px, 0.95)
        for _ in range(extra_blobs):
            draw_disc(img, rng.uniform([20, 20], [w - 20, h - 20]), r_px, 0.9)
        img += rng.normal(0.0, noise, img.shape).astype(np.float32)
        out.append(np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8))
    return out[0], out[1]


def write_synthetic_session(
    folder: str | Path,
    tracker2camera: np.typing.ArrayLike,
    camera_points: np.typing.ArrayLike,
    rig: StereoRig | None = None,
    tracker_noise_m: float = 0.0008,
    image_noise: float = 0.01,
    radius_m: float = 0.006,
    random_state: int | None = 0,
) -> Path:
    """Write a synthetic calibration session folder (see the module docstring).

    Parameters
    ----------
    folder : path
        Created if needed; files in it are overwritten.
    tracker2camera : array-like, shape (4, 4)
        The truth (written into ``rig.json``).
    camera_points : array-like, shape (n_positions, 3)
        Marker centres, metres, camera_left frame.
    rig : StereoRig, optional
        Default :func:`synthetic_rig`.
    tracker_noise_m : float
        3-D RMS of the Gaussian noise added to the tracker readings (the
        Liberty's static floor is about 0.8 mm).
    image_noise : float
        See :func:`render_marker_pair`.
    radius_m : float
    random_state : int or None

    Returns
    -------
    folder : Path
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    from dataclasses import replace

    rig = synthetic_rig() if rig is None else rig
    rng = np.random.default_rng(random_state)
    T = np.asarray(tracker2camera, dtype=np.float64)
    cam = np.asarray(camera_points, dtype=np.float64)
    c2t = np.linalg.inv(T)
    tracker = cam @ c2t[:3, :3].T + c2t[:3, 3]
    tracker = tracker + rng.normal(0.0, tracker_noise_m / np.sqrt(3.0), tracker.shape)
    write_rig_json(replace(rig, tracker2camera=T), folder / "rig.json")
    lines = ["index,left,right,tracker_x,tracker_y,tracker_z,marker_x,marker_y,marker_z"]
    for i, p in enumerate(cam):
        left, right = render_marker_pair(p, rig, radius_m, image_noise, rng)
        write_png(folder / f"left_{i:03d}.png", left)
        write_png(folder / f"right_{i:03d}.png", right)
        vals = ",".join(f"{v:.9f}" for v in (*tracker[i], *p))
        lines.append(f"{i},left_{i:03d}.png,right_{i:03d}.png,{vals}")
    atomic_write_text(folder / "positions.csv", "\n".join(lines) + "\n")
    return folder


def random_workspace_points(
    n: int,
    random_state: int | None = 0,
    x_m: tuple[float, float] = (-0.15, 0.15),
    y_m: tuple[float, float] = (-0.10, 0.10),
    z_m: tuple[float, float] = (0.45, 0.75),
) -> np.ndarray:
    """Uniform random marker positions in front of the left camera, shape (n, 3), metres."""
    rng = np.random.default_rng(random_state)
    return np.c_[rng.uniform(*x_m, n), rng.uniform(*y_m, n), rng.uniform(*z_m, n)]


__all__ = [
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
