"""Geometric outlier filters on point arrays (Open3D's statistical and radius filters)."""

from __future__ import annotations

import numpy as np

from pointshape.cloud import check_points, to_cloud


def statistical_inliers(points, nb_neighbors: int = 20, std_ratio: float = 2.0) -> np.ndarray:
    """Mask of points whose mean distance to ``nb_neighbors`` neighbours is within
    ``std_ratio`` standard deviations of the average (Open3D ``remove_statistical_outliers``).

    Returns
    -------
    inliers : ndarray of bool, shape (n_points,)
    """
    pts = check_points(points, min_points=nb_neighbors + 1)
    _, mask = to_cloud(pts).remove_statistical_outliers(nb_neighbors, std_ratio)
    return mask.numpy().astype(bool)


def radius_inliers(points, nb_points: int = 8, radius: float = 0.01) -> np.ndarray:
    """Mask of points with at least ``nb_points`` neighbours within ``radius`` metres
    (Open3D ``remove_radius_outliers``)."""
    pts = check_points(points, min_points=1)
    _, mask = to_cloud(pts).remove_radius_outliers(nb_points, radius)
    return mask.numpy().astype(bool)
