"""Outlier removal from a fitted Gaussian mixture (paper, section III-B).

A grasp-exploration trace holds, besides the points on the object, the
finger's approach and retreat paths, lift-offs (the finger leaving the surface
for a moment) and tracker glitches. The mixture fitted to the whole trace
tells them apart by three rules, each documented with its parameter:

1. **low likelihood** -- the point lies outside the ``1 - alpha`` ellipsoid of
   *every* component: its squared Mahalanobis distance to each component
   exceeds the chi-square quantile ``chi2.ppf(1 - alpha, M)``. Equivalently its
   density under every component is below ``exp(-q/2)`` times that
   component's peak. This is a likelihood threshold that does not depend on
   units or on how many components there are. Optionally (``score_quantile``)
   also the points whose mixture log-density ``score_samples`` is below that
   quantile of all points' log-densities.
2. **low membership** -- the largest responsibility of the point is below
   ``min_membership``: no component claims it. Boundary points between two
   neighbouring surface patches have a largest responsibility of at least
   about one half, so the default (0.3) does not flag them.
3. **outlier components** -- every point whose most probable component is
   *light* (weight below ``min_weight``) **and** either *sparse* or *tiny*.
   Sparse: its areal density ``n_k / trace(Sigma_k)`` (points per squared RMS
   radius: traces sample 2-D surfaces) or its volume density
   ``n_k / sqrt(det Sigma_k)`` is below ``density_ratio`` times the typical
   one (the median, over points, of their component's density). Tiny: fewer
   than ``min_component_points`` points, by default two per parameter of a
   component (20 in 3-D). Straight approach and retreat paths are long and
   sparsely sampled (the hand moves fast there): sparse in area. Glitches and
   wandering paths fill a volume: sparse in volume. A lift-off that MDL gives
   a component of its own is light and tiny. Surface patches are dense in
   both senses.

Limits (measured on ``tests/segmentation`` traces, see ``docs/segmentation.md``):
a short out-and-back hop off a curved surface (a tap) is usually absorbed into
the surface component beside it, which just grows thicker; no rule here sees
it. Such points have large residuals once a primitive is fitted, which is
where they must be caught.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pointshape.errors import InputError
from pointshape.segmentation.mdl_gmm import _mahalanobis_sq

__all__ = ["component_density", "mixture_outliers"]


def _chi2_quantile(p: float, dof: int) -> float:
    """Quantile of the chi-square distribution (scipy.special: lighter than scipy.stats)."""
    from scipy.special import gammaincinv

    return float(2.0 * gammaincinv(0.5 * dof, p))


def _fitted_parts(gmm: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights (K,), means (K, M) and the covariances used for likelihoods (K, M, M)."""
    missing = [a for a in ("weights_", "means_", "covariances_") if not hasattr(gmm, a)]
    if missing:
        raise InputError(
            f"Expected a fitted Gaussian mixture (with weights_, means_, covariances_); "
            f"{type(gmm).__name__} lacks {', '.join(missing)} (call fit first)"
        )
    covs = getattr(gmm, "covariances_reg_", None)
    if covs is None:
        covs = gmm.covariances_
    covs = np.asarray(covs, dtype=np.float64)
    means = np.asarray(gmm.means_, dtype=np.float64)
    if covs.ndim != 3:
        raise InputError(
            f"Expected full covariances of shape (K, M, M), got shape {covs.shape} "
            "(fit the mixture with covariance_type='full')"
        )
    return np.asarray(gmm.weights_, dtype=np.float64), means, covs


def component_density(gmm: Any, X: Any = None, kind: str = "areal") -> np.ndarray:
    """Density of each component: points per squared RMS radius, or per volume.

    .. math::

        \\rho^{\\mathrm{areal}}_k = \\frac{N w_k}{\\operatorname{tr}\\Sigma_k},
        \\qquad
        \\rho^{\\mathrm{volume}}_k = \\frac{N w_k}{\\sqrt{\\det \\Sigma^{\\mathrm{reg}}_k}}

    with ``N`` the number of points (``len(X)`` if given, else
    ``len(gmm.labels_)``), ``Sigma_k`` the unregularised covariance and
    ``Sigma^reg_k`` the regularised one (``covariances_reg_`` when the mixture
    has it, so that a line or a plane has a finite volume).

    Parameters
    ----------
    gmm : fitted mixture
        With ``weights_`` and ``covariances_``.
    X : array-like, shape (n_samples, M), optional
        Only its length is used.
    kind : {"areal", "volume"}, default "areal"

    Returns
    -------
    density : ndarray, shape (K,)
        Points per unit length squared (areal) or per unit length to the M (volume).
    """
    weights, _, covs_reg = _fitted_parts(gmm)
    if X is not None:
        n = len(X)
    elif hasattr(gmm, "labels_"):
        n = len(gmm.labels_)
    else:
        raise InputError("component_density needs X or a mixture with labels_")
    tiny = np.finfo(np.float64).tiny
    if kind == "areal":
        spread = np.trace(np.asarray(gmm.covariances_, dtype=np.float64), axis1=1, axis2=2)
    elif kind == "volume":
        sign, logdet = np.linalg.slogdet(covs_reg)
        spread = np.where(sign > 0, np.exp(0.5 * logdet), 0.0)
    else:
        raise InputError(f"Expected kind 'areal' or 'volume', got {kind!r}")
    return n * weights / np.maximum(spread, tiny)


def mixture_outliers(
    gmm: Any,
    X: Any,
    *,
    alpha: float = 1e-3,
    min_membership: float = 0.3,
    min_weight: float = 0.05,
    density_ratio: float = 0.1,
    min_component_points: float | None = None,
    score_quantile: float | None = None,
    return_reasons: bool = False,
    responsibilities: Any = None,
) -> np.ndarray | tuple[np.ndarray, dict[str, Any]]:
    """Mark the points of a trace that the mixture shows to be off the object.

    Parameters
    ----------
    gmm : fitted mixture
        :class:`~pointshape.segmentation.MDLGaussianMixture` (or any fitted
        full-covariance mixture with ``weights_``, ``means_``, ``covariances_``
        and ``predict_proba``; ``covariances_reg_`` is used for likelihoods when
        present).
    X : array-like, shape (n_samples, M)
        The points to judge (usually those the mixture was fitted to).
    alpha : float, default 1e-3
        Rule 1: a point is an outlier when it is outside the ``1 - alpha``
        Mahalanobis ellipsoid of every component. ``0`` disables the rule.
    min_membership : float, default 0.3
        Rule 2: a point is an outlier when its largest responsibility is below
        this. ``0`` disables the rule.
    min_weight : float, default 0.05
        Rule 3: only components lighter than this can be outlier components.
        ``0`` disables the rule.
    density_ratio : float, default 0.1
        Rule 3: a light component is an outlier component when its areal or
        its volume density (:func:`component_density`) is below this times the
        median, over points, of their component's density.
    min_component_points : float or None, default None
        Rule 3: a light component with fewer expected points than this
        (``weight * n_samples``) is an outlier component. ``None`` means two
        per parameter of one component, ``2 (1 + M + M(M+1)/2)`` (20 in 3-D);
        ``0`` disables this part.
    score_quantile : float or None, default None
        Rule 1, optional: also mark points whose ``score_samples`` is below this
        quantile (for example 0.01) of all points' scores.
    responsibilities : array-like, shape (n_samples, K), optional
        The mixture's responsibilities of ``X`` when already known (for the training
        points: ``gmm.responsibilities_``); saves one E-step over all points.
    return_reasons : bool, default False
        Also return a dict with one boolean mask per rule (``low_likelihood``,
        ``low_membership``, ``outlier_component``), the indices of the outlier
        components (``components``) and the counts (``counts``).

    Returns
    -------
    outliers : ndarray of bool, shape (n_samples,)
    reasons : dict, only with ``return_reasons``

    Raises
    ------
    InputError
        Unfitted mixture, X of the wrong shape or with NaN, parameters out of range.
    """
    for name, value, upper in (
        ("alpha", alpha, 1.0),
        ("min_membership", min_membership, 1.0),
        ("min_weight", min_weight, 1.0),
    ):
        if not (np.isfinite(value) and 0.0 <= value < upper):
            raise InputError(f"Expected 0 <= {name} < {upper:g}, got {value!r}")
    if not (np.isfinite(density_ratio) and density_ratio >= 0):
        raise InputError(f"Expected density_ratio >= 0, got {density_ratio!r}")
    if score_quantile is not None and not (0.0 < score_quantile < 1.0):
        raise InputError(f"Expected 0 < score_quantile < 1 or None, got {score_quantile!r}")

    weights, means, covs = _fitted_parts(gmm)
    try:
        pts = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"Expected X as a numeric array, got {type(X).__name__}") from exc
    m = means.shape[1]
    if pts.ndim != 2 or pts.shape[1] != m:
        raise InputError(f"Expected X of shape (n_samples, {m}), got shape {pts.shape}")
    if not np.isfinite(pts).all():
        bad = int((~np.isfinite(pts).all(axis=1)).sum())
        raise InputError(f"X contains NaN or inf in {bad} rows")
    n = pts.shape[0]

    if responsibilities is None:
        resp = np.asarray(gmm.predict_proba(pts))
    else:
        resp = np.asarray(responsibilities, dtype=np.float64)
        if resp.shape != (n, len(weights)):
            raise InputError(
                f"Expected responsibilities of shape ({n}, {len(weights)}), got shape {resp.shape}"
            )
    labels = np.argmax(resp, axis=1) if n else np.empty(0, dtype=np.intp)

    # Rule 1: outside every component's (1 - alpha) ellipsoid.
    if alpha > 0 and n:
        d2 = _mahalanobis_sq(pts, means, covs)  # (N, K)
        low_likelihood = d2.min(axis=1) > _chi2_quantile(1.0 - alpha, m)
    else:
        low_likelihood = np.zeros(n, dtype=bool)
    if score_quantile is not None and n:
        if not hasattr(gmm, "score_samples"):
            raise InputError(
                f"score_quantile needs gmm.score_samples; {type(gmm).__name__} lacks it"
            )
        scores = np.asarray(gmm.score_samples(pts))
        low_likelihood |= scores < np.quantile(scores, score_quantile)

    # Rule 2: no component claims the point.
    low_membership = resp.max(axis=1) < min_membership if n else np.zeros(0, dtype=bool)

    # Rule 3: light components that are sparse (in area or in volume) or tiny.
    light = weights < min_weight
    sparse = np.zeros(len(weights), dtype=bool)
    if n:
        for kind in ("areal", "volume"):
            density = component_density(gmm, pts, kind)
            sparse |= density < density_ratio * float(np.median(density[labels]))
    if min_component_points is None:
        min_component_points = 2 * (1 + m + m * (m + 1) // 2)
    tiny = weights * n < min_component_points
    bad_components = np.flatnonzero(light & (sparse | tiny))
    outlier_component = np.isin(labels, bad_components)

    outliers = low_likelihood | low_membership | outlier_component
    if not return_reasons:
        return outliers
    reasons = {
        "low_likelihood": low_likelihood,
        "low_membership": low_membership,
        "outlier_component": outlier_component,
        "components": bad_components.tolist(),
        "counts": {
            "low_likelihood": int(low_likelihood.sum()),
            "low_membership": int(low_membership.sum()),
            "outlier_component": int(outlier_component.sum()),
            "total": int(outliers.sum()),
        },
    }
    return outliers, reasons
