"""Files of occupancy maps: ``.npz`` (the run-folder contract), occupied-centre PLY, OctoMap."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from pointshape.errors import DataFormatError, InputError
from pointshape.fusion._grid import GridSpec, OccupancyMap, OccupancyParams

__all__ = [
    "read_occupancy_npz",
    "write_map_mesh",
    "write_occupancy_bt",
    "write_occupancy_npz",
    "write_occupied_ply",
]


def write_map_mesh(path: str | Path, vertices, triangles, color) -> Path:
    """A map's mesh as PLY or OBJ (``primitives.meshes.write_mesh``); an empty mesh (a map
    with no surface) as a valid file with no vertices, which Open3D cannot write."""
    from pointshape.io.outdir import atomic_write_text
    from pointshape.primitives.meshes import write_mesh

    path = Path(path)
    if len(triangles):
        return write_mesh(path, vertices, triangles, color)
    if path.suffix.lower() == ".ply":
        text = (
            "ply\nformat ascii 1.0\ncomment empty: the map has no surface\n"
            "element vertex 0\nproperty double x\nproperty double y\nproperty double z\n"
            "element face 0\nproperty list uchar int vertex_indices\nend_header\n"
        )
    else:
        text = "# empty: the map has no surface\n"
    return atomic_write_text(path, text)


def write_occupancy_npz(path: str | Path, m: OccupancyMap) -> Path:
    """``origin`` (3,), ``voxel_size`` (scalar), ``ijk`` (n, 3) int32, ``log_odds`` (n,)
    float32 of every observed voxel (centre = origin + (ijk + 0.5) * voxel_size), plus
    ``shape`` (3,) and the update rule (``prob_hit``, ``prob_miss``, ``clamp_min``,
    ``clamp_max``, ``occupied``); written atomically."""
    from pointshape.io.outdir import atomic_write_bytes

    ijk, L = m.sparse()
    p = m.params
    arrays = {
        "origin": np.asarray(m.spec.origin, dtype=np.float64),
        "voxel_size": np.float64(m.spec.voxel_size),
        "shape": np.asarray(m.spec.shape, dtype=np.int64),
        "ijk": ijk,
        "log_odds": L,
        "prob_hit": np.float64(p.prob_hit),
        "prob_miss": np.float64(p.prob_miss),
        "clamp_min": np.float64(p.clamp_min),
        "clamp_max": np.float64(p.clamp_max),
        "occupied": np.float64(p.occupied),
    }
    # np.savez_compressed at zlib level 1 (numpy's is fixed at 6: 3x slower, 10 % smaller)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for key, arr in arrays.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(arr), allow_pickle=False)
    return atomic_write_bytes(path, buf.getvalue())


def read_occupancy_npz(path: str | Path) -> OccupancyMap:
    """Read a map written by :func:`write_occupancy_npz`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise DataFormatError("occupancy file not found", path=path) from None
    except (OSError, ValueError) as exc:
        raise DataFormatError(f"not an occupancy .npz ({exc})", path=path) from None
    missing = [k for k in ("origin", "voxel_size", "ijk", "log_odds") if k not in data]
    if missing:
        raise DataFormatError(f"occupancy .npz lacks {', '.join(missing)}", path=path)
    ijk = data["ijk"].astype(np.int64)
    if "shape" in data:
        shape = tuple(int(s) for s in data["shape"])
    else:
        shape = tuple(int(s) for s in (ijk.max(axis=0) + 1)) if len(ijk) else (1, 1, 1)
    rule = {
        k: float(data[k])
        for k in ("prob_hit", "prob_miss", "clamp_min", "clamp_max", "occupied")
        if k in data
    }
    try:
        spec = GridSpec(tuple(float(x) for x in data["origin"]), float(data["voxel_size"]), shape)
        return OccupancyMap.from_sparse(spec, ijk, data["log_odds"], OccupancyParams(**rule))
    except InputError as exc:
        raise DataFormatError(str(exc), path=path) from None


def write_occupied_ply(path: str | Path, m: OccupancyMap) -> Path:
    """Occupied voxel centres as a PLY point cloud with a ``probability`` attribute."""
    from pointshape.cloud import to_cloud
    from pointshape.io.clouds import write_cloud

    ijk = np.argwhere(m.occupied)
    pts = m.spec.centres(ijk)
    prob = m.probability[m.occupied].astype(np.float32).reshape(-1, 1)
    return write_cloud(path, to_cloud(pts, probability=prob))


def write_occupancy_bt(path: str | Path, m: OccupancyMap) -> Path:
    """The map in OctoMap's binary ``.bt`` format (octomap-python), at the map's voxel size.

    ``.bt`` holds the maximum-likelihood map: each observed voxel occupied or free.
    """
    import os
    import tempfile

    try:
        import octomap
    except ImportError as exc:  # pragma: no cover - a dependency
        raise InputError(
            f"writing .bt needs octomap-python (pip install octomap-python): {exc}"
        ) from None
    path = Path(path)
    tree = octomap.OcTree(float(m.spec.voxel_size))
    occ = m.occupied
    free = m.observed & ~occ
    for mask, value in ((free, False), (occ, True)):
        if mask.any():
            tree.updateNodes(m.spec.centres(np.argwhere(mask)), value, True)
    tree.updateInnerOccupancy()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".bt", dir=path.parent)
    os.close(fd)
    try:
        if not tree.writeBinary(tmp.encode()):
            raise DataFormatError("octomap could not write the map", path=path)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path
