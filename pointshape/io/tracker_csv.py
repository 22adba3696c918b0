"""Tracker recordings as CSV with a header, read and write.

Columns (case-insensitive, any order, extra columns ignored): ``time`` (s), ``station``,
``x``, ``y``, ``z`` (in the given unit), ``azimuth``, ``elevation``, ``roll`` (degrees),
and optionally ``frame``.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from pointshape.errors import DataFormatError
from pointshape.io.liberty import (
    _MAX_SKIPPED_KEPT,
    _check_on_error,
    _check_stations_present,
    _check_units,
    _frames_from_counter,
    _frames_from_stations,
    _read_bytes,
    _station_names,
)
from pointshape.io.outdir import atomic_write_text
from pointshape.io.recording import (
    TrackerRecording,
    bad_station_rows,
    station_row_problem,
)
from pointshape.units import metres_per_unit

#: Columns a tracker CSV must have, in the order the reader stores them.
REQUIRED_COLUMNS = ("time", "station", "x", "y", "z", "azimuth", "elevation", "roll")
OPTIONAL_COLUMNS = ("frame",)


def _header(text: str, path: Path) -> tuple[int, list[str], dict[str, int]]:
    """Line number of the header, its names, and the column of each known name."""
    found = next(((i, ln) for i, ln in enumerate(text.split("\n"), start=1) if ln.strip()), None)
    if found is None:
        raise DataFormatError(
            "empty file: expected a CSV header with " + ", ".join(REQUIRED_COLUMNS), path=path
        )
    number, line = found
    names = [n.strip().lower() for n in next(csv.reader([line]))]
    where: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            if name in where:
                raise DataFormatError(
                    f"column {name!r} appears twice in the header", path=path, line=number
                )
            where[name] = i
    missing = [c for c in REQUIRED_COLUMNS if c not in where]
    if missing:
        raise DataFormatError(
            f"missing column{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}: "
            f"the header has {', '.join(names)}; expected {', '.join(REQUIRED_COLUMNS)} "
            "(any order, case-insensitive)",
            path=path,
            line=number,
        )
    return number, names, where


def _checked_columns(where: dict[str, int]) -> list[str]:
    return [c for c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS if c in where and c != "station"]


def _row_problem(
    row: np.ndarray, names: list[str], where: dict[str, int], stations: Mapping[int, str] | None
) -> str | None:
    cols = _checked_columns(where)
    return station_row_problem(
        float(row[where["station"]]),
        row[[where[c] for c in cols]],
        [f"column {c!r}" for c in cols],
        stations,
        "column 'station' is {s} (expected a station number 1-{max})",
    )


def _bad_rows(
    table: np.ndarray, where: dict[str, int], stations: Mapping[int, str] | None
) -> np.ndarray:
    cols = [where[c] for c in _checked_columns(where)]
    return bad_station_rows(table[:, where["station"]], table[:, cols], stations)


def read_tracker_csv(
    path: str | Path,
    units: str,
    stations: Mapping[int, str] | Iterable[int] | None = None,
    on_error: str = "raise",
) -> TrackerRecording:
    """Read a tracker recording from CSV.

    Parameters
    ----------
    path : path-like
        The file; first non-empty line is the header.
    units : {"in", "cm", "m"}
        Length unit of ``x``, ``y``, ``z`` (explicit, never guessed).
    stations : mapping of int to str, or iterable of int, optional
        Expected stations; any other is a bad row, and each must appear.
    on_error : {"raise", "skip"}
        On a bad row raise :class:`DataFormatError` naming its line, or skip and count it.

    Returns
    -------
    recording : TrackerRecording
        Positions in metres; time in seconds since the first row; frames from the ``frame``
        column, else assembled by station (a new frame where the station does not increase).

    Raises
    ------
    DataFormatError
        Missing/duplicate column, wrong number of fields, non-numeric or non-finite value,
        bad, unknown or missing station, empty file (file:line and what was expected).
    """
    path = Path(path)
    scale = _check_units(units)
    _check_on_error(on_error)
    names_of = _station_names(stations)
    raw = _read_bytes(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise DataFormatError(
            f"not UTF-8 text (byte 0x{raw[exc.start]:02x})", path=path, line=line
        ) from None
    header_line, names, where = _header(text, path)
    body = text.split("\n", header_line)[header_line] if text.count("\n") >= header_line else ""
    n_cols = len(names)
    body_lines = [ln.removesuffix("\r") for ln in body.split("\n")]
    data_lines = [i for i, ln in enumerate(body_lines, start=header_line + 1) if ln.strip()]
    if not data_lines:
        raise DataFormatError("no data rows after the header", path=path, line=header_line)

    table = None
    try:
        table = np.loadtxt(
            io.StringIO(body), delimiter=",", dtype=np.float64, comments=None, ndmin=2
        )
    except ValueError:
        table = None
    if table is not None and table.shape == (len(data_lines), n_cols):
        lines = np.array(data_lines, dtype=np.int64)
        skipped: list[int] = []
    else:
        table, lines, skipped = _parse_slow(body_lines, header_line, names, where, path, on_error)

    bad = _bad_rows(table, where, names_of)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        if on_error == "raise":
            msg = _row_problem(table[first], names, where, names_of) or "bad row"
            raise DataFormatError(msg, path=path, line=int(lines[first]))
        skipped = sorted(skipped + lines[bad].tolist())
        table, lines = table[~bad], lines[~bad]
    if table.shape[0] == 0:
        if skipped:
            raise DataFormatError(
                f"no valid rows: all {len(skipped)} rows were skipped as bad "
                f"(first bad at line {skipped[0]})",
                path=path,
            )
        raise DataFormatError("no data rows after the header", path=path, line=header_line)
    station = table[:, where["station"]].astype(np.int64)
    if names_of is not None:
        _check_stations_present(station, names_of, path)
    t = table[:, where["time"]]
    if "frame" in where:
        frame = _frames_from_counter(table[:, where["frame"]])
    else:
        frame = _frames_from_stations(station)
    return TrackerRecording(
        station=station,
        position=table[:, [where["x"], where["y"], where["z"]]] * scale,
        euler_deg=table[:, [where["azimuth"], where["elevation"], where["roll"]]],
        time=t - t[0],
        frame=frame.astype(np.int64),
        source=path,
        n_skipped=len(skipped),
        skipped_lines=skipped[:_MAX_SKIPPED_KEPT],
    )


def _parse_slow(
    body_lines: list[str],
    header_line: int,
    names: list[str],
    where: dict[str, int],
    path: Path,
    on_error: str,
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Row by row with the csv module: the exact first problem, or every bad row."""
    n_cols = len(names)
    rows, lines, skipped = [], [], []
    used = {i: n for n, i in where.items()}
    for number, line in enumerate(body_lines, start=header_line + 1):
        if not line.strip():
            continue
        try:
            fields = next(csv.reader([line]))
        except csv.Error as exc:
            problem = f"not a CSV row ({exc})"
            fields = []
        else:
            problem = None
        if problem is None and len(fields) != n_cols:
            problem = (
                f"expected {n_cols} fields (as the header: {', '.join(names)}), got {len(fields)}"
            )
        row = np.full(n_cols, np.nan)
        if problem is None:
            for i, tok in enumerate(fields):
                if i not in used:
                    continue  # extra columns are not read
                try:
                    row[i] = float(tok)
                except ValueError:
                    problem = f"column {used[i]!r} is not a number (expected a decimal number)"
                    break
        if problem is not None:
            if on_error == "raise":
                raise DataFormatError(problem, path=path, line=number)
            skipped.append(number)
            continue
        rows.append(row)
        lines.append(number)
    table = np.asarray(rows, dtype=np.float64).reshape(-1, n_cols)
    return table, np.asarray(lines, dtype=np.int64), skipped


def write_tracker_csv(path: str | Path, recording: TrackerRecording, units: str = "m") -> Path:
    """Write a recording as CSV (``time,frame,station,x,y,z,azimuth,elevation,roll``).

    Parameters
    ----------
    path : path-like
        File to write (atomically).
    recording : TrackerRecording
        Samples in metres and degrees.
    units : {"in", "cm", "m"}
        Length unit of ``x``, ``y``, ``z`` in the file.

    Returns
    -------
    path : Path
    """
    scale = 1.0 / metres_per_unit(units)
    table = np.column_stack(
        [
            recording.time,
            recording.frame,
            recording.station,
            np.asarray(recording.position) * scale,
            recording.euler_deg,
        ]
    )
    buf = io.StringIO()
    buf.write("time,frame,station,x,y,z,azimuth,elevation,roll\n")
    np.savetxt(buf, table, fmt=["%.6f", "%d", "%d"] + ["%.6f"] * 3 + ["%.4f"] * 3, delimiter=",")
    return atomic_write_text(path, buf.getvalue())
