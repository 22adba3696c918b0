"""Polhemus Liberty tracker files, ASCII and binary (``F1``), read and write.

ASCII, default output list ``O*,2,4,1``: per station per frame one line
``<station><flag> x y z azimuth elevation roll`` terminated by CR LF, positions in
inches (``U0``, the device default) or centimetres (``U1``), Euler angles in degrees.

Binary (``F1``): per station per frame one record, an 8-byte header
``b"LY"``, uint8 station, uint8 initiating command (``P``), uint8 error, uint8 reserved,
uint16 little-endian payload size in bytes, then float32 little-endian values in
output-list order.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pointshape.errors import ConfigError
from pointshape.io.outdir import atomic_write_bytes
from pointshape.io.recording import TrackerRecording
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

#: Record header of a binary record: magic, station, command, error, reserved, payload size.
BINARY_HEADER = np.dtype(
    [("magic", "S2"), ("station", "u1"), ("command", "u1"), ("error", "u1"),
     ("reserved", "u1"), ("size", "<u2")]
)

# Fixed-width ASCII formats of the values (what the device writes is fixed width too).
_ASCII_FORMAT = {
    "position": " %9.4f",   # 0.0001 in / cm resolution, well below the 0.8 mm error floor
    "euler": " %9.3f",      # 0.001 deg
    "quaternion": " %9.6f",
    "timestamp": " %10d",   # milliseconds
    "framecount": " %8d",
}


def _check_output_list(output_list: Sequence[int]) -> tuple[int, ...]:
    items = tuple(int(i) for i in output_list)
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
    return items


def _recording_values(recording: TrackerRecording, units: str,
                      items: Sequence[int]) -> tuple[list[str], list[np.ndarray]]:
    """Per output item: its name and its values (n, k) in device units."""
    scale = 1.0 / metres_per_unit(units)
    names, columns = [], []
    for item in items:
        name, k = OUTPUT_ITEMS[item]
        if k == 0:
            continue
        if name == "position":
            col = np.asarray(recording.position, dtype=np.float64) * scale
        elif name == "euler":
            col = np.asarray(recording.euler_deg, dtype=np.float64)
        elif name == "quaternion":
            col = quaternion_from_euler_deg(recording.euler_deg)
        elif name == "timestamp":
            col = np.rint(np.asarray(recording.time, dtype=np.float64) * 1000.0)[:, None]
        else:  # framecount
            col = np.asarray(recording.frame, dtype=np.float64)[:, None]
        names.append(name)
        columns.append(col.reshape(len(recording), k))
    return names, columns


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
    q = Rotation.from_euler("ZYX", e, degrees=True).as_quat(scalar_first=True)
    q[q[:, 0] < 0] *= -1.0
    return q


def write_liberty_ascii(path: str | Path, recording: TrackerRecording, units: str = "cm",
                        output_list: Sequence[int] = (2, 4, 1)) -> Path:
    """Write a recording as the Liberty writes it in ASCII mode.

    One line per sample (station per frame): the station as two digits, a flag character
    (a space: no error), then the values of ``output_list`` in fixed width, and CR LF.

    Parameters
    ----------
    path : path-like
        File to write (atomically).
    recording : TrackerRecording
        Samples in metres and degrees; written in their order.
    units : {"in", "cm", "m", "mm"}
        Length unit of the positions in the file (the device writes ``in`` or ``cm``).
    output_list : sequence of int
        Liberty output list; default ``(2, 4, 1)`` = position, Euler angles, CR LF.

    Returns
    -------
    path : Path
    """
    items = _check_output_list(output_list)
    names, columns = _recording_values(recording, units, items)
    stations = np.asarray(recording.station).astype(np.int64)
    fmt = "%02d " + "".join(
        _ASCII_FORMAT[n] * c.shape[1] for n, c in zip(names, columns, strict=True)
    )
    if len(recording) == 0:
        return atomic_write_bytes(path, b"")
    table = np.column_stack([stations.astype(np.float64)] + columns)
    # np.savetxt formats row by row in C-level %-formatting; fast enough for writing.
    import io

    buf = io.StringIO()
    np.savetxt(buf, table, fmt=fmt, delimiter="", newline="\r\n")
    return atomic_write_bytes(path, buf.getvalue().encode("ascii"))


def write_liberty_binary(path: str | Path, recording: TrackerRecording, units: str = "cm",
                         output_list: Sequence[int] = (2, 4)) -> Path:
    """Write a recording as Liberty binary (``F1``) records.

    Parameters
    ----------
    path : path-like
        File to write (atomically).
    recording : TrackerRecording
        Samples in metres and degrees.
    units : {"in", "cm", "m", "mm"}
        Length unit of the positions in the file.
    output_list : sequence of int
        Liberty output list (items 0 and 1 carry no bytes in binary mode).

    Returns
    -------
    path : Path
    """
    items = _check_output_list(output_list)
    names, columns = _recording_values(recording, units, items)
    n = len(recording)
    values = np.column_stack(columns) if n else np.zeros((0, sum(c.shape[1] for c in columns)))
    k = values.shape[1]
    rec = np.dtype(BINARY_HEADER.descr + [("values", "<f4", (k,))])
    out = np.zeros(n, dtype=rec)
    out["magic"] = b"LY"
    out["station"] = np.asarray(recording.station).astype(np.uint8)
    out["command"] = ord("P")
    out["size"] = 4 * k
    out["values"] = values
    return atomic_write_bytes(path, out.tobytes())
