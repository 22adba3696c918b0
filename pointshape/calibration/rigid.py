"""Least-squares rigid transforms between corresponding 3-D point sets (Arun et al. 1987).

The tracker-camera calibration (paper section V-B) collects the same physical
points in two frames, ``{P}`` (tracker) and ``{C}`` (camera), and solves for the
rotation and translation that map one onto the other. This module holds the
solver (SVD, with the determinant-sign fix), a RANSAC wrapper against outlying
correspondences, and the residuals.

Why by hand: SciPy's ``Rotation.align_vectors`` and Open3D's
``TransformationEstimationPointToPoint`` solve the same problem but neither
says *why* a point set is degenerate (fewer than 3 points, collinear, NaN), and
the calibration needs exactly those messages; the solver is ten lines of numpy
and is checked against both libraries in the tests.
"""

from __future__ import annotations

import numpy as np

from pointshape.cloud import check_scatter, check_spread, count_weighted
from pointshape.errors import InputError

__all__ = [
    "check_spread",
    "estimate_rigid_transform",
    "ransac_rigid_transform",
    "residuals",
    "rms_error",
]


def _check_pair(src, dst) -> tuple[np.ndarray, np.ndarray]:
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    for name, arr in (("src", src), ("dst", dst)):
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise InputError(f"Expected {name} of shape (n_points, 3), got shape {arr.shape}")
    if src.shape[0] != dst.shape[0]:
        raise InputError(
            f"Expected as many src as dst points (correspondences), got {src.shape[0]} src "
            f"and {dst.shape[0]} dst"
        )
    for name, arr in (("src", src), ("dst", dst)):
        if np.isfinite(arr).all():
            continue
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            raise InputError(
                f"{name} contains NaN or inf in {int(bad.sum())} rows "
                f"(first: row {int(np.flatnonzero(bad)[0])})"
            )
    return src, dst


def _check_weights(weights, n: int) -> np.ndarray:
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n,):
        raise InputError(f"Expected weights of shape ({n},), got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError("Expected finite, non-negative weights")
    return w


def estimate_rigid_transform(
    src: np.typing.ArrayLike,
    dst: np.typing.ArrayLike,
    weights: np.typing.ArrayLike | None = None,
) -> np.ndarray:
    """Least-squares rigid transform ``A2B`` with ``dst ~= R @ src + t`` (Arun / Kabsch SVD).

    Minimises

    .. math::

        \\sum_i w_i \\lVert R\\,p_i + t - q_i \\rVert^2

    over rotations :math:`R` (det = +1) and translations :math:`t`. With the
    centroids :math:`\\bar p, \\bar q` and :math:`H = \\sum_i w_i (p_i - \\bar p)(q_i -
    \\bar q)^T = U S V^T`, the solution is :math:`R = V\\,\\mathrm{diag}(1, 1, d)\\,U^T`
    with :math:`d = \\mathrm{sign}\\det(V U^T)` (the determinant-sign fix: without it
    a coplanar set, whose smallest singular value is 0, returns a reflection half the
    time) and :math:`t = \\bar q - R \\bar p`.

    Parameters
    ----------
    src : array-like, shape (n_points, 3)
        Points in frame A (e.g. tracker positions, metres).
    dst : array-like, shape (n_points, 3)
        The same points in frame B (e.g. triangulated marker centres in camera_left).
    weights : array-like, shape (n_points,), optional
        Non-negative weight per correspondence (default: all 1).

    Returns
    -------
    A2B : ndarray, shape (4, 4)
        Homogeneous transform mapping frame-A coordinates to frame B.

    Raises
    ------
    InputError
        Shapes differ, NaN/inf, fewer than 3 points, coincident or collinear points.
    """
    src, dst = _check_pair(src, dst)
    w = _check_weights(weights, src.shape[0])
    n_used = count_weighted(w, "points")
    wn = w / w.sum()
    src_c = wn @ src
    dst_c = wn @ dst
    A = src - src_c
    B = dst - dst_c
    Aw = A * wn[:, None]
    check_scatter(Aw.T @ A, n_used, "src points")
    check_scatter(B.T @ (B * wn[:, None]), n_used, "dst points")
    U, _, Vt = np.linalg.svd(Aw.T @ B)
    d = 1.0 if np.linalg.det(Vt.T @ U.T) >= 0 else -1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    A2B = np.eye(4)
    A2B[:3, :3] = R
    A2B[:3, 3] = dst_c - R @ src_c
    return A2B


def residuals(
    A2B: np.typing.ArrayLike, src: np.typing.ArrayLike, dst: np.typing.ArrayLike
) -> np.ndarray:
    """Distance of each transformed ``src`` point to its ``dst`` point.

    Parameters
    ----------
    A2B : array-like, shape (4, 4)
    src, dst : array-like, shape (n_points, 3)

    Returns
    -------
    distances : ndarray, shape (n_points,)
        Same unit as the points.
    """
    src, dst = _check_pair(src, dst)
    A2B = np.asarray(A2B, dtype=np.float64)
    if A2B.shape != (4, 4):
        raise InputError(f"Expected a transform of shape (4, 4), got shape {A2B.shape}")
    return np.linalg.norm(src @ A2B[:3, :3].T + A2B[:3, 3] - dst, axis=1)


def rms_error(
    A2B: np.typing.ArrayLike, src: np.typing.ArrayLike, dst: np.typing.ArrayLike
) -> float:
    """Root-mean-square of :func:`residuals` (same unit as the points)."""
    r = residuals(A2B, src, dst)
    if r.size == 0:
        raise InputError("Expected at least 1 correspondence, got 0")
    return float(np.sqrt(np.mean(r**2)))


def ransac_rigid_transform(
    src: np.typing.ArrayLike,
    dst: np.typing.ArrayLike,
    threshold_m: float,
    max_trials: int = 1000,
    random_state: int | np.random.Generator | None = 0,
    confidence: float = 0.999,
) -> tuple[np.ndarray, np.ndarray]:
    """Rigid transform robust to wrong correspondences (RANSAC over minimal 3-point samples).

    Each trial fits :func:`estimate_rigid_transform` to 3 random non-collinear
    correspondences and counts the inliers (residual <= ``threshold_m``); the
    largest consensus set (ties: lower residual sum) is refitted by least squares,
    and the inliers of the refit are returned. Trials stop early once
    ``confidence`` that an all-inlier sample was drawn is reached.

    Parameters
    ----------
    src, dst : array-like, shape (n_points, 3)
        Corresponding points in frames A and B.
    threshold_m : float
        Largest residual of an inlier, in the unit of the points.
    max_trials : int
        Most samples drawn.
    random_state : int, Generator or None
        Seed of the sampling.
    confidence : float
        Probability in (0, 1) for the early stop.

    Returns
    -------
    A2B : ndarray, shape (4, 4)
        Least-squares transform of the inliers.
    inlier_mask : ndarray of bool, shape (n_points,)

    Raises
    ------
    InputError
        Bad shapes, fewer than 3 points, a non-positive threshold, or no sample
        with at least 3 inliers.
    """
    src, dst = _check_pair(src, dst)
    threshold_m = float(threshold_m)
    if not np.isfinite(threshold_m) or threshold_m <= 0:
        raise InputError(f"Expected a positive RANSAC threshold, got {threshold_m}")
    if int(max_trials) < 1:
        raise InputError(f"Expected max_trials >= 1, got {max_trials}")
    if not 0 < confidence < 1:
        raise InputError(f"Expected confidence in (0, 1), got {confidence}")
    n = src.shape[0]
    check_spread(src, None, "src points")
    rng = np.random.default_rng(random_state)
    best_mask: np.ndarray | None = None
    best_key = (-1, np.inf)
    needed = int(max_trials)
    trial = 0
    while trial < min(needed, int(max_trials)):
        trial += 1
        idx = rng.choice(n, size=3, replace=False)
        try:
            A2B = estimate_rigid_transform(src[idx], dst[idx])
        except InputError:  # collinear sample: draw again
            continue
        r = residuals(A2B, src, dst)
        mask = r <= threshold_m
        key = (int(mask.sum()), float(r[mask].sum()))
        if key[0] > best_key[0] or (key[0] == best_key[0] and key[1] < best_key[1]):
            best_key, best_mask = key, mask
            ratio = key[0] / n
            if ratio >= 1.0:
                break
            if ratio > 0:  # the standard adaptive trial count for samples of 3
                needed = int(np.ceil(np.log(1.0 - confidence) / np.log(1.0 - ratio**3)))
    if best_mask is None or best_key[0] < 3:
        raise InputError(
            f"RANSAC found no rigid transform with at least 3 inliers within {threshold_m:g} "
            f"in {trial} trials over {n} correspondences; raise the threshold"
        )
    try:
        A2B = estimate_rigid_transform(src[best_mask], dst[best_mask])
    except InputError as exc:
        raise InputError(f"RANSAC inliers are degenerate: {exc}") from None
    mask = residuals(A2B, src, dst) <= threshold_m
    if mask.sum() >= 3 and not np.array_equal(mask, best_mask):
        try:
            A2B = estimate_rigid_transform(src[mask], dst[mask])
            best_mask = mask
        except InputError:
            pass
    return A2B, best_mask
