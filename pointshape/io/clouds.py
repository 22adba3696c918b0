"""Point-cloud files: PLY and PCD through Open3D, XYZ and CSV text through numpy.

Dispatched by suffix from one table. Open3D's readers return an empty cloud for
a missing or unreadable file without raising; this module checks first and
raises :class:`~pointshape.errors.DataFormatError` instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pointshape.cloud import to_cloud
from pointshape.errors import DataFormatError

READ_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".txt", ".csv", ".pts")
WRITE_SUFFIXES = (".ply", ".pcd", ".xyz")


def _read_open3d(path: Path):
    import open3d as o3d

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


def _read_text(path: Path):
    text = path.read_text(encoding="utf-8", errors="replace")
    delim = "," if path.suffix == ".csv" else None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = s.split(delim)
        try:
            values = [float(f) for f in fields[:3]]
        except ValueError:
            if not rows:  # a header line
                continue
            raise DataFormatError(
                f"expected three numbers x y z, got {s[:60]!r}", path=path, line=lineno
            ) from None
        if len(values) < 3:
            raise DataFormatError(
                f"expected at least 3 columns x y z, got {len(fields)}", path=path, line=lineno
            )
        if not all(np.isfinite(values)):
            raise DataFormatError(f"non-finite coordinate in {s[:60]!r}", path=path, line=lineno)
        rows.append(values)
    if not rows:
        raise DataFormatError("no points found", path=path)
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
        return _read_open3d(path)
    if suffix in (".xyz", ".txt", ".csv"):
        return _read_text(path)
    raise DataFormatError(
        f"unknown point-cloud suffix {suffix!r}: expected one of {', '.join(READ_SUFFIXES)}",
        path=path,
    )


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
