"""Shape features of a point set: normalised covariance eigenvalues (paper IV-A) and more.

Two feature sets, both invariant to translation, rotation and scale:

``"paper"``
    The paper's normalised eigenvalues :math:`e_i = \\lambda_i / \\lambda_{max}` (eq. 5). The
    paper says it keeps "the maximum and minimum" of them, but :math:`e_{max}` is always 1, so
    we keep the two that carry information, ``(e_mid, e_min) = (lambda_mid / lambda_max,
    lambda_min / lambda_max)``.

``"extended"``
    ``(e_mid, e_min, cv_radial, cv_axial)``. The two extra features break the paper's
    confusions, which no covariance feature can break (a cylinder with :math:`h = \\sqrt 6 r
    \\approx 2.45 r` has the covariance of a sphere; a cylinder of height close to zero has the
    covariance of a square plate):

    - ``cv_radial``: coefficient of variation (std / mean) of the distances of the points to
      their centroid. About the noise level for a sphere, larger for every other shape.
    - ``cv_axial``: the smallest, over the three principal axes through the centroid, of the
      coefficient of variation of the distances of the points to that axis. About the noise
      level for a cylinder (whether long or short: one of the principal axes is its axis);
      about 0.29 for a whole sphere and 0.4 or more for a filled rectangle.

    Both cost O(n) after the covariance (about 60 microseconds for 1,000 points).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from pointshape.cloud import check_points
from pointshape.errors import InputError

FeatureKind = Literal["paper", "extended"]

#: The three shape classes, in the order of every posterior and histogram.
SHAPE_CLASSES: tuple[str, str, str] = ("sphere", "cylinder", "plane")

#: Names of the features of each kind, in the order :func:`eigen_features` returns them.
FEATURE_NAMES: dict[str, tuple[str, ...]] = {
    "paper": ("e_mid", "e_min"),
    "extended": ("e_mid", "e_min", "cv_radial", "cv_axial"),
}

#: Fewest points a shape's features are computed from (3 non-collinear points span a plane;
#: below ten the covariance of a noisy shape says almost nothing).
MIN_POINTS = 10

#: Relative eigenvalue below which the points count as collinear (or identical).
DEGENERATE_RTOL = 1e-12


def check_kind(kind: str) -> str:
    """Return ``kind`` if it names a feature set, else raise :class:`InputError`."""
    if kind not in FEATURE_NAMES:
        raise InputError(
            f"unknown feature kind {kind!r}: expected one of {', '.join(map(repr, FEATURE_NAMES))}"
        )
    return kind


def check_covariance(cov: np.typing.ArrayLike, name: str = "covariance") -> np.ndarray:
    """Coerce to a finite symmetric positive semi-definite (3, 3) float64 matrix.

    Raises
    ------
    InputError
        Wrong shape, NaN/inf, not symmetric, or a clearly negative eigenvalue.
    """
    arr = np.asarray(cov, dtype=np.float64)
    if arr.shape != (3, 3):
        raise InputError(f"Expected {name} of shape (3, 3), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} contains NaN or inf")
    scale = max(float(np.abs(arr).max()), np.finfo(float).tiny)
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-9 * scale):
        asym = float(np.abs(arr - arr.T).max())
        raise InputError(f"{name} is not symmetric (max |S - S^T| = {asym:.3g})")
    arr = 0.5 * (arr + arr.T)
    w = np.linalg.eigvalsh(arr)
    if w[0] < -1e-9 * max(w[-1], 0.0) or w[-1] < 0:
        raise InputError(f"{name} is not positive semi-definite (eigenvalues {w.tolist()})")
    return arr


def sorted_eigh(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues in decreasing order (clipped at 0) and the matching unit eigenvectors.

    Returns
    -------
    eigenvalues : ndarray, shape (3,)
        :math:`\\lambda_{max} \\ge \\lambda_{mid} \\ge \\lambda_{min} \\ge 0`.
    eigenvectors : ndarray, shape (3, 3)
        Column ``i`` belongs to ``eigenvalues[i]``; a right-handed frame (determinant +1).
    """
    w, v = np.linalg.eigh(cov)
    w = np.clip(w[::-1], 0.0, None)
    v = v[:, ::-1].copy()
    if np.linalg.det(v) < 0:
        v[:, 2] = -v[:, 2]
    return w, v


def _check_spread(w: np.ndarray) -> None:
    if w[0] <= 0 or not np.isfinite(w[0]):
        raise InputError("cannot compute shape features: all points are identical (zero spread)")
    if w[1] <= DEGENERATE_RTOL * w[0]:
        raise InputError(
            "cannot compute shape features: the points are collinear "
            f"(lambda_mid / lambda_max = {w[1] / w[0]:.3g})"
        )


#: Points processed per chunk by :func:`segment_features` (fits in the CPU cache).
_CHUNK_POINTS = 16384


def _segment_cv(d: np.ndarray, d2: np.ndarray, starts: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Coefficient of variation of d per segment, from the sums of d and d^2."""
    mean = np.add.reduceat(d, starts, axis=0) / n
    var = np.clip(np.add.reduceat(d2, starts, axis=0) / n - mean**2, 0.0, None)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mean > 0, np.sqrt(var) / mean, 0.0)


def _chunk_features(points: np.ndarray, counts: np.ndarray, extended: bool):
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n = counts[:, None].astype(float)
    centroid = np.add.reduceat(points, starts, axis=0) / n
    c = points - np.repeat(centroid, counts, axis=0)
    i, j = np.triu_indices(3)
    m = np.add.reduceat(c[:, i] * c[:, j], starts, axis=0) / n
    cov = np.empty((counts.shape[0], 3, 3))
    cov[:, i, j] = m
    cov[:, j, i] = m
    w, v = np.linalg.eigh(cov)
    w, v = np.clip(w[:, ::-1], 0.0, None), v[:, :, ::-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        e = w[:, 1:] / w[:, :1]
    if not extended:
        return e, w
    r2 = np.einsum("ni,ni->n", c, c)
    cv_radial = _segment_cv(np.sqrt(r2), r2, starts, n[:, 0])
    # Distance to principal axis k through the centroid: sqrt(|p|^2 - (p . v_k)^2).
    proj = np.empty_like(c)
    for k, (lo, hi) in enumerate(zip(starts, starts + counts, strict=True)):
        np.matmul(c[lo:hi], v[k], out=proj[lo:hi])
    d2 = np.clip(r2[:, None] - proj**2, 0.0, None)
    cv_axial = _segment_cv(np.sqrt(d2), d2, starts, n).min(axis=1)
    return np.column_stack([e, cv_radial, cv_axial]), w


def segment_features(
    points: np.ndarray, counts: np.typing.ArrayLike, kind: FeatureKind = "paper"
) -> tuple[np.ndarray, np.ndarray]:
    """Features of many point sets stored one after another (the one implementation).

    Parameters
    ----------
    points : ndarray, shape (total_points, 3)
        Set ``s`` is the ``counts[s]`` rows after those of sets ``0 .. s-1``.
    counts : array-like of int, shape (n_sets,)
        Points per set, each >= 1, summing to ``total_points``.
    kind : {"paper", "extended"}

    Returns
    -------
    features : ndarray, shape (n_sets, n_features)
        As :func:`eigen_features`; rows of degenerate sets (identical or collinear points, see
        ``eigenvalues``) are NaN.
    eigenvalues : ndarray, shape (n_sets, 3)
        Covariance eigenvalues (population covariance), decreasing.
    """
    kind = check_kind(kind)
    points = np.asarray(points, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"Expected points of shape (total_points, 3), got shape {points.shape}")
    if counts.ndim != 1 or (counts < 1).any() or int(counts.sum()) != points.shape[0]:
        raise InputError(
            f"counts must be positive and sum to the {points.shape[0]} points, "
            f"got sum {int(counts.sum())}"
        )
    extended = kind == "extended"
    feats, eig = [], []
    ends = np.cumsum(counts)
    first, row = 0, 0
    # Cut into chunks of whole sets of about _CHUNK_POINTS points (cache-sized temporaries).
    while first < counts.shape[0]:
        last = int(np.searchsorted(ends, row + _CHUNK_POINTS, side="right"))
        last = max(last, first + 1)
        stop = int(ends[last - 1])
        f, w = _chunk_features(points[row:stop], counts[first:last], extended)
        feats.append(f)
        eig.append(w)
        first, row = last, stop
    feats, eig = np.concatenate(feats), np.concatenate(eig)
    bad = ~(eig[:, 0] > 0) | ~(eig[:, 1] > DEGENERATE_RTOL * eig[:, 0])
    feats[bad] = np.nan
    return feats, eig


def eigen_features(
    points_or_cov: np.typing.ArrayLike,
    kind: FeatureKind = "paper",
    *,
    covariance: bool | None = None,
) -> np.ndarray:
    """Rotation-, translation- and scale-invariant shape features of one point set.

    Parameters
    ----------
    points_or_cov : array-like, shape (n_points, 3) or (3, 3)
        The points of one shape, or (``kind="paper"`` only) their covariance matrix.
    kind : {"paper", "extended"}
        Feature set; see the module docstring and :data:`FEATURE_NAMES`.
    covariance : bool, optional
        Whether the input is a covariance; by default a (3, 3) input is one. Pass False for
        points that may number three.

    Returns
    -------
    features : ndarray, shape (2,) for ``"paper"``, (4,) for ``"extended"``
        ``(e_mid, e_min)`` or ``(e_mid, e_min, cv_radial, cv_axial)``; the eigenvalue ratios
        are in [0, 1], the coefficients of variation >= 0 (below 1 for the shapes seen in
        practice).

    Raises
    ------
    InputError
        Fewer than :data:`MIN_POINTS` points, NaN/inf, all points identical, collinear
        points, an invalid covariance, or ``kind="extended"`` given a covariance.

    Examples
    --------
    >>> import numpy as np
    >>> from pointshape.primitives import eigen_features
    >>> eigen_features(np.diag([4.0, 1.0, 0.5]))
    array([0.25 , 0.125])
    """
    kind = check_kind(kind)
    arr = np.asarray(points_or_cov, dtype=np.float64)
    if covariance is None:
        covariance = arr.shape == (3, 3)
    if covariance:
        if kind != "paper":
            raise InputError(
                f"feature kind {kind!r} needs the points, not only their covariance (3, 3)"
            )
        w, _ = sorted_eigh(check_covariance(arr))
        _check_spread(w)
        return w[1:] / w[0]
    pts = check_points(arr, min_points=MIN_POINTS)
    # Centre first (in float64) so that far-from-origin clouds lose no precision.
    pts = pts - pts.mean(axis=0)
    feats, w = segment_features(pts, [pts.shape[0]], kind)
    _check_spread(w[0])
    return feats[0]


def features_of_many(clouds, kind: FeatureKind = "paper") -> np.ndarray:
    """:func:`eigen_features` of each cloud of an iterable (a generator is fine).

    Returns
    -------
    features : ndarray, shape (n_clouds, n_features)
    """
    kind = check_kind(kind)
    rows = [eigen_features(c, kind, covariance=False) for c in clouds]
    return np.asarray(rows, dtype=np.float64).reshape(len(rows), len(FEATURE_NAMES[kind]))
