"""Scores of a reconstruction against the true shape: completeness, accuracy, calibration."""

from __future__ import annotations

from typing import Any

import numpy as np

from pointshape.errors import InputError
from pointshape.evaluation._truth import TrueShape, mesh_distance, sample_mesh

#: A true-surface sample is covered when the reconstruction comes this close (m).
COMPLETENESS_THRESHOLD_M = 0.003
#: Reconstruction points count as "near the object" inside its bounding box grown by this (m)...
NEAR_MARGIN_M = 0.02
#: ... and this far above the support (the table's own surface is not the object), m.
SUPPORT_CLEARANCE_M = 0.002
#: Equal-width probability bins of the expected calibration error.
ECE_BINS = 10
#: Samples per square millimetre of a reconstructed mesh (accuracy).
MESH_SAMPLES_PER_MM2 = 1.0


def _points(points: np.typing.ArrayLike, what: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"{what}: expected shape (n, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise InputError(f"{what}: NaN or inf in {int((~np.isfinite(p)).any(axis=1).sum())} rows")
    return p


def near_mask(points: np.ndarray, truth: TrueShape, margin_m: float = NEAR_MARGIN_M) -> np.ndarray:
    """Points inside the object's bounding box grown by ``margin_m`` and more than
    :data:`SUPPORT_CLEARANCE_M` above the support."""
    lo, hi = truth.bounds
    inside = np.all((points >= lo - margin_m) & (points <= hi + margin_m), axis=1)
    return inside & (points[:, 2] > truth.support_z + SUPPORT_CLEARANCE_M)


def accuracy(
    points: np.typing.ArrayLike,
    truth: TrueShape,
    threshold_m: float = COMPLETENESS_THRESHOLD_M,
    margin_m: float = NEAR_MARGIN_M,
) -> dict[str, Any]:
    """Distances of reconstruction points near the object to the true surface.

    Returns
    -------
    scores : dict
        ``n_points``, ``n_near`` (points near the object, see :func:`near_mask`),
        ``median_m``, ``p90_m``, ``mean_m`` and ``within_threshold`` (share of the near
        points within ``threshold_m``); the distances are None without near points.
    """
    p = _points(points, "points")
    near = near_mask(p, truth, margin_m) if len(p) else np.zeros(0, bool)
    out: dict[str, Any] = {"n_points": int(len(p)), "n_near": int(near.sum())}
    if not near.any():
        return out | {"median_m": None, "p90_m": None, "mean_m": None, "within_threshold": None}
    d = truth.distance(p[near])
    return out | {
        "median_m": float(np.median(d)),
        "p90_m": float(np.percentile(d, 90)),
        "mean_m": float(d.mean()),
        "within_threshold": float(np.mean(d <= threshold_m)),
    }


def score_mesh(
    mesh: Any,
    truth: TrueShape,
    *,
    threshold_m: float = COMPLETENESS_THRESHOLD_M,
    margin_m: float = NEAR_MARGIN_M,
    seed: int = 0,
) -> dict[str, Any]:
    """Completeness and accuracy of a triangle mesh (``open3d.geometry.TriangleMesh``).

    Completeness: share of the true-surface samples (bottom face left out) within
    ``threshold_m`` of the mesh (point-to-triangle distance, Open3D RaycastingScene).
    Accuracy: :func:`accuracy` of the mesh sampled uniformly by area
    (:data:`MESH_SAMPLES_PER_MM2`, seeded).
    """
    n_tri = len(mesh.triangles)
    if n_tri == 0:
        covered = np.zeros(len(truth.samples), bool)
        pts = np.empty((0, 3))
    else:
        covered = mesh_distance(mesh, truth.samples) <= threshold_m
        pts = sample_mesh(mesh, MESH_SAMPLES_PER_MM2, seed, max_points=500_000)
    return (
        {"kind": "mesh", "n_triangles": int(n_tri)}
        | _completeness(covered, truth)
        | accuracy(pts, truth, threshold_m, margin_m)
    )


def _completeness(covered: np.ndarray, truth: TrueShape) -> dict[str, Any]:
    """``completeness`` and ``completeness_by_part`` (per primitive of the truth)."""
    parts = {n: float(covered[m].mean()) for n, m in truth.sample_parts.items()}
    return {"completeness": float(covered.mean()), "completeness_by_part": parts}


def score_points(
    points: np.typing.ArrayLike,
    truth: TrueShape,
    *,
    threshold_m: float = COMPLETENESS_THRESHOLD_M,
    margin_m: float = NEAR_MARGIN_M,
) -> dict[str, Any]:
    """Completeness (share of the true surface within ``threshold_m`` of any point, a
    SciPy KD-tree) and accuracy (:func:`accuracy` of the points themselves) of a point set."""
    from scipy.spatial import cKDTree

    p = _points(points, "points")
    if len(p) == 0:
        covered = np.zeros(len(truth.samples), bool)
    else:
        d, _ = cKDTree(p).query(truth.samples, distance_upper_bound=threshold_m * 1.0001)
        covered = d <= threshold_m
    return (
        {"kind": "points"}
        | _completeness(covered, truth)
        | accuracy(p, truth, threshold_m, margin_m)
    )


def calibration(
    probability: np.typing.ArrayLike, occupied: np.typing.ArrayLike, n_bins: int = ECE_BINS
) -> dict[str, Any]:
    """Brier score and expected calibration error of probabilities against outcomes.

    .. math::

        \\mathrm{Brier} = \\frac{1}{N} \\sum_i (p_i - y_i)^2, \\qquad
        \\mathrm{ECE} = \\sum_b \\frac{n_b}{N} \\left| \\bar p_b - \\bar y_b \\right|

    over ``n_bins`` equal-width bins of ``p`` on [0, 1] (``p = 1`` in the last bin).

    Returns
    -------
    scores : dict
        ``brier``, ``ece`` and ``bins`` (per non-empty bin: ``lo``, ``hi``, ``n``,
        ``mean_p``, ``share_occupied``); None scores when there is no voxel.
    """
    p = np.asarray(probability, dtype=np.float64).ravel()
    y = np.asarray(occupied, dtype=np.float64).ravel()
    if p.shape != y.shape:
        raise InputError(f"probability has {p.size} values, occupied {y.size}")
    if p.size and not (np.isfinite(p).all() and p.min() >= 0.0 and p.max() <= 1.0):
        raise InputError("probabilities must be finite numbers in [0, 1]")
    if p.size == 0:
        return {"brier": None, "ece": None, "bins": []}
    idx = np.minimum((p * n_bins).astype(int), n_bins - 1)
    bins, ece = [], 0.0
    for b in range(n_bins):
        m = idx == b
        if not m.any():
            continue
        mp, my = float(p[m].mean()), float(y[m].mean())
        ece += m.sum() / p.size * abs(mp - my)
        bins.append(
            {
                "lo": b / n_bins,
                "hi": (b + 1) / n_bins,
                "n": int(m.sum()),
                "mean_p": mp,
                "share_occupied": my,
            }
        )
    return {"brier": float(np.mean((p - y) ** 2)), "ece": float(ece), "bins": bins}


def score_occupancy(
    centres: np.typing.ArrayLike, log_odds: np.typing.ArrayLike, truth: TrueShape
) -> dict[str, Any]:
    """Honesty of voxel probabilities: :func:`calibration` of ``p = 1 / (1 + exp(-l))`` of
    each observed voxel against whether its centre is inside the true solid
    (:meth:`TrueShape.inside`)."""
    from scipy.special import expit

    c = _points(centres, "voxel centres")
    lo = np.asarray(log_odds, dtype=np.float64).ravel()
    if lo.shape[0] != c.shape[0]:
        raise InputError(f"{c.shape[0]} voxel centres but {lo.shape[0]} log-odds")
    p = expit(lo)
    y = truth.inside(c) if len(c) else np.zeros(0, bool)
    return {
        "n_observed": int(len(c)),
        "n_occupied": int((p > 0.5).sum()),
        "n_truly_solid": int(y.sum()),
    } | calibration(p, y)
