"""What a user would reach for without fusion, scored by the same scorer.

From a run folder's ``points.ply`` (touch contacts) and ``stereo.ply`` (stereo points,
world frame): the touch points alone, the stereo points alone, their raw union, and
Open3D's screened Poisson reconstruction of the union (normals estimated and oriented by
Open3D, low-density vertices trimmed, as Open3D's tutorial does it).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.errors import DataFormatError
from pointshape.evaluation._scores import score_mesh, score_points
from pointshape.evaluation._truth import TrueShape

#: Default region of interest around the touch points, metres (as the fusion's default).
ROI_MARGIN_M = 0.03
#: Open3D Poisson settings of the baseline.
POISSON_DEPTH = 9
#: Vertices whose Poisson density is below this quantile are trimmed (Open3D's tutorial).
POISSON_DENSITY_QUANTILE = 0.02
#: Normals: neighbours within this radius (at most ``NORMAL_MAX_NN``), then oriented
#: consistently over a k-NN graph (Open3D's ``orient_normals_consistent_tangent_plane``).
NORMAL_RADIUS_M = 0.006
NORMAL_MAX_NN = 30
ORIENT_K = 15
#: The union is thinned to one point per voxel of this size before Poisson, metres.
POISSON_VOXEL_M = 0.001


def _cloud_points(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Points of a cloud file and its ``label`` attribute (None when it has none)."""
    from pointshape.cloud import attributes_of, points_of
    from pointshape.io.clouds import read_cloud

    pcd = read_cloud(path)
    label = attributes_of(pcd).get("label")
    return points_of(pcd), None if label is None else np.asarray(label).ravel()


def run_roi(
    run_dir: str | Path, touch: np.ndarray, label: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, str]:
    """The run's ROI: ``result.json["fusion"]`` ``roi_min``/``roi_max`` when there, else the
    box of the touch points grown by :data:`ROI_MARGIN_M` (only the points the shape
    retrieval explained, ``label >= 0``, when the cloud has labels: the approach paths
    would stretch the box to the hand's rest position). Returns ``(lo, hi, source)``."""
    result = Path(run_dir) / "result.json"
    if result.is_file():
        try:
            fusion = json.loads(result.read_text()).get("fusion") or {}
            lo = np.asarray(fusion["roi_min"], dtype=np.float64)
            hi = np.asarray(fusion["roi_max"], dtype=np.float64)
            if lo.shape == hi.shape == (3,) and np.all(lo < hi):
                return lo, hi, "result.json fusion.roi_min/roi_max"
        except (KeyError, TypeError, ValueError, AttributeError):
            pass
    src = "touch box + 3 cm"
    if label is not None and label.shape[0] == touch.shape[0] and np.sum(label >= 0) >= 10:
        touch, src = touch[label >= 0], "box of the labelled touch points + 3 cm"
    return touch.min(axis=0) - ROI_MARGIN_M, touch.max(axis=0) + ROI_MARGIN_M, src


def poisson_mesh(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, depth: int = POISSON_DEPTH):
    """Open3D's Poisson reconstruction of ``points`` (normals estimated and oriented by
    Open3D), low-density vertices trimmed, cropped to the box ``[lo, hi]``."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd = pcd.voxel_down_sample(POISSON_VOXEL_M)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(NORMAL_RADIUS_M, NORMAL_MAX_NN))
    pcd.orient_normals_consistent_tangent_plane(ORIENT_K)
    mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth)
    dens = np.asarray(dens)
    mesh.remove_vertices_by_mask(dens < np.quantile(dens, POISSON_DENSITY_QUANTILE))
    return mesh.crop(o3d.geometry.AxisAlignedBoundingBox(lo, hi))


def score_baselines(run_dir: str | Path, truth: TrueShape, *, seed: int = 0) -> dict[str, Any]:
    """Score the baselines of a run folder (``points.ply``, ``stereo.ply``).

    Returns
    -------
    scores : dict
        ``touch_points``, ``stereo_points``, ``union_points``, ``poisson_union`` (each the
        :func:`~pointshape.evaluation.score_points` / ``score_mesh`` dict, with
        ``seconds``); stereo points are cropped to the ROI (:func:`run_roi`) first.

    Raises
    ------
    DataFormatError
        A missing or unreadable ``points.ply`` / ``stereo.ply`` (naming it).
    """
    run = Path(run_dir)
    files = {k: run / f"{k}.ply" for k in ("points", "stereo")}
    for path in files.values():
        if not path.is_file():
            raise DataFormatError(
                "needed by --baselines (touch: points.ply, stereo: stereo.ply) but not found",
                path=path,
            )
    touch, label = _cloud_points(files["points"])
    stereo, _ = _cloud_points(files["stereo"])
    lo, hi, roi_source = run_roi(run, touch, label)
    stereo = stereo[np.all((stereo >= lo) & (stereo <= hi), axis=1)]
    union = np.vstack([touch, stereo])
    out: dict[str, Any] = {}
    for name, pts in (("touch_points", touch), ("stereo_points", stereo), ("union_points", union)):
        t0 = time.perf_counter()
        out[name] = score_points(pts, truth) | {"seconds": round(time.perf_counter() - t0, 3)}
    t0 = time.perf_counter()
    if len(union) >= 100:
        mesh = poisson_mesh(union, lo, hi)
        t_build = time.perf_counter() - t0
        out["poisson_union"] = score_mesh(mesh, truth, seed=seed) | {
            "seconds": round(t_build, 3),
            "depth": POISSON_DEPTH,
            "density_quantile": POISSON_DENSITY_QUANTILE,
        }
    out["roi"] = {"min": lo.tolist(), "max": hi.tolist(), "from": roi_source}
    return out
