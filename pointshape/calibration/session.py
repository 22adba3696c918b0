"""Tracker-camera calibration sessions (paper section V-B): folders of stereo pairs of the
tracker sensor's marker, each with the tracker's reading at the same instant.

Session folder (what :func:`load_session` reads;
:func:`pointshape.sim.marker_session.write_synthetic_session` writes one)::

    rig.json        stereo rig: image_size, K_left, dist_left, K_right, dist_right,
                    R, T (x_right = R x_left + T, metres), optionally tracker2camera
                    (the truth, for simulated sessions)
    *.csv           one row per position: tracker_x, tracker_y, tracker_z (metres,
                    tracker frame) and the image files in columns left, right
                    (relative to the CSV; or left_image, right_image); optional
                    marker_x, marker_y, marker_z or camera_x, camera_y, camera_z
                    (true marker centre, camera_left frame: simulated sessions)
    left_000.png, right_000.png, ...

:func:`observe_session` finds the marker in both images and triangulates it
(:mod:`pointshape.calibration.marker`) into pairs (tracker point, camera point).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pointshape.calibration.marker import MarkerDetection, locate_marker
from pointshape.errors import DataFormatError, InputError
from pointshape.io.pairs import (
    CAMERA_COLUMNS,
    MARKER_COLUMNS,
    TRACKER_COLUMNS,
    Pairs,
    numeric_columns,
    read_csv_table,
)
from pointshape.io.rig import load_rig
from pointshape.rig import StereoRig, as_rig

__all__ = ["MarkerSession", "SessionObservations", "load_session", "observe_session"]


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
    rig_data = load_rig(rig_path)
    csv_path = folder / "positions.csv"
    if not csv_path.is_file():
        csv_path = _find_one(folder, "*.csv", "positions CSV (with tracker_x)", _is_positions_csv)
    cols, lines, index = read_csv_table(
        csv_path,
        TRACKER_COLUMNS,
        ("left", "right", "left_image", "right_image", "index", *MARKER_COLUMNS, *CAMERA_COLUMNS),
    )
    if not lines:
        raise DataFormatError("no positions (rows) in the session CSV", path=csv_path)
    tracker = numeric_columns(cols, TRACKER_COLUMNS, lines, csv_path)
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
            truth = numeric_columns(cols, truth_cols, lines, csv_path)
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
    detection: MarkerDetection | None = None,
    **overrides: Any,
) -> SessionObservations:
    """Detect and triangulate the marker in every stereo pair of a session.

    Parameters
    ----------
    session : MarkerSession
    on_missing : {"skip", "raise"}
        A pair where the marker is not found (or is ambiguous) is skipped and
        reported (default) or raises.
    detection : MarkerDetection, optional
        The detector's parameters (:func:`pointshape.calibration.marker.detect_marker`).
    **overrides
        Fields of :class:`~pointshape.calibration.marker.MarkerDetection` to change.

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
    d = MarkerDetection.of(detection, **overrides)
    keep, cam_pts, uvl, uvr, tri, skipped = [], [], [], [], [], []
    for i, (lp, rp) in enumerate(zip(session.left, session.right, strict=True)):
        try:
            obs = locate_marker(lp, rp, cams, detection=d)
        except DataFormatError:
            raise
        except InputError as exc:
            if on_missing == "raise":
                raise exc.add_context(path=session.csv_path, line=int(session.lines[i])) from None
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
