"""Point-cloud files: PLY and PCD through Open3D, XYZ and CSV text through numpy.

Dispatched by suffix from one table. Open3D's readers return an empty cloud for
a missing or unreadable file without raising; this module checks first and
raises :class:`~pointshape.errors.DataFormatError` instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pointshape import limits
from pointshape.cloud import to_cloud
from pointshape.errors import DataFormatError, InputError
from pointshape.io._native import native_output_captured

READ_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".txt", ".csv", ".pts")
WRITE_SUFFIXES = (".ply", ".pcd", ".xyz")


_PLY_SIZES = {
    "char": 1,
    "uchar": 1,
    "int8": 1,
    "uint8": 1,
    "short": 2,
    "ushort": 2,
    "int16": 2,
    "uint16": 2,
    "int": 4,
    "uint": 4,
    "int32": 4,
    "uint32": 4,
    "float": 4,
    "float32": 4,
    "double": 8,
    "float64": 8,
}


_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS")
_PCD_TYPES = {"F": (4, 8), "I": (1, 2, 4, 8), "U": (1, 2, 4, 8)}


def _pcd_int(header: dict[str, str], key: str, path: Path, low: int = 1) -> int:
    try:
        value = int(header[key])
    except KeyError:
        raise DataFormatError(f"PCD header lacks {key}", path=path) from None
    except ValueError:
        raise DataFormatError(
            f"PCD header {key} is not a whole number (expected an integer >= {low})", path=path
        ) from None
    if value < low:
        raise DataFormatError(f"PCD header {key} is {value}, expected >= {low}", path=path)
    return value


def _check_pcd_header(data: bytes, path: Path) -> tuple[int, int]:
    """Check a PCD header against the PCD 0.7 spec and its data; return (declared, held) rows.

    Open3D trusts the header: a wrong ``POINTS`` in a ``binary_compressed`` file made it
    write past its buffer (a segfault) or scramble the columns, and bad ``SIZE`` / ``TYPE``
    / ``COUNT`` fields gave a RuntimeError or an empty cloud. Written by hand because no
    library validates a PCD header without reading the whole file.
    """
    header: dict[str, str] = {}
    pos = 0
    kind = None
    while pos < len(data) and kind is None:
        nl = data.find(b"\n", pos)
        nl = len(data) if nl < 0 else nl
        line = data[pos:nl].decode("ascii", "replace").strip()
        pos = nl + 1
        if not line or line.startswith("#"):
            continue
        key, _, rest = line.partition(" ")
        if key == "DATA":
            kind = rest.strip()
        elif key in _PCD_KEYS:
            header[key] = rest.strip()
        else:
            raise DataFormatError(
                f"PCD header: a line before DATA starts with none of {', '.join(_PCD_KEYS)}",
                path=path,
            )
    if kind is None:
        raise DataFormatError("PCD header has no DATA line", path=path)
    if kind not in ("ascii", "binary", "binary_compressed"):
        raise DataFormatError(
            f"PCD DATA {kind[:30]!r}, expected ascii, binary or binary_compressed", path=path
        )
    fields = header.get("FIELDS", "").split()
    if not fields:
        raise DataFormatError("PCD header lacks FIELDS", path=path)
    columns = {}
    for key in ("SIZE", "TYPE", "COUNT"):
        tokens = header.get(key, "").split() if key != "COUNT" or "COUNT" in header else None
        if tokens is None:
            tokens = ["1"] * len(fields)
        if len(tokens) != len(fields):
            raise DataFormatError(
                f"PCD header {key} has {len(tokens)} entries for {len(fields)} FIELDS", path=path
            )
        columns[key] = tokens
    row = 0
    for i, (size, typ, count) in enumerate(
        zip(columns["SIZE"], columns["TYPE"], columns["COUNT"], strict=True)
    ):
        if typ not in _PCD_TYPES:
            raise DataFormatError(
                f"PCD header TYPE of field {i + 1} is not F, I or U",
                path=path,
            )
        if size not in {str(s) for s in _PCD_TYPES[typ]}:
            raise DataFormatError(
                f"PCD header SIZE of field {i + 1} (TYPE {typ}) is not "
                f"one of {', '.join(map(str, _PCD_TYPES[typ]))}",
                path=path,
            )
        if not count.isdigit() or int(count) < 1 or int(count) > 100_000:
            raise DataFormatError(
                f"PCD header COUNT of field {i + 1} is not a whole number from 1 to 100000",
                path=path,
            )
        row += int(size) * int(count)
    width = _pcd_int(header, "WIDTH", path)
    height = _pcd_int(header, "HEIGHT", path)
    n = _pcd_int(header, "POINTS", path) if "POINTS" in header else width * height
    if n != width * height:
        raise DataFormatError(
            f"PCD header POINTS {n} differs from WIDTH x HEIGHT = {width} x {height}", path=path
        )
    limits.check("cloud_points", n, "the PCD header", path=path)
    body = data[pos:]
    if kind == "ascii":
        return n, sum(1 for ln in body.splitlines() if ln.strip())
    if kind == "binary":
        return n, len(body) // row
    if len(body) < 8:
        raise DataFormatError("PCD binary_compressed data lacks its 8-byte size header", path=path)
    packed, unpacked = (int(v) for v in np.frombuffer(body[:8], dtype="<u4"))
    if unpacked != n * row:
        raise DataFormatError(
            f"PCD binary_compressed: the uncompressed size is {unpacked} bytes, the header "
            f"declares {n} points x {row} bytes = {n * row}",
            path=path,
        )
    if packed == 0 or packed > len(body) - 8:
        raise DataFormatError(
            f"PCD binary_compressed: the compressed size is {packed} bytes, the file holds "
            f"{len(body) - 8} (truncated or corrupt)",
            path=path,
        )
    return n, n


def _check_complete(path: Path) -> None:
    """Raise if a PLY or PCD file holds fewer points than its header declares.

    Open3D reads a truncated file without raising and fills the missing points with
    uninitialised memory, so the header is checked against the data here first.
    """
    data = path.read_bytes()
    suffix = path.suffix.lower()
    if suffix == ".pcd":
        n, have = _check_pcd_header(data, path)
    elif suffix == ".ply":
        end = data.find(b"end_header")
        if not data.startswith(b"ply") or end < 0:
            return
        stop = data.find(b"\n", end)
        stop = len(data) if stop < 0 else stop + 1
        fmt, elements = "", []  # (name, count, row bytes or None when a list property)
        for ln in data[:stop].decode("ascii", "replace").splitlines():
            t = ln.split()
            if t[:1] == ["format"] and len(t) > 1:
                fmt = t[1]
            elif t[:1] == ["element"] and len(t) == 3 and t[2].isdigit():
                elements.append([t[1], int(t[2]), 0])
            elif t[:1] == ["property"] and elements and elements[-1][2] is not None:
                size = _PLY_SIZES.get(t[1]) if len(t) == 3 else None
                elements[-1][2] = None if size is None else elements[-1][2] + size
        if not elements or elements[0][0] != "vertex":
            return
        n, body = elements[0][1], data[stop:]
        limits.check("cloud_points", n, "the PLY header", path=path)
        if fmt == "ascii":
            have = sum(1 for ln in body.splitlines() if ln.strip())
            n = sum(e[1] for e in elements)
        elif fmt.startswith("binary") and elements[0][2]:
            have = len(body) // elements[0][2]
        else:
            return
    else:
        return
    if have < n:
        raise DataFormatError(
            f"truncated: the header declares {n} points (rows), the file holds {have}", path=path
        )


def _read_open3d(path: Path):
    import open3d as o3d

    _check_complete(path)
    try:
        with native_output_captured():  # Open3D's coloured warnings: our one error says it
            pcd = o3d.t.io.read_point_cloud(str(path))
    except RuntimeError as exc:  # Open3D raises on some malformed headers the checks let by
        reason = str(exc).splitlines()[0][:120] if str(exc) else "no reason given"
        raise DataFormatError(f"Open3D cannot read the file ({reason})", path=path) from None
    if "positions" not in pcd.point or pcd.point.positions.shape[0] == 0:
        raise DataFormatError("no points could be read (empty or not a point cloud)", path=path)
    pts = pcd.point.positions.numpy().astype(np.float64)
    attrs = {k: pcd.point[k].numpy() for k in pcd.point if k != "positions"}
    finite = np.isfinite(pts).all(axis=1)
    if not finite.all():
        # Organised PCD files (stereo, Kinect) mark missing pixels with NaN: drop those rows.
        pts = pts[finite]
        attrs = {k: v[finite] for k, v in attrs.items() if v.shape[0] == finite.shape[0]}
        if pts.shape[0] == 0:
            raise DataFormatError("every point is NaN", path=path)
    return to_cloud(pts, **attrs)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _looks_like_tracker_recording(fields: list[list[str]]) -> bool:
    """Seven columns whose first holds a few small station numbers: a Liberty recording."""
    if not fields or any(len(f) != 7 for f in fields):
        return False
    first = {f[0] for f in fields}
    stations = len(first) <= 8 and all(t.isdigit() for t in first)
    return stations and (len(first) > 1 or any(t.startswith("0") for t in first))


def _read_text(path: Path):
    text = path.read_text(encoding="utf-8", errors="replace")
    limits.check("cloud_points", text.count("\n"), "the point file", path=path)
    delim = "," if path.suffix == ".csv" else None
    rows = []
    seen_first = False
    sample: list[list[str]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = s.split(delim)
        if len(sample) < 50:
            sample.append(fields)
        is_header = not seen_first and not any(_is_number(f) for f in fields[:3])
        seen_first = True
        if is_header:  # only the first line may be a header (x y z / x,y,z), and no numbers in it
            continue
        if len(fields) < 3:
            raise DataFormatError(
                f"expected at least 3 columns x y z, got {len(fields)}", path=path, line=lineno
            )
        try:
            values = [float(f) for f in fields[:3]]
        except ValueError:
            raise DataFormatError(
                "expected three numbers x y z in the first columns", path=path, line=lineno
            ) from None
        if not all(np.isfinite(values)):
            raise DataFormatError(
                "non-finite coordinate (expected finite numbers x y z)", path=path, line=lineno
            )
        rows.append(values)
    if not rows:
        raise DataFormatError("no points found", path=path)
    if _looks_like_tracker_recording(sample):
        raise DataFormatError(
            "this looks like a tracker recording (7 columns, the first a station number), not "
            "a point cloud: read it with pipelines/tactile_shape.yaml or pointshape.read_tracker",
            path=path,
        )
    return to_cloud(np.asarray(rows))


def read_cloud(path: str | Path):
    """Read a point-cloud file into an ``open3d.t.geometry.PointCloud`` (units as stored).

    Raises
    ------
    DataFormatError
        Missing file, unknown suffix, no points, malformed text line.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFormatError("file not found", path=path)
    suffix = path.suffix.lower()
    if suffix in (".ply", ".pcd", ".xyzn", ".pts"):
        reader = _read_open3d
    elif suffix in (".xyz", ".txt", ".csv"):
        reader = _read_text
    else:
        raise DataFormatError(
            f"unknown point-cloud suffix {suffix!r}: expected one of {', '.join(READ_SUFFIXES)}",
            path=path,
        )
    try:
        return reader(path)
    except InputError as exc:  # e.g. absurd coordinates: name the file
        raise DataFormatError(str(exc), path=path) from None


_PCD_NATIVE = ("positions", "normals", "colors")


def _pcd_compatible(pcd):
    """PCD holds only (n, 1) custom fields: split (n, k) attributes into ``name_0 .. name_k-1``."""
    out = pcd.clone()
    for key in list(out.point):
        if key in _PCD_NATIVE:
            continue
        values = out.point[key].numpy()
        if values.ndim == 2 and values.shape[1] > 1:
            del out.point[key]
            for i in range(values.shape[1]):
                out.point[f"{key}_{i}"] = values[:, i : i + 1].copy()
    return out


def write_cloud(path: str | Path, pcd) -> Path:
    """Write a tensor point cloud to PLY (binary), PCD (binary) or XYZ by suffix."""
    import open3d as o3d

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in WRITE_SUFFIXES:
        raise DataFormatError(
            f"cannot write suffix {suffix!r}: expected one of {', '.join(WRITE_SUFFIXES)}",
            path=path,
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{suffix}")
    if suffix == ".xyz":
        np.savetxt(tmp, pcd.point.positions.numpy(), fmt="%.6f")
    elif suffix == ".pcd":
        if not o3d.t.io.write_point_cloud(str(tmp), _pcd_compatible(pcd), write_ascii=False):
            raise DataFormatError("Open3D could not write the cloud", path=path)
    else:
        ok = o3d.t.io.write_point_cloud(str(tmp), pcd, write_ascii=False)
        if not ok:
            raise DataFormatError("Open3D could not write the cloud", path=path)
    tmp.replace(path)
    return path
