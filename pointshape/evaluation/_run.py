"""Score the maps of a fusion run folder (the file names of DESIGN.md's contract)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.errors import DataFormatError, PointshapeError
from pointshape.evaluation._scores import score_mesh, score_occupancy
from pointshape.evaluation._truth import TrueShape

#: The maps a fusion run writes, in report order.
MAP_NAMES = ("tactile", "stereo", "fused")


def _ply_counts(path: Path) -> dict[str, int]:
    """Element counts a PLY header declares (``vertex``, ``face``)."""
    data = path.read_bytes()[:65536]
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise DataFormatError("not a PLY file (no 'ply' ... 'end_header' header)", path=path)
    counts = {}
    for ln in data[:end].decode("ascii", "replace").splitlines():
        t = ln.split()
        if t[:1] == ["element"] and len(t) == 3 and t[2].isdigit():
            counts[t[1]] = int(t[2])
    return counts


def read_mesh_file(path: str | Path):
    """Read a triangle mesh (PLY or OBJ) as ``open3d.geometry.TriangleMesh``.

    A PLY whose header declares no vertex is an empty mesh (an empty map). Open3D reads
    a broken file as an empty mesh without raising, so the counts are checked here.

    Raises
    ------
    DataFormatError
        Missing, unreadable, truncated file, non-finite vertices, triangle indices out of
        range, or vertices without triangles.
    """
    import open3d as o3d

    path = Path(path)
    if not path.is_file():
        raise DataFormatError("mesh file not found", path=path)
    declared = _ply_counts(path) if path.suffix.lower() == ".ply" else None
    if declared is not None and declared.get("vertex", 0) == 0:
        return o3d.geometry.TriangleMesh()
    mesh = o3d.io.read_triangle_mesh(str(path))
    v, t = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    if len(v) == 0:
        raise DataFormatError("no vertices could be read (empty or not a mesh)", path=path)
    if declared is not None:
        if len(v) != declared.get("vertex") or len(t) < declared.get("face", 0):
            raise DataFormatError(
                f"truncated or unreadable: the header declares {declared.get('vertex')} "
                f"vertices and {declared.get('face', 0)} faces, Open3D read {len(v)} and {len(t)}",
                path=path,
            )
    if not np.isfinite(v).all():
        raise DataFormatError("NaN or inf vertex coordinates", path=path)
    if len(t) == 0:
        raise DataFormatError(f"{len(v)} vertices but no triangle: not a surface", path=path)
    if t.min() < 0 or t.max() >= len(v):
        raise DataFormatError("triangle indices out of range", path=path)
    if np.abs(v).max() > 100.0:
        raise DataFormatError(
            f"coordinates up to {np.abs(v).max():.3g}: expected metres (world frame)", path=path
        )
    return mesh


def read_occupancy(path: str | Path) -> dict[str, np.ndarray]:
    """Read an occupancy ``.npz`` (``origin`` (3,), ``voxel_size`` scalar, ``ijk`` (N, 3)
    integers, ``log_odds`` (N,) floats) and add ``centres`` = origin + (ijk + 0.5) size.

    Raises
    ------
    DataFormatError
        Missing file, not an npz, a missing key, a wrong shape or a non-finite value.
    """
    import zipfile

    path = Path(path)
    if not path.is_file():
        raise DataFormatError("occupancy file not found", path=path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise DataFormatError(f"not a readable .npz file ({exc})", path=path) from None
    missing = [k for k in ("origin", "voxel_size", "ijk", "log_odds") if k not in data]
    if missing:
        raise DataFormatError(
            f"missing key(s) {', '.join(missing)} (expected origin, voxel_size, ijk, log_odds; "
            f"found {', '.join(sorted(data)) or 'none'})",
            path=path,
        )
    origin, size = data["origin"], data["voxel_size"]
    ijk, lo = data["ijk"], data["log_odds"]
    problems = []
    if origin.shape != (3,) or not np.issubdtype(origin.dtype, np.number):
        problems.append(f"origin: expected 3 numbers, got shape {origin.shape}")
    if size.size != 1 or not np.issubdtype(size.dtype, np.number):
        problems.append(f"voxel_size: expected one number, got shape {size.shape}")
    elif not (np.isfinite(size).all() and float(size.ravel()[0]) > 0):
        problems.append(f"voxel_size: expected a positive size in metres, got {size.ravel()[0]}")
    if ijk.ndim != 2 or ijk.shape[1:] != (3,) or not np.issubdtype(ijk.dtype, np.integer):
        problems.append(f"ijk: expected integers of shape (N, 3), got {ijk.dtype} {ijk.shape}")
    if lo.ndim != 1 or not np.issubdtype(lo.dtype, np.floating):
        problems.append(f"log_odds: expected floats of shape (N,), got {lo.dtype} {lo.shape}")
    if not problems and lo.shape[0] != ijk.shape[0]:
        problems.append(f"ijk has {ijk.shape[0]} rows but log_odds {lo.shape[0]}")
    if not problems and not (np.isfinite(origin).all() and np.isfinite(lo).all()):
        problems.append("NaN or inf in origin or log_odds")
    if problems:
        raise DataFormatError("; ".join(problems), path=path)
    s = float(size.ravel()[0])
    centres = origin.astype(np.float64) + (ijk.astype(np.float64) + 0.5) * s
    return {"origin": origin, "voxel_size": s, "ijk": ijk, "log_odds": lo, "centres": centres}


def evaluate_run(
    run_dir: str | Path,
    truth: TrueShape,
    *,
    seed: int = 0,
    names: Sequence[str] = MAP_NAMES,
) -> dict[str, Any]:
    """Score every map a fusion run folder holds (of ``names``; all three by default).

    For each of ``tactile``, ``stereo``, ``fused``: ``{name}_mesh.ply`` (completeness,
    accuracy: :func:`~pointshape.evaluation.score_mesh`) and ``{name}_occupancy.npz``
    (Brier, ECE: :func:`~pointshape.evaluation.score_occupancy`), whichever is there.

    Returns
    -------
    report : dict
        ``run_dir``, ``truth``, ``support_z``, ``n_true_samples``, ``maps`` (name ->
        ``{"mesh": ..., "occupancy": ...}``) and ``seconds``.

    Raises
    ------
    DataFormatError
        The folder is missing, holds none of the files, or one of them is malformed.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise DataFormatError("run folder not found (expected a `pointshape run` output)", path=run)
    t0 = time.perf_counter()
    maps: dict[str, Any] = {}
    for name in names:
        mesh_path, occ_path = run / f"{name}_mesh.ply", run / f"{name}_occupancy.npz"
        entry: dict[str, Any] = {}
        if mesh_path.exists():
            entry["mesh"] = score_mesh(read_mesh_file(mesh_path), truth, seed=seed)
        if occ_path.exists():
            occ = read_occupancy(occ_path)
            try:
                entry["occupancy"] = score_occupancy(occ["centres"], occ["log_odds"], truth)
            except PointshapeError as exc:
                raise DataFormatError(str(exc), path=occ_path) from None
            entry["occupancy"]["voxel_size_m"] = occ["voxel_size"]
        if entry:
            maps[name] = entry
    if not maps:
        expected = ", ".join(f"{n}_mesh.ply / {n}_occupancy.npz" for n in names)
        raise DataFormatError(f"no reconstruction in the folder (expected {expected})", path=run)
    return {
        "run_dir": str(run),
        "truth": truth.source,
        "support_z": truth.support_z,
        "n_true_samples": int(len(truth.samples)),
        "maps": maps,
        "seconds": round(time.perf_counter() - t0, 3),
    }
