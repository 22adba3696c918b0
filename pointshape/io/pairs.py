"""Tracker-camera correspondences files (pairs CSV), and the headed-CSV table reader that the
calibration session folders share.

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

import numpy as np

from pointshape.cloud import check_spread
from pointshape.errors import DataFormatError, InputError
from pointshape.io.outdir import atomic_write_text

__all__ = [
    "CAMERA_COLUMNS",
    "MARKER_COLUMNS",
    "PIXEL_COLUMNS",
    "TRACKER_COLUMNS",
    "Pairs",
    "format_pairs_csv",
    "numeric_columns",
    "read_csv_table",
    "read_pairs_csv",
    "write_pairs_csv",
]

TRACKER_COLUMNS = ("tracker_x", "tracker_y", "tracker_z")
CAMERA_COLUMNS = ("camera_x", "camera_y", "camera_z")
PIXEL_COLUMNS = ("left_u", "left_v", "right_u", "right_v")
MARKER_COLUMNS = ("marker_x", "marker_y", "marker_z")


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


def read_csv_table(
    path: Path, required: Sequence[str], optional: Sequence[str] = ()
) -> tuple[dict[str, list[str]], list[int], dict[str, int]]:
    """Rows of a headed CSV as columns of strings; errors name the file and line.

    Returns
    -------
    columns : dict of str to list of str
        The ``required`` and present ``optional`` columns (lower-case names).
    lines : list of int
        1-based line of each data row.
    index : dict of str to int
        Position of each column in the header.
    """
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


def numeric_columns(
    cols: dict[str, list[str]], names: Sequence[str], lines: list[int], path: Path
) -> np.ndarray:
    """Columns of :func:`read_csv_table` as finite floats, shape (n_rows, len(names)); a bad
    value raises :class:`DataFormatError` naming the file, line and column."""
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
    """Read tracker-camera correspondences from a CSV (the format in the module docstring).

    Raises
    ------
    DataFormatError
        Missing file, no header, missing columns, a row of the wrong length, a
        non-numeric / NaN / inf value (each with file:line), fewer than 3 rows,
        or collinear / coincident points.
    """
    path = Path(path)
    cols, lines, index = read_csv_table(path, (*TRACKER_COLUMNS, *CAMERA_COLUMNS), PIXEL_COLUMNS)
    if len(lines) < 3:
        raise DataFormatError(
            f"expected at least 3 correspondences (rows), got {len(lines)}; Arun's method "
            "needs 3 non-collinear points (the paper uses 25 or more)",
            path=path,
        )
    tracker = numeric_columns(cols, TRACKER_COLUMNS, lines, path)
    camera = numeric_columns(cols, CAMERA_COLUMNS, lines, path)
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
        pix = numeric_columns(cols, PIXEL_COLUMNS, lines, path)
        uv_left, uv_right = pix[:, :2], pix[:, 2:]
    for name, pts in (("tracker", tracker), ("camera", camera)):
        try:
            check_spread(pts, None, f"{name} points")
        except InputError as exc:
            raise DataFormatError.from_error(exc, path=path) from None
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
