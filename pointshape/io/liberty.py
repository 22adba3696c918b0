"""Polhemus Liberty tracker files, ASCII and binary (``F1``), read and write.

Why one file of ~950 lines: one device format in its two encodings, sharing one output-list
layout table, one recording builder and the writers the readers are tested against; split
it by encoding only if a third one comes.

ASCII, default output list ``O*,2,4,1``: per station per frame one line
``<station><flag> x y z azimuth elevation roll`` terminated by CR LF, positions in
inches (``U0``, the device default) or centimetres (``U1``), Euler angles in degrees.
The first field is the station number, possibly followed by one flag/error letter
(``1``, ``01``, ``1A``); the flag is accepted and not kept.

Binary (``F1``): per station per frame one record, an 8-byte header
``b"LY"``, uint8 station, uint8 initiating command (``P``), uint8 error, uint8 reserved,
uint16 little-endian payload size in bytes, then the values of the output list, little
endian: float32 for position, Euler angles and quaternion, uint32 for the timestamp (ms)
and the frame count.

Reading is vectorised (a 1,000,000-line file in well under 2 s); a line-by-line pass
runs only to name the first bad line exactly or to skip bad lines (``on_error="skip"``).
"""

from __future__ import annotations

import io
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pointshape.errors import ConfigError, DataFormatError
from pointshape.io.outdir import atomic_write_bytes
from pointshape.io.recording import (
    TrackerRecording,
    bad_station_rows,
    station_label,
    station_row_problem,
)
from pointshape.units import metres_per_unit

#: Output-list items this module knows: item -> (name, number of values).
OUTPUT_ITEMS: dict[int, tuple[str, int]] = {
    0: ("space", 0),
    1: ("crlf", 0),
    2: ("position", 3),
    4: ("euler", 3),
    7: ("quaternion", 4),
    8: ("timestamp", 1),
    9: ("framecount", 1),
}

_FIELD_NAMES: dict[str, tuple[str, ...]] = {
    "position": ("x", "y", "z"),
    "euler": ("azimuth", "elevation", "roll"),
    "quaternion": ("qw", "qx", "qy", "qz"),
    "timestamp": ("timestamp_ms",),
    "framecount": ("frame_count",),
}

#: Record header of a binary record: magic, station, command, error, reserved, payload size.
BINARY_HEADER = np.dtype(
    [
        ("magic", "S2"),
        ("station", "u1"),
        ("command", "u1"),
        ("error", "u1"),
        ("reserved", "u1"),
        ("size", "<u2"),
    ]
)
_BINARY_TYPES = {
    "position": "<f4",
    "euler": "<f4",
    "quaternion": "<f4",
    "timestamp": "<u4",
    "framecount": "<u4",
}

# Fixed-width ASCII formats of the values (what the device writes is fixed width too).
_ASCII_FORMAT = {
    "position": " %9.4f",  # 0.0001 in / cm resolution, well below the 0.8 mm error floor
    "euler": " %9.3f",  # 0.001 deg
    "quaternion": " %9.6f",
    "timestamp": " %10d",  # milliseconds
    "framecount": " %8d",
}

_STATION_RE = re.compile(r"^(\d{1,3})([A-Za-z]?)$", re.ASCII)
_MAX_SKIPPED_KEPT = 1000  # line numbers kept in TrackerRecording.skipped_lines


# --------------------------------------------------------------------------- layout


@dataclass(frozen=True)
class _Layout:
    """Which values a record holds, from the output list."""

    items: tuple[int, ...]
    kinds: tuple[str, ...]  # value items in order ("position", "euler", ...)
    columns: dict[str, slice]  # kind -> columns of the value table
    names: tuple[str, ...]  # name of every value column

    @property
    def n_values(self) -> int:
        return len(self.names)

    def describe(self) -> str:
        return f"{' '.join(self.names)}; output list {','.join(map(str, self.items))}"


def _layout(output_list: Sequence[int]) -> _Layout:
    try:
        items = tuple(int(i) for i in output_list)
    except (TypeError, ValueError):
        raise ConfigError(
            f"output_list: expected a list of integers, got {output_list!r}"
        ) from None
    unknown = [i for i in items if i not in OUTPUT_ITEMS]
    if unknown:
        raise ConfigError(
            f"output_list: unknown item(s) {unknown}: expected items of "
            f"{sorted(OUTPUT_ITEMS)} (0 space, 1 CR LF, 2 position, 4 Euler angles, "
            "7 quaternion, 8 timestamp ms, 9 frame count)"
        )
    if 2 not in items:
        raise ConfigError("output_list: item 2 (position) is required")
    if 4 not in items and 7 not in items:
        raise ConfigError("output_list: item 4 (Euler angles) or 7 (quaternion) is required")
    kinds, columns, names = [], {}, []
    for item in items:
        kind, k = OUTPUT_ITEMS[item]
        if k == 0:
            continue
        if kind in columns:
            raise ConfigError(f"output_list: item {item} ({kind}) appears twice")
        columns[kind] = slice(len(names), len(names) + k)
        kinds.append(kind)
        names.extend(_FIELD_NAMES[kind])
    return _Layout(items, tuple(kinds), columns, tuple(names))


def _check_units(units: str | None) -> float:
    if units is None:
        raise ConfigError("units not given: pass units='in', 'cm' or 'm' (never guessed)")
    return metres_per_unit(units)


def _check_on_error(on_error: str) -> None:
    if on_error not in ("raise", "skip"):
        raise ConfigError(f"on_error: expected 'raise' or 'skip', got {on_error!r}")


def _station_names(stations: Mapping[int, str] | Iterable[int] | None) -> dict[int, str] | None:
    if stations is None:
        return None
    if isinstance(stations, Mapping):
        return {int(k): str(v) for k, v in stations.items()}
    return {int(s): "" for s in stations}


def _check_stations_present(station: np.ndarray, stations: Mapping[int, str], path: Path) -> None:
    """Raise if a station the device config expects never appears in the recording."""
    present = set(np.unique(station).tolist())
    missing = [s for s in sorted(stations) if s not in present]
    if missing:
        have = ", ".join(station_label(s, stations) for s in sorted(present))
        need = ", ".join(station_label(s, stations) for s in sorted(stations))
        miss = ", ".join(station_label(s, stations) for s in missing)
        raise DataFormatError(
            f"station {miss} missing: the recording holds only station {have}, "
            f"the device config expects stations {need}",
            path=path,
        )


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DataFormatError("no such file", path=path) from None
    except IsADirectoryError:
        raise DataFormatError("is a folder, expected a tracker file", path=path) from None
    except OSError as exc:
        raise DataFormatError(f"cannot read ({exc.strerror or exc})", path=path) from None


# --------------------------------------------------------------------------- row checks


def _row_problem(
    layout: _Layout, station: int, values: np.ndarray, stations: Mapping[int, str] | None
) -> str | None:
    """What is wrong with one parsed record (``None`` if nothing)."""
    labels = [f"field {j + 2} ({name})" for j, name in enumerate(layout.names)]
    problem = station_row_problem(
        station, values, labels, stations, "station {s} is not a station number (expected 1-{max})"
    )
    if problem is None and "quaternion" in layout.columns and "euler" not in layout.columns:
        if not np.linalg.norm(values[layout.columns["quaternion"]]) > 0:
            return "quaternion (qw qx qy qz) has zero length"
    return problem


def _bad_rows(
    layout: _Layout, station: np.ndarray, values: np.ndarray, stations: Mapping[int, str] | None
) -> np.ndarray:
    """Vectorised :func:`_row_problem`: mask of records with a problem."""
    bad = bad_station_rows(station, values, stations)
    if "quaternion" in layout.columns and "euler" not in layout.columns:
        bad |= ~(np.linalg.norm(values[:, layout.columns["quaternion"]], axis=1) > 0)
    return bad


# --------------------------------------------------------------------------- building


def _frames_from_stations(station: np.ndarray) -> np.ndarray:
    """Frame index of each sample: a new frame starts where the station number does not
    increase (the device writes the stations of a frame in ascending order, so a repeated
    station always starts a new frame)."""
    new = np.ones(station.shape[0], dtype=bool)
    new[1:] = station[1:] <= station[:-1]
    return np.cumsum(new) - 1


def _frames_from_counter(counter: np.ndarray) -> np.ndarray:
    new = np.ones(counter.shape[0], dtype=bool)
    new[1:] = counter[1:] != counter[:-1]
    return np.cumsum(new) - 1


def euler_deg_from_quaternion(q: np.typing.ArrayLike) -> np.ndarray:
    """Polhemus Euler angles of quaternions.

    Parameters
    ----------
    q : array-like, shape (n, 4)
        Quaternions ``(w, x, y, z)``, not necessarily of unit length (non-zero).

    Returns
    -------
    euler_deg : ndarray, shape (n, 3)
        Azimuth, elevation, roll in degrees (intrinsic z-y'-x'').
    """
    from scipy.spatial.transform import Rotation

    q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    if q.shape[0] == 0:
        return np.zeros((0, 3))
    # (w, x, y, z) -> scipy's (x, y, z, w); ``scalar_first=`` needs SciPy >= 1.14, we allow 1.11
    return Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler("ZYX", degrees=True)


def quaternion_from_euler_deg(euler_deg: np.typing.ArrayLike) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` of Polhemus Euler angles.

    Parameters
    ----------
    euler_deg : array-like, shape (n, 3)
        Azimuth, elevation, roll in degrees (intrinsic z-y'-x'').

    Returns
    -------
    q : ndarray, shape (n, 4)
        Quaternions, scalar first, with ``w >= 0``.
    """
    from scipy.spatial.transform import Rotation

    e = np.asarray(euler_deg, dtype=np.float64).reshape(-1, 3)
    if e.shape[0] == 0:
        return np.zeros((0, 4))
    q = Rotation.from_euler("ZYX", e, degrees=True).as_quat()[:, [3, 0, 1, 2]]
    q[q[:, 0] < 0] *= -1.0
    return q


def _screen(
    path: Path,
    layout: _Layout,
    station: np.ndarray,
    values: np.ndarray,
    loc: np.ndarray,
    stations: Mapping[int, str] | None,
    on_error: str,
    loc_is_offset: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """Check parsed records: raise on the first bad one, or drop them and return their locations."""
    bad = _bad_rows(layout, station, values, stations)
    if not bad.any():
        return station, values, loc, []
    if on_error == "raise":
        first = int(np.flatnonzero(bad)[0])
        msg = _row_problem(layout, int(station[first]), values[first], stations)
        where = {"offset" if loc_is_offset else "line": int(loc[first])}
        raise DataFormatError(msg or "bad record", path=path, **where)
    keep = ~bad
    return station[keep], values[keep], loc[keep], loc[bad].tolist()


def _build_recording(
    path: Path,
    layout: _Layout,
    station: np.ndarray,
    values: np.ndarray,
    skipped: list[int],
    n_skipped: int,
    *,
    scale: float,
    stations: Mapping[int, str] | None,
    sample_rate_hz: float | None,
    loc_is_offset: bool,
) -> TrackerRecording:
    """Turn screened records into a recording (empty and missing-station checks first)."""
    what = "records" if loc_is_offset else "lines"
    if station.shape[0] == 0:
        if n_skipped:
            raise DataFormatError(
                f"no valid tracker records: all {n_skipped} {what} were skipped as bad "
                f"(first bad at {'byte' if loc_is_offset else 'line'} {skipped[0]})",
                path=path,
            )
        raise DataFormatError(
            f"empty file: expected tracker {what} ({layout.describe()})", path=path
        )
    if stations is not None:
        _check_stations_present(station, stations, path)

    cols = layout.columns
    position = values[:, cols["position"]] * scale
    if "euler" in cols:
        euler = values[:, cols["euler"]].copy()
    else:
        euler = euler_deg_from_quaternion(values[:, cols["quaternion"]])
    if "framecount" in cols:
        counter = values[:, cols["framecount"]][:, 0]
        frame = _frames_from_counter(counter)
    else:
        counter = None
        frame = _frames_from_stations(station)
    if "timestamp" in cols:
        ts = values[:, cols["timestamp"]][:, 0]
        time = (ts - ts[0]) / 1000.0
    else:
        if sample_rate_hz is None:
            raise ConfigError(
                f"{path}: sample_rate_hz is needed to time the samples: the output list "
                f"{','.join(map(str, layout.items))} has no timestamp (item 8); set it in the "
                "device config or pass sample_rate_hz"
            )
        ticks = (counter - counter[0]) if counter is not None else frame
        time = ticks / float(sample_rate_hz)
    return TrackerRecording(
        station=station.astype(np.int64),
        position=position,
        euler_deg=euler,
        time=np.asarray(time, dtype=np.float64),
        frame=frame.astype(np.int64),
        source=path,
        n_skipped=n_skipped,
        skipped_lines=skipped[:_MAX_SKIPPED_KEPT],
    )


def _check_rate(sample_rate_hz: float | None) -> float | None:
    if sample_rate_hz is None:
        return None
    try:
        rate = float(sample_rate_hz)
    except (TypeError, ValueError):
        raise ConfigError(f"sample_rate_hz: expected a number, got {sample_rate_hz!r}") from None
    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f"sample_rate_hz: expected a positive number, got {sample_rate_hz!r}")
    return rate


def _check_reader_args(
    units: str | None,
    output_list: Sequence[int],
    stations: Mapping[int, str] | Iterable[int] | None,
    on_error: str,
    sample_rate_hz: float | None,
) -> tuple[float, _Layout, float | None, dict[int, str] | None]:
    """The Liberty readers' arguments, checked: (scale, layout, rate, station names)."""
    scale = _check_units(units)
    layout = _layout(output_list)
    _check_on_error(on_error)
    rate = _check_rate(sample_rate_hz)
    return scale, layout, rate, _station_names(stations)


# --------------------------------------------------------------------------- ASCII parsing

_SP, _CR, _NL, _DOT, _MINUS, _PLUS = 32, 13, 10, 46, 45, 43


def _is_digit(c: np.ndarray) -> np.ndarray:
    return (c - np.uint8(48)) <= 9  # uint8 wraps around below '0'


def _is_alpha(c: np.ndarray) -> np.ndarray:
    return ((c | np.uint8(32)) - np.uint8(97)) < 26


def _parse_fixed_width(
    data: bytes, layout: _Layout, n_lines: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """Fast path for lines that all have one length and one column layout.

    That is what the device (and :func:`write_liberty_ascii`) writes: fixed-width,
    right-aligned numbers. The layout (where each field's separator and decimal point are)
    is taken from the first line and every column is checked on every line, so any
    deviation returns ``None`` and the general path takes over. Hand-written, since no
    library parses fixed-width decimal columns vectorised: after one transposition (so that
    each column is contiguous) each field's integer mantissa is accumulated column by
    column, exactly in int64, then divided once by a power of ten (correctly rounded).
    """
    width = data.find(b"\n") + 1
    if width <= 1 or n_lines * width != len(data):
        return None
    rows = np.frombuffer(data, dtype=np.uint8).reshape(n_lines, width)
    if not (rows[:, -1] == _NL).all():
        return None  # n_lines newlines, one at the end of each row: no others
    content = width - 1
    if content and data[content - 1] == _CR:
        if not (rows[:, content - 1] == _CR).all():
            return None
        content -= 1
    first = data[:content]
    tokens = [(m.start(), m.end()) for m in re.finditer(rb"\S+", first)]
    if len(tokens) != 1 + layout.n_values or tokens[0][0] > 2:
        return None
    tok0 = first[tokens[0][0] : tokens[0][1]]
    if _STATION_RE.match(tok0.decode("ascii", "replace")) is None:
        return None
    st_end = tokens[0][1]
    if tok0[-1:].isdigit() and first[st_end : st_end + 2] == b"  ":
        st_end += 1  # the flag column (a space in the first line, maybe a letter elsewhere)
    cols = np.ascontiguousarray(rows[:, :content].T)
    zero = np.uint8(48)

    # Station: spaces, 1-3 digits, then at most one flag letter or space.
    ok = np.ones(n_lines, dtype=bool)
    seen_digit = np.zeros(n_lines, dtype=bool)
    seen_end = np.zeros(n_lines, dtype=bool)
    station = np.zeros(n_lines, dtype=np.int64)
    for j in range(st_end):
        c = cols[j]
        dig, sp = _is_digit(c), c == _SP
        flag = (_is_alpha(c) | sp) & seen_digit & ~seen_end
        ok &= (sp & ~seen_digit) | (dig & ~seen_end) | flag
        seen_end |= flag
        seen_digit |= dig
        station = np.where(dig, station * 10 + (c - zero), station)
    ok &= seen_digit

    # Fields: a separator space, [spaces][sign]digits, then '.' and digits where the first
    # line has a point.
    values = np.empty((n_lines, layout.n_values), dtype=np.float64)
    start = st_end
    for f, (_, end) in enumerate(tokens[1:]):
        token = first[start:end]
        dot = token.find(b".")
        int_end = start + dot if dot >= 0 else end
        n_frac = end - int_end - 1 if dot >= 0 else 0
        if int_end - start < 2 or (int_end - start - 1) + n_frac > 15:
            return None  # no separator, or too many digits to be exact in float64
        mant = np.zeros(n_lines, dtype=np.int64)
        lead = np.ones(n_lines, dtype=bool)  # nothing but spaces so far
        neg = np.zeros(n_lines, dtype=bool)
        ok &= cols[start] == _SP
        for j in range(start + 1, int_end):
            c = cols[j]
            d = c - zero
            dig = d <= 9
            minus = c == _MINUS
            sign = minus | (c == _PLUS)
            ok &= (lead & ((c == _SP) | sign)) | dig
            neg |= minus
            lead &= c == _SP
            mant *= 10
            mant += np.where(dig, d, zero - zero)
        ok &= _is_digit(cols[int_end - 1])
        if dot >= 0:
            ok &= cols[int_end] == _DOT
            for j in range(int_end + 1, end):
                d = cols[j] - zero
                ok &= d <= 9
                mant *= 10
                mant += d
        v = mant / 10.0**n_frac
        values[:, f] = np.where(neg, -v, v)
        start = end
    if start != content or not ok.all():
        return None
    return station, values


def _parse_general(data: bytes, layout: _Layout) -> tuple[np.ndarray, np.ndarray] | None:
    """Vectorised path for variable-width ASCII: station tokens with numpy, numbers with
    ``np.loadtxt``'s C parser on a copy where the station tokens are blanked. Returns
    ``None`` on anything unusual (blank lines, non-ASCII, a bad line), for the slow path."""
    buf = np.frombuffer(data, dtype=np.uint8)
    if (buf >= 128).any():
        return None
    nl = np.flatnonzero(buf == _NL)
    n = nl.size
    starts = np.empty(n, dtype=np.int64)
    starts[0] = 0
    starts[1:] = nl[:-1] + 1
    window = 8
    padded = np.concatenate([buf, np.full(window, _SP, dtype=np.uint8)])
    win = padded[starts[:, None] + np.arange(window)]
    ws = (win == _SP) | (win == 9) | (win == _CR) | (win == _NL)
    # Per line: whitespace (not the end of the line), 1-3 digits, at most one flag letter,
    # then whitespace; a small state machine run over the window's columns.
    ok = np.ones(n, dtype=bool)
    seen_digit = np.zeros(n, dtype=bool)
    seen_flag = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    n_digits = np.zeros(n, dtype=np.int64)
    station = np.zeros(n, dtype=np.int64)
    tok_end = np.zeros(n, dtype=np.int64)
    for j in range(window):
        c, w = win[:, j], ws[:, j]
        dig, alpha = _is_digit(c), _is_alpha(c)
        lead = ~done & ~seen_digit
        in_digits = ~done & seen_digit & ~seen_flag
        after_flag = ~done & seen_flag
        ok &= ~lead | (w & (c != _NL)) | dig
        ok &= ~in_digits | dig | alpha | w
        ok &= ~after_flag | w
        counted = (lead | in_digits) & dig
        station = np.where(counted, station * 10 + (c - np.uint8(48)), station)
        n_digits += counted
        end_here = (in_digits | after_flag) & w
        tok_end[end_here] = j
        seen_flag |= in_digits & alpha
        seen_digit |= lead & dig
        done |= end_here
    ok &= done & (n_digits <= 3)
    if not ok.all():
        return None
    cleaned = bytearray(data)
    cb = np.frombuffer(cleaned, dtype=np.uint8)
    pos = (starts[:, None] + np.arange(window))[np.arange(window) < tok_end[:, None]]
    cb[pos] = _SP
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": the shape says so
            values = np.loadtxt(
                io.StringIO(cleaned.decode("ascii")), dtype=np.float64, comments=None, ndmin=2
            )
    except ValueError:
        return None
    if values.shape != (n, layout.n_values):
        return None
    return station, values


def _parse_slow(
    data: bytes,
    first_line: int,
    layout: _Layout,
    path: Path,
    stations: Mapping[int, str] | None,
    on_error: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """Line by line: the exact first problem (raise) or every bad line (skip).

    ``data`` is whole lines; ``first_line`` is the 1-based number of its first line.
    """
    k = layout.n_values
    st, vals, locs, skipped = [], [], [], []
    lines = data.split(b"\n")
    if lines[-1] == b"":
        lines.pop()
    for number, raw in enumerate(lines, start=first_line):
        line = raw[:-1] if raw.endswith(b"\r") else raw
        problem = None
        station = 0
        row = np.empty(k)
        try:
            text = line.decode("ascii")
        except UnicodeDecodeError as exc:
            problem = f"not ASCII text (byte 0x{line[exc.start]:02x} at column {exc.start + 1})"
        else:
            tokens = text.split()
            if not tokens:
                continue  # blank lines carry nothing
            m = _STATION_RE.match(tokens[0])
            if m is None:
                problem = (
                    "the first field is not a station number (expected 1-3 "
                    "digits, optionally followed by one flag letter, e.g. 1, 01, 1A)"
                )
            elif len(tokens) - 1 != k:
                problem = (
                    f"expected {k} numbers after the station ({layout.describe()}), "
                    f"got {len(tokens) - 1}"
                )
            else:
                for j, tok in enumerate(tokens[1:]):
                    try:
                        row[j] = float(tok)
                    except ValueError:
                        problem = (
                            f"field {j + 2} ({layout.names[j]}) is not a number "
                            "(expected a decimal number)"
                        )
                        break
                if problem is None:
                    station = int(m.group(1))
                    problem = _row_problem(layout, station, row, stations)
        if problem is not None:
            if on_error == "raise":
                raise DataFormatError(problem, path=path, line=number)
            skipped.append(number)
            continue
        st.append(station)
        vals.append(row)
        locs.append(number)
    return (
        np.asarray(st, dtype=np.int64),
        np.asarray(vals, dtype=np.float64).reshape(-1, k),
        np.asarray(locs, dtype=np.int64),
        skipped,
    )


#: Lines per chunk: each chunk is parsed vectorised, or line by line if it has a bad line.
CHUNK_LINES = 1 << 13


def _parse_ascii(
    data: bytes,
    layout: _Layout,
    path: Path,
    stations: Mapping[int, str] | None,
    on_error: str,
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Parse chunk by chunk (in order, so the first bad line is the one reported)."""
    nl = np.flatnonzero(np.frombuffer(data, dtype=np.uint8) == _NL)
    bounds = [0] + (nl[CHUNK_LINES - 1 :: CHUNK_LINES] + 1).tolist()
    if bounds[-1] != len(data):
        bounds.append(len(data))
    st_parts, val_parts, skipped = [], [], []
    for c, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        chunk = data[lo:hi]
        first_line = c * CHUNK_LINES + 1
        n_lines = (c + 1) * CHUNK_LINES if hi < len(data) else nl.size
        n_lines -= c * CHUNK_LINES
        parsed = _parse_fixed_width(chunk, layout, n_lines) or _parse_general(chunk, layout)
        if parsed is not None:
            station, values = parsed
            loc = np.arange(first_line, first_line + station.shape[0])
            station, values, loc, bad = _screen(
                path, layout, station, values, loc, stations, on_error, loc_is_offset=False
            )
        else:
            station, values, loc, bad = _parse_slow(
                chunk, first_line, layout, path, stations, on_error
            )
        st_parts.append(station)
        val_parts.append(values)
        skipped.extend(bad)
    return np.concatenate(st_parts), np.concatenate(val_parts), skipped


def read_liberty_ascii(
    path: str | Path,
    units: str,
    output_list: Sequence[int] = (2, 4, 1),
    stations: Mapping[int, str] | Iterable[int] | None = None,
    on_error: str = "raise",
    sample_rate_hz: float | None = None,
) -> TrackerRecording:
    """Read a Liberty ASCII recording.

    Parameters
    ----------
    path : path-like
        The file.
    units : {"in", "cm", "m"}
        Length unit of the positions in the file (``U0`` inches, ``U1`` cm); explicit,
        never guessed.
    output_list : sequence of int
        The device's output list (``O*,2,4,1`` -> ``(2, 4, 1)``): 2 position (3 values),
        4 Euler angles (3, degrees), 7 quaternion (4, w x y z; turned into Euler angles),
        8 timestamp (ms), 9 frame count, 0 space and 1 CR LF (no values).
    stations : mapping of int to str, or iterable of int, optional
        Expected stations (``{1: "thumb", 2: "index"}``): any other station is a bad line,
        and each of them must appear.
    on_error : {"raise", "skip"}
        On a bad line, raise :class:`DataFormatError` naming it, or skip and count it.
    sample_rate_hz : float, optional
        Needed when the output list has no timestamp: time = frame (or frame count) / rate.

    Returns
    -------
    recording : TrackerRecording
        Positions in metres (tracker frame), Euler angles in degrees. Frames are assembled
        by station (a new frame starts where the station number does not increase) or by
        the frame count when present.

    Raises
    ------
    DataFormatError
        Missing or empty file, malformed line, wrong number of fields, non-numeric field,
        NaN/inf, unknown or missing station (file:line and what was expected).
    ConfigError
        Bad ``units``, ``output_list``, ``on_error`` or ``sample_rate_hz``.
    """
    path = Path(path)
    scale, layout, rate, names = _check_reader_args(
        units, output_list, stations, on_error, sample_rate_hz
    )
    data = _read_bytes(path)
    if not data or data.isspace():
        raise DataFormatError(
            f"empty file: expected Liberty ASCII lines ({layout.describe()})", path=path
        )
    if not data.endswith(b"\n"):
        data += b"\n"
    station, values, skipped = _parse_ascii(data, layout, path, names, on_error)
    return _build_recording(
        path,
        layout,
        station,
        values,
        skipped,
        len(skipped),
        scale=scale,
        stations=names,
        sample_rate_hz=rate,
        loc_is_offset=False,
    )


# --------------------------------------------------------------------------- binary


def _binary_dtype(layout: _Layout) -> np.dtype:
    fields = list(BINARY_HEADER.descr)
    for kind in layout.kinds:
        k = len(_FIELD_NAMES[kind])
        fields.append((kind, _BINARY_TYPES[kind], (k,)))
    return np.dtype(fields)


def read_liberty_binary(
    path: str | Path,
    units: str,
    output_list: Sequence[int] = (2, 4),
    stations: Mapping[int, str] | Iterable[int] | None = None,
    on_error: str = "raise",
    sample_rate_hz: float | None = None,
) -> TrackerRecording:
    """Read a Liberty binary (``F1``) recording.

    Parameters are those of :func:`read_liberty_ascii` (items 0 and 1 of the output list
    carry no bytes in binary mode). Bad records are named by their byte offset; with
    ``on_error="skip"`` the reader skips to the next ``LY`` and counts the skip
    (``skipped_lines`` then holds byte offsets).

    Raises
    ------
    DataFormatError
        Bad magic, payload size that does not match the output list, truncated record,
        NaN/inf, unknown or missing station, empty file.
    """
    path = Path(path)
    scale, layout, rate, names = _check_reader_args(
        units, output_list, stations, on_error, sample_rate_hz
    )
    rec = _binary_dtype(layout)
    payload = rec.itemsize - BINARY_HEADER.itemsize
    data = _read_bytes(path)
    if not data:
        raise DataFormatError(
            f"empty file: expected Liberty binary records ({layout.describe()})", path=path
        )
    arr = None
    if len(data) % rec.itemsize == 0:
        arr = np.frombuffer(data, dtype=rec)
        if not ((arr["magic"] == b"LY").all() and (arr["size"] == payload).all()):
            arr = None
    if arr is not None:
        offsets = np.arange(arr.shape[0], dtype=np.int64) * rec.itemsize
        skipped: list[int] = []
    else:
        good, skipped = _walk_binary(data, rec.itemsize, payload, layout, path, on_error)
        offsets = np.asarray(good, dtype=np.int64)
        arr = np.frombuffer(b"".join(data[o : o + rec.itemsize] for o in good), dtype=rec)
    station = arr["station"].astype(np.int64)
    values = (
        np.column_stack([arr[kind].astype(np.float64) for kind in layout.kinds])
        if arr.shape[0]
        else np.zeros((0, layout.n_values))
    )
    station, values, _, bad = _screen(
        path, layout, station, values, offsets, names, on_error, loc_is_offset=True
    )
    skipped = sorted(skipped + bad)
    return _build_recording(
        path,
        layout,
        station,
        values,
        skipped,
        len(skipped),
        scale=scale,
        stations=names,
        sample_rate_hz=rate,
        loc_is_offset=True,
    )


def _walk_binary(
    data: bytes, size: int, payload: int, layout: _Layout, path: Path, on_error: str
) -> tuple[list[int], list[int]]:
    """Record by record: offsets of the good records, and of the skipped ones."""
    good, skipped = [], []
    offset, n = 0, len(data)
    while offset < n:
        problem = None
        if n - offset < BINARY_HEADER.itemsize:
            problem = (
                f"truncated record header: {n - offset} bytes left, expected "
                f"{BINARY_HEADER.itemsize}"
            )
        elif data[offset : offset + 2] != b"LY":
            problem = f"bad record start {data[offset : offset + 2]!r}: expected b'LY'"
        else:
            declared = int.from_bytes(data[offset + 6 : offset + 8], "little")
            if declared != payload:
                problem = (
                    f"record payload size {declared} bytes does not match the output "
                    f"list: expected {payload} ({layout.describe()})"
                )
            elif n - offset < size:
                problem = (
                    f"truncated record: {n - offset} bytes left, expected {size} "
                    f"(8-byte header + {payload} bytes)"
                )
        if problem is None:
            good.append(offset)
            offset += size
            continue
        if on_error == "raise":
            raise DataFormatError(problem, path=path, offset=offset)
        skipped.append(offset)
        nxt = data.find(b"LY", offset + 1)
        offset = n if nxt < 0 else nxt
    return good, skipped


# --------------------------------------------------------------------------- writers


def _recording_values(recording: TrackerRecording, units: str, layout: _Layout) -> list[np.ndarray]:
    """Per value item of ``layout``: its values (n, k) in file units."""
    scale = 1.0 / metres_per_unit(units)
    n = len(recording)
    out = []
    for kind in layout.kinds:
        if kind == "position":
            col = np.asarray(recording.position, dtype=np.float64) * scale
        elif kind == "euler":
            col = np.asarray(recording.euler_deg, dtype=np.float64)
        elif kind == "quaternion":
            col = quaternion_from_euler_deg(recording.euler_deg)
        elif kind == "timestamp":
            col = np.rint(np.asarray(recording.time, dtype=np.float64) * 1000.0)
        else:  # framecount
            col = np.asarray(recording.frame, dtype=np.float64)
        out.append(col.reshape(n, len(_FIELD_NAMES[kind])))
    return out


def write_liberty_ascii(
    path: str | Path,
    recording: TrackerRecording,
    units: str = "cm",
    output_list: Sequence[int] = (2, 4, 1),
) -> Path:
    """Write a recording as the Liberty writes it in ASCII mode.

    One line per sample (station per frame): the station as two digits, a flag character
    (a space: no error), then the values of ``output_list`` in fixed width (positions
    ``%9.4f``, angles ``%9.3f``, quaternions ``%9.6f``, each after one space), and CR LF.

    Parameters
    ----------
    path : path-like
        File to write (atomically).
    recording : TrackerRecording
        Samples in metres and degrees; written in their order.
    units : {"in", "cm", "m"}
        Length unit of the positions in the file (the device writes ``in`` or ``cm``).
    output_list : sequence of int
        Liberty output list; default ``(2, 4, 1)`` = position, Euler angles, CR LF.

    Returns
    -------
    path : Path
    """
    layout = _layout(output_list)
    columns = _recording_values(recording, units, layout)
    if len(recording) == 0:
        return atomic_write_bytes(path, b"")
    fmt = "%02d " + "".join(
        _ASCII_FORMAT[kind] * c.shape[1] for kind, c in zip(layout.kinds, columns, strict=True)
    )
    table = np.column_stack([np.asarray(recording.station, dtype=np.float64)] + columns)
    buf = io.StringIO()
    np.savetxt(buf, table, fmt=fmt, delimiter="", newline="\r\n")
    return atomic_write_bytes(path, buf.getvalue().encode("ascii"))


def write_liberty_binary(
    path: str | Path,
    recording: TrackerRecording,
    units: str = "cm",
    output_list: Sequence[int] = (2, 4),
) -> Path:
    """Write a recording as Liberty binary (``F1``) records.

    Parameters
    ----------
    path : path-like
        File to write (atomically).
    recording : TrackerRecording
        Samples in metres and degrees.
    units : {"in", "cm", "m"}
        Length unit of the positions in the file.
    output_list : sequence of int
        Liberty output list (items 0 and 1 carry no bytes in binary mode).

    Returns
    -------
    path : Path
    """
    layout = _layout(output_list)
    columns = _recording_values(recording, units, layout)
    rec = _binary_dtype(layout)
    out = np.zeros(len(recording), dtype=rec)
    out["magic"] = b"LY"
    out["station"] = np.asarray(recording.station).astype(np.uint8)
    out["command"] = ord("P")
    out["size"] = rec.itemsize - BINARY_HEADER.itemsize
    for kind, col in zip(layout.kinds, columns, strict=True):
        out[kind] = col
    return atomic_write_bytes(path, out.tobytes())
