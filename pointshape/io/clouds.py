"""Point-cloud files: PLY and PCD through Open3D, XYZ and CSV text through numpy.

Dispatched by suffix from one table. Open3D's readers return an empty cloud for
a missing or unreadable file without raising; this module checks first and
raises :class:`~pointshape.errors.DataFormatError` instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pointshape.cloud import to_cloud
from pointshape.errors import DataFormatError, InputError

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


def _check_complete(path: Path) -> None:
    """Raise if a PLY or PCD file holds fewer points than its header declares.

    Open3D reads a truncated file without raising and fills the missing points with
    uninitialised memory, so the header is checked against the data here first.
    """
    data = path.read_bytes()
    suffix = path.suffix.lower()
    if suffix == ".pcd":
        end = data.find(b"\nDATA ")
        if end < 0:
            return  # no header: Open3D's own error (no points) follows
        stop = data.find(b"\n", end + 1)
        stop = len(data) if stop < 0 else stop + 1
        header = dict(
            ln.split(None, 1)
            for ln in data[:stop].decode("ascii", "replace").splitlines()
            if ln.strip() and not ln.startswith("#") and len(ln.split(None, 1)) == 2
        )
        try:
            n = int(header["POINTS"])
            sizes = [
                int(a) * int(b)
                for a, b in zip(
                    header["SIZE"].split(),
                    header.get("COUNT", "").split() or ["1"] * len(header["SIZE"].split()),
                    strict=True,
                )
            ]
        except (KeyError, ValueError):
            return
        kind, body = header["DATA"].strip(), data[stop:]
        if kind == "ascii":
            have = sum(1 for ln in body.splitlines() if ln.strip())
        elif kind == "binary":
            have = len(body) // max(sum(sizes), 1)
        else:
            return  # binary_compressed carries its own sizes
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
    pcd = o3d.t.io.read_point_cloud(str(path))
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
                f"expected three numbers x y z, got {s[:60]!r}", path=path, line=lineno
            ) from None
        if not all(np.isfinite(values)):
            raise DataFormatError(f"non-finite coordinate in {s[:60]!r}", path=path, line=lineno)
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
