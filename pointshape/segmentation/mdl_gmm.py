"""Gaussian mixture by EM with Bouman's agglomerative MDL order selection.

The estimator follows C. A. Bouman's CLUSTER algorithm ("CLUSTER: An
unsupervised algorithm for modeling Gaussian mixtures"), which the paper uses
(section III-B) to cluster grasp-exploration traces:

1. start with ``K0`` components (capped so the parameter count stays under half
   the data), means spread by index along the data, every covariance equal to
   the sample covariance of all points, equal weights;
2. run EM until the log-likelihood gains less than
   :math:`\\epsilon = 0.01\\,(1 + M + M(M+1)/2)\\log(NM)` in one iteration;
3. record the Rissanen / MDL criterion

   .. math::

      \\mathrm{MDL}(K) = -\\log L + \\tfrac12 \\mathcal{L}\\log(NM),
      \\qquad \\mathcal{L} = K\\,(1 + M + M(M+1)/2) - 1;

4. merge the two components whose merge costs the least likelihood (Bouman's
   distance, computed from the component counts, means and covariances), warm
   start EM at ``K - 1`` from the merged mixture, and repeat down to
   ``min_components``;
5. keep the mixture of minimum MDL.

EM is written by hand for its per-fit overhead, not because scikit-learn could
not do it: ``GaussianMixture`` can be warm-started from the merged mixture
(``weights_init``, ``means_init``, ``precisions_init``), but each of the ~20
fits of a merge-down then pays its parameter validation, its own buffers and
its per-iteration Python layers, which on a 2,000-point trace cost more than
the arithmetic (``tests/benchmarks/test_segmentation.py`` measures one
scikit-learn fit at the chosen K against the whole merge-down). Here one
iteration is two small matrix products, one batched Cholesky factorisation and
one log-sum-exp on buffers allocated once per fit.

Large point sets: the mixture is fitted to at most ``max_samples`` points (a
seeded random subset kept in its original order, so that the index start still
follows the recording); every point then gets its responsibilities from one
E-step, in chunks, and ``means_`` / ``covariances_`` are the weighted statistics
of all points. The order K is chosen on the subset: that is the trade (see
``docs/segmentation.md``).

Facts to keep in mind downstream: MDL over-segments surface traces (a
cylinder's trace becomes several Gaussians, a sphere's up to about nine), and
the covariance regularisation keeps EM alive on collinear or coplanar data but
is *not* part of the reported ``covariances_``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from threadpoolctl import ThreadpoolController

from pointshape.errors import InputError

__all__ = [
    "MDLGaussianMixture",
    "max_components",
    "mdl_criterion",
    "min_samples_for",
    "n_mixture_parameters",
]

_LOG_2PI = float(np.log(2.0 * np.pi))
_TINY = 10.0 * np.finfo(np.float64).eps
# a component whose expected count falls below this keeps its previous mean and
# covariance (an empty component would otherwise get a 0/0 mean)
_EMPTY_COUNT = 1e-6
# points per block of the whole-data passes (E-step, statistics, Mahalanobis distances):
# bounds the (K, block) and (K, block, M) temporaries at a few tens of MB for any N
_CHUNK = 65536


_CONTROLLER: ThreadpoolController | None = None


def _blas_controller() -> ThreadpoolController:
    """One threadpoolctl controller per process: ``threadpool_limits`` inspects the loaded
    libraries on every call (~1 ms, a tenth of a 1,800-point fit's budget share);
    ``controller.limit`` reuses that inspection (~0.03 ms)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


def _blocks(n: int, size: int = _CHUNK):
    """Slices covering ``range(n)`` in blocks of at most ``size``."""
    for start in range(0, n, size):
        yield slice(start, min(n, start + size))


def _params_per_component(n_features: int) -> int:
    """Free parameters of one full-covariance Gaussian plus its weight: 1 + M + M(M+1)/2."""
    m = int(n_features)
    return 1 + m + m * (m + 1) // 2


def n_mixture_parameters(n_components: int, n_features: int) -> int:
    """Number of free parameters of a full-covariance Gaussian mixture.

    .. math:: \\mathcal{L} = K\\,(1 + M + M(M+1)/2) - 1

    (the weights sum to one, hence the ``- 1``).

    Parameters
    ----------
    n_components : int
        K, the number of Gaussians.
    n_features : int
        M, the dimension of the data.

    Returns
    -------
    n_parameters : int
    """
    return int(n_components) * _params_per_component(n_features) - 1


def max_components(n_samples: int, n_features: int) -> int:
    """Largest K0 the data supports: the parameter count stays under half the data.

    As in Bouman's CLUSTER, ``K0 <= ((N M + 1) / Lc - 1) / 2`` with
    ``Lc = 1 + M + M(M+1)/2``; equivalently the parameter count satisfies
    ``L(K0) <= (N M - Lc - 1) / 2 < N M / 2``: under half the ``N M`` numbers
    of the data, with one component's worth of margin.

    Parameters
    ----------
    n_samples : int
        N, the number of points.
    n_features : int
        M, the dimension of the data.

    Returns
    -------
    k_max : int
        Zero when the data cannot support even one component.
    """
    lc = _params_per_component(n_features)
    return max(0, (int(n_samples) * int(n_features) + 1 - lc) // (2 * lc))


def min_samples_for(n_components: int, n_features: int) -> int:
    """Smallest number of points for which :func:`max_components` allows ``n_components``.

    Parameters
    ----------
    n_components : int
        K.
    n_features : int
        M.

    Returns
    -------
    n_samples : int
        For example 10 points for one component in 3-D, 137 for 20.
    """
    lc = _params_per_component(n_features)
    need = lc * (2 * int(n_components) + 1) - 1
    return -(-need // int(n_features))


def mdl_criterion(
    log_likelihood: float, n_components: int, n_samples: int, n_features: int
) -> float:
    """Rissanen's MDL criterion of a Gaussian mixture, as in Bouman's CLUSTER.

    .. math:: \\mathrm{MDL} = -\\log L + \\tfrac12\\,\\mathcal{L}\\,\\log(N M)

    Parameters
    ----------
    log_likelihood : float
        Total log-likelihood of the data (nats).
    n_components, n_samples, n_features : int
        K, N and M.

    Returns
    -------
    mdl : float
        In nats; smaller is better.
    """
    n_par = n_mixture_parameters(n_components, n_features)
    return float(-log_likelihood + 0.5 * n_par * np.log(float(n_samples) * n_features))


def _check_data(X: Any, name: str = "X") -> np.ndarray:
    """Coerce to a finite float64 array of shape (n_samples, n_features)."""
    try:
        arr = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"Expected {name} as a numeric array, got {type(X).__name__}") from exc
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise InputError(f"Expected {name} of shape (n_samples, n_features), got shape {arr.shape}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{name} contains NaN or inf in {int(bad.sum())} rows (first: row {first})"
        )
    return arr


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"Expected {name} to be an integer, got {value!r}")
    if value < minimum:
        raise InputError(f"Expected {name} >= {minimum}, got {value}")
    return int(value)


def _design(Xc: np.ndarray) -> np.ndarray:
    """Columns ``[vec(x x^T), x, 1]`` of every point, shape (M*M + M + 1, n_samples).

    With this design matrix both EM steps are single matrix products: the
    E-step's Gaussian log-densities are ``C @ Z`` (a quadratic form in x) and
    the M-step's zeroth, first and second moments are ``resp @ Z.T``. Arrays
    are kept component-major, (K, n_samples): numpy's reductions and
    broadcasts over the long axis are several times faster than over a short
    inner axis of length K.
    """
    n, m = Xc.shape
    z = np.empty((m * m + m + 1, n))
    z[: m * m] = (Xc[:, :, None] * Xc[:, None, :]).reshape(n, m * m).T
    z[m * m : m * m + m] = Xc.T
    z[-1] = 1.0
    return z


class _Mixture:
    """Parameters of a mixture during EM (data centred), with cached factorisations."""

    __slots__ = ("counts", "means", "covs", "chol", "half_logdet")

    def __init__(self, counts: np.ndarray, means: np.ndarray, covs: np.ndarray) -> None:
        self.counts = counts  # (K,) expected number of points per component
        self.means = means  # (K, M)
        self.covs = covs  # (K, M, M), regularised
        self.chol = np.linalg.cholesky(covs)  # (K, M, M), lower
        self.half_logdet = np.log(np.diagonal(self.chol, axis1=1, axis2=2)).sum(axis=1)

    @property
    def n_components(self) -> int:
        return self.means.shape[0]

    def coefficients(self) -> tuple[np.ndarray, float]:
        """Rows ``c_k`` with ``c_k . z(x) = log w_k + log N(x | mu_k, Sigma_k) - shift``.

        ``z(x) = [vec(x x^T), x, 1]`` (see :func:`_design`). The shift is the
        largest peak ``max_k (log w_k - log|2 pi Sigma_k| / 2)``, which no entry
        can exceed: the exponentials of the shifted log-densities cannot
        overflow.

        Returns
        -------
        coef : ndarray, shape (K, M*M + M + 1)
        shift : float
        """
        k, m = self.means.shape
        inv_chol = np.linalg.inv(self.chol)  # L^-1, (K, M, M)
        prec = np.matmul(inv_chol.transpose(0, 2, 1), inv_chol)  # Sigma^-1
        prec_mu = np.matmul(prec, self.means[:, :, None])[:, :, 0]
        log_w = np.log(np.maximum(self.counts, _TINY) / self.counts.sum())
        peaks = log_w - self.half_logdet - 0.5 * m * _LOG_2PI
        shift = float(peaks.max())
        coef = np.empty((k, m * m + m + 1))
        coef[:, : m * m] = -0.5 * prec.reshape(k, m * m)
        coef[:, m * m : m * m + m] = prec_mu
        coef[:, -1] = peaks - 0.5 * (self.means * prec_mu).sum(axis=1) - shift
        return coef, shift


# Shifted log-densities are clamped at _LOG_FLOOR before exponentiation: exp of
# values below about -708 gives subnormal numbers, and arithmetic on subnormals
# is slow on x86 (it made EM three times slower on real traces). A point whose
# summed densities fall below _UNDERFLOW (far from every component, where the
# clamp could matter) is recomputed exactly with its own log-sum-exp shift.
_LOG_FLOOR = -600.0
_UNDERFLOW = 1e-200


class _EM:
    """EM on one data set, with work buffers allocated once per fit.

    Reusing the (K, N) buffers matters: allocating fresh arrays of a few
    hundred kilobytes every iteration costs page faults that took longer than
    the arithmetic (measured: 250 us vs 65 us per E-step at K=20, N=2,000).

    Parameters
    ----------
    Xc : ndarray, shape (n_samples, n_features)
        Centred data.
    k_max : int
        Largest number of components the buffers must hold.
    reg : float
        Absolute covariance regularisation.
    """

    def __init__(self, Xc: np.ndarray, k_max: int, reg: float) -> None:
        n, m = Xc.shape
        self.n_features = m
        self.reg = reg
        self.Z = _design(Xc)  # (D, N), D = M*M + M + 1
        self._dens = np.empty((k_max, n))
        self._zs = np.empty_like(self.Z)
        self.total = np.empty(n)
        self._point_ll = np.empty(n)
        self._ones = np.ones(k_max)
        self.n_components = 0
        self.shift = 0.0

    @property
    def dens(self) -> np.ndarray:
        """Unnormalised responsibilities of the last E-step, shape (K, N)."""
        return self._dens[: self.n_components]

    @property
    def point_ll(self) -> np.ndarray:
        """Log-density of each point under the last E-step's mixture, shape (N,)."""
        return self._point_ll + self.shift

    def responsibilities(self) -> np.ndarray:
        """A copy of the last E-step's responsibilities, shape (K, N)."""
        return self.dens / self.total

    def e_step(self, mix: _Mixture) -> float:
        """Densities into ``dens`` and ``total``; returns the total log-likelihood.

        One shift for all points (the largest component peak) replaces the
        per-point maximum of the usual log-sum-exp; the few points so far from
        every component that their sum underflows get their own shift.
        """
        k = mix.n_components
        self.n_components = k
        coef, shift = mix.coefficients()
        dens = self._dens[:k]
        np.matmul(coef, self.Z, out=dens)
        np.maximum(dens, _LOG_FLOOR, out=dens)
        np.exp(dens, out=dens)
        np.matmul(self._ones[:k], dens, out=self.total)
        np.log(self.total, out=self._point_ll)
        low = self.total < _UNDERFLOW
        if low.any():
            logp = coef @ self.Z[:, low]
            top = logp.max(axis=0)
            sub = np.exp(logp - top)
            dens[:, low] = sub
            self.total[low] = sub.sum(axis=0)
            self._point_ll[low] = np.log(self.total[low]) + top
        self.shift = shift
        return float(self._point_ll.sum()) + shift * self.total.shape[0]

    def m_step(self, previous: _Mixture) -> _Mixture:
        """Weighted moments of the last E-step -> new (regularised) mixture.

        The responsibilities are ``dens / total``; the division is applied to
        the (M*M + M + 1, N) design matrix instead of the (K, N) densities.
        Empty components keep their previous mean and covariance.
        """
        m = self.n_features
        k = self.n_components
        np.divide(self.Z, self.total, out=self._zs)
        moments = self.dens @ self._zs.T  # (K, M*M + M + 1)
        counts = moments[:, -1] + _TINY
        means = moments[:, m * m : m * m + m] / counts[:, None]
        covs = moments[:, : m * m].reshape(k, m, m) / counts[:, None, None]
        covs -= means[:, :, None] * means[:, None, :]
        covs = 0.5 * (covs + covs.transpose(0, 2, 1))
        covs += self.reg * np.eye(m)
        empty = counts < _EMPTY_COUNT
        if empty.any():
            means[empty] = previous.means[empty]
            covs[empty] = previous.covs[empty]
        try:
            return _Mixture(counts, means, covs)
        except np.linalg.LinAlgError:
            # Cancellation in the one-pass moments can leave a covariance that is
            # not positive definite when a component is far smaller than the
            # regulariser; clip its eigenvalues at the regulariser (rare, so done
            # only on failure).
            vals, vecs = np.linalg.eigh(covs)
            vals = np.maximum(vals, self.reg)
            covs = np.einsum("kij,kj,klj->kil", vecs, vals, vecs)
            return _Mixture(counts, means, covs)

    def run(self, mix: _Mixture, tol: float, max_iter: int) -> tuple[_Mixture, float, int, bool]:
        """EM at a fixed number of components until the log-likelihood gain is <= ``tol``.

        Every iteration is an E-step followed by an M-step; the stopping rule
        is checked after the E-step, and the final M-step turns the last
        responsibilities (left in ``dens`` / ``total``) into the returned
        parameters, so the returned means and covariances are exactly the
        weighted statistics of those responsibilities.

        Returns
        -------
        mixture : _Mixture
        log_likelihood : float
            Of the parameters that produced the last responsibilities.
        n_iter : int
        converged : bool
        """
        previous_ll = -np.inf
        converged = False
        n_iter = 0
        ll = -np.inf
        for n_iter in range(1, max_iter + 1):  # noqa: B007 (n_iter is returned)
            ll = self.e_step(mix)
            converged = ll - previous_ll <= tol
            mix = self.m_step(mix)
            if converged:
                break
            previous_ll = ll
        return mix, ll, n_iter, converged


def _posterior(mix: _Mixture, Xc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Responsibilities (n, K) and log-densities (n,) of new points under ``mix``
    (in blocks of ``_CHUNK`` points: memory stays bounded for any n)."""
    n = Xc.shape[0]
    resp = np.empty((n, mix.n_components))
    point_ll = np.empty(n)
    for sl in _blocks(n):
        em = _EM(Xc[sl], mix.n_components, 0.0)
        em.e_step(mix)
        resp[sl] = em.responsibilities().T
        point_ll[sl] = em.point_ll
    return resp, point_ll


def _merge_closest(mix: _Mixture) -> tuple[_Mixture, tuple[int, int], float]:
    """Merge the pair of components whose merge loses the least likelihood.

    Bouman's distance between components l and m, from their counts N, means
    and (regularised) covariances R:

    .. math::

        d(l, m) = \\tfrac{N_l + N_m}{2}\\log|R_{(l,m)}|
                  - \\tfrac{N_l}{2}\\log|R_l| - \\tfrac{N_m}{2}\\log|R_m|,

    with :math:`R_{(l,m)} = w_l R_l + w_m R_m + w_l w_m \\delta\\delta^T`,
    :math:`w = N / (N_l + N_m)`, :math:`\\delta = \\mu_l - \\mu_m`: the moment-matched
    merged Gaussian. All pairs are evaluated at once.
    """
    iu, ju = np.triu_indices(mix.n_components, 1)
    n1 = mix.counts[iu]
    n2 = mix.counts[ju]
    n12 = n1 + n2
    w1 = (n1 / n12)[:, None, None]
    w2 = (n2 / n12)[:, None, None]
    delta = mix.means[iu] - mix.means[ju]
    merged = (
        w1 * mix.covs[iu] + w2 * mix.covs[ju] + (w1 * w2) * (delta[:, :, None] * delta[:, None, :])
    )
    _, logdet = np.linalg.slogdet(merged)
    dist = 0.5 * (n12 * logdet) - n1 * mix.half_logdet[iu] - n2 * mix.half_logdet[ju]
    best = int(np.argmin(dist))
    a, b = int(iu[best]), int(ju[best])
    keep = np.ones(mix.n_components, dtype=bool)
    keep[b] = False
    counts = mix.counts.copy()
    means = mix.means.copy()
    covs = mix.covs.copy()
    counts[a] = n12[best]
    means[a] = (n1[best] * mix.means[a] + n2[best] * mix.means[b]) / n12[best]
    covs[a] = merged[best]
    return _Mixture(counts[keep], means[keep], covs[keep]), (a, b), float(dist[best])


def _mahalanobis_sq(X: np.ndarray, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
    """Squared Mahalanobis distance of every point to every Gaussian, shape (n_samples, K).

    ``(x - mu_k)^T Sigma_k^-1 (x - mu_k)`` as one matrix product per block of points
    with the design matrix of :func:`_design` (a quadratic form in ``x``), on points
    centred at the mean of the means so that the expansion does not cancel; clipped
    at 0 (rounding). Memory: (K, block) and (M*M + M + 1, block) per block.
    """
    k, m = means.shape
    centre = means.mean(axis=0)
    mu = means - centre
    inv_chol = np.linalg.inv(np.linalg.cholesky(covs))  # (K, M, M)
    prec = np.matmul(inv_chol.transpose(0, 2, 1), inv_chol)
    prec_mu = np.matmul(prec, mu[:, :, None])[:, :, 0]
    coef = np.empty((k, m * m + m + 1))
    coef[:, : m * m] = prec.reshape(k, m * m)
    coef[:, m * m : m * m + m] = -2.0 * prec_mu
    coef[:, -1] = (mu * prec_mu).sum(axis=1)
    out = np.empty((X.shape[0], k))
    for sl in _blocks(X.shape[0]):
        out[sl] = (coef @ _design(X[sl] - centre)).T
    return np.maximum(out, 0.0, out=out)


def _weighted_covariances(Xc: np.ndarray, resp: np.ndarray) -> tuple[np.ndarray, ...]:
    """Counts, means and unregularised covariances of weighted points (two-pass).

    ``resp`` has shape (n_samples, K). Two passes (centre, then accumulate) keep
    the result positive semi-definite up to rounding even for exactly coplanar
    or collinear components. The second pass runs over blocks of points, so its
    (K, block, M) temporaries stay small for any number of points.
    """
    counts = resp.sum(axis=0)
    safe = np.maximum(counts, _TINY)
    means = (resp.T @ Xc) / safe[:, None]
    k, m = means.shape
    covs = np.zeros((k, m, m))
    for sl in _blocks(Xc.shape[0]):
        diff = Xc[None, sl, :] - means[:, None, :]  # (K, block, M)
        weighted = diff * resp[sl].T[:, :, None]
        covs += np.matmul(weighted.transpose(0, 2, 1), diff)
    covs /= safe[:, None, None]
    covs = 0.5 * (covs + covs.transpose(0, 2, 1))
    return counts, means, covs


class MDLGaussianMixture:
    """Gaussian mixture whose order is chosen by Bouman's agglomerative MDL.

    Parameters
    ----------
    k0 : int, default 20
        Initial number of components. Capped at :func:`max_components` so that
        the parameter count stays under half the data (``L(K0) <= (N M - Lc - 1)/2``);
        the value used is ``k0_``.
    min_components : int, default 1
        Smallest number of components tried in the merge-down.
    max_iter : int, default 300
        Most EM iterations at each number of components.
    tol : float or None, default None
        Stop EM when one iteration gains at most ``tol`` nats of total
        log-likelihood. ``None`` is Bouman's rule
        :math:`\\epsilon = 0.01\\,(1 + M + M(M+1)/2)\\log(NM)` (CLUSTER's
        ``epsilon``: one fiftieth of the MDL price ``Lc log(NM) / 2`` of one
        component), e.g. 0.87 nats for 2,000 points in 3-D.
    reg_covar : float, default 1e-5
        Added to every covariance diagonal during EM, *relative to the mean
        variance of the data* (Bouman's ``Rmin = mean(diag(cov(X))) / 1e5``), so
        the result does not depend on the unit of length. It keeps EM alive on
        collinear or coplanar data; ``covariances_`` are reported without it.
    init : {"index", "kmeans++"}, default "index"
        ``"index"`` is Bouman's deterministic start: means at the points with
        indices ``floor(k (N - 1) / (K0 - 1))``, spread along the recording (time
        order for a tracker trace). ``"kmeans++"`` draws the means by k-means++
        seeding with ``random_state``. Both start every component with the
        sample covariance of all points and equal weights.
    random_state : int or None, default 0
        Seed of the k-means++ start and of the subset drawn when there are more
        than ``max_samples`` points.
    max_samples : int or None, default 5000
        EM and the MDL order selection run on at most this many points: a seeded
        random subset, kept in its original order. Every point then gets its
        responsibilities from one E-step, and ``means_``, ``covariances_`` and
        ``weights_`` are the weighted statistics of all points, so the cost beyond
        the subset is linear in N (a few passes over the data). ``None`` fits
        every point (the cost of EM then grows faster than N: more points per
        iteration and, with Bouman's absolute tolerance, more iterations).

    Attributes
    ----------
    n_components_ : int
        K of minimum MDL.
    k0_ : int
        K0 actually used (after the cap).
    means_ : ndarray, shape (n_components_, n_features)
    covariances_ : ndarray, shape (n_components_, n_features, n_features)
        Responsibility-weighted sample covariances **without** regularisation:
        exactly ``sum_n r_nk (x_n - mu_k)(x_n - mu_k)^T / sum_n r_nk`` with
        ``r = responsibilities_``. Use these for shape features.
    covariances_reg_ : ndarray, shape (n_components_, n_features, n_features)
        ``covariances_ + reg_covar_ * I``: the model used by ``predict``,
        ``predict_proba`` and ``score_samples``.
    weights_ : ndarray, shape (n_components_,)
    responsibilities_ : ndarray, shape (n_samples, n_components_)
        Posterior membership of each training point (final E-step).
    labels_ : ndarray of int, shape (n_samples,)
        ``argmax`` of ``responsibilities_``.
    log_likelihood_ : float
        Total log-likelihood (nats) at ``n_components_``, as entered into the MDL.
    mdl_ : float
        Minimum MDL.
    mdl_path_ : list of (int, float)
        ``(K, MDL(K))`` from ``k0_`` down to ``min_components``.
    merges_ : list of (int, int)
        Indices of the components merged at each step (before renumbering).
    n_iter_ : int
        EM iterations over the whole merge-down.
    converged_ : bool
        Whether EM met the stopping rule at every K.
    reg_covar_ : float
        The absolute regularisation added (data units squared).
    tol_ : float
        The stopping threshold used (nats).
    n_features_in_ : int
    offset_ : ndarray, shape (n_features,)
        Mean of the training points; EM runs on centred data.
    fit_index_ : ndarray of int or None
        Indices of the points EM and the MDL saw (sorted), or None when it saw all.

    Notes
    -----
    On traces of curved surfaces the MDL choice over-segments (several
    Gaussians per cylinder, up to about nine per sphere); merging components
    into whole primitives is the job of :mod:`pointshape.primitives`.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = np.vstack([rng.normal(c, 0.1, (200, 3)) for c in ([0, 0, 0], [3, 0, 0], [0, 3, 0])])
    >>> gmm = MDLGaussianMixture(random_state=0).fit(X)
    >>> gmm.n_components_
    3
    """

    _param_names = (
        "k0",
        "min_components",
        "max_iter",
        "tol",
        "reg_covar",
        "init",
        "random_state",
        "max_samples",
    )

    def __init__(
        self,
        k0: int = 20,
        min_components: int = 1,
        max_iter: int = 300,
        tol: float | None = None,
        reg_covar: float = 1e-5,
        init: str = "index",
        random_state: int | None = 0,
        max_samples: int | None = 5000,
    ) -> None:
        self.k0 = k0
        self.min_components = min_components
        self.max_iter = max_iter
        self.tol = tol
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state
        self.max_samples = max_samples

    # -- scikit-learn protocol (without importing scikit-learn: it costs ~2 s) --
    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Constructor parameters, as scikit-learn's ``clone`` expects."""
        return {name: getattr(self, name) for name in self._param_names}

    def set_params(self, **params: Any) -> MDLGaussianMixture:
        """Set constructor parameters; returns ``self``."""
        for name, value in params.items():
            if name not in self._param_names:
                raise InputError(
                    f"Unknown parameter {name!r} for MDLGaussianMixture; "
                    f"expected one of {', '.join(self._param_names)}"
                )
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={getattr(self, k)!r}" for k in self._param_names)
        return f"MDLGaussianMixture({args})"

    # -- fitting ---------------------------------------------------------------
    def _validate_params(self) -> tuple[int, int, int]:
        k0 = _check_int(self.k0, "k0", 1)
        kmin = _check_int(self.min_components, "min_components", 1)
        max_iter = _check_int(self.max_iter, "max_iter", 1)
        if kmin > k0:
            raise InputError(f"Expected min_components <= k0, got min_components={kmin}, k0={k0}")
        if not (np.isfinite(self.reg_covar) and self.reg_covar > 0):
            raise InputError(f"Expected reg_covar > 0, got {self.reg_covar!r}")
        if self.tol is not None and not (np.isfinite(self.tol) and self.tol >= 0):
            raise InputError(f"Expected tol >= 0 or None, got {self.tol!r}")
        if self.init not in ("index", "kmeans++"):
            raise InputError(f"Expected init 'index' or 'kmeans++', got {self.init!r}")
        if self.max_samples is not None:
            _check_int(self.max_samples, "max_samples", 10)
        return k0, kmin, max_iter

    def _initial_means(self, Xc: np.ndarray, k: int) -> np.ndarray:
        n = Xc.shape[0]
        if self.init == "index":
            if k == 1:
                return Xc[:1].copy()
            idx = np.floor(np.arange(k) * (n - 1) / (k - 1)).astype(np.intp)
            return Xc[idx].copy()
        # k-means++ seeding (D^2 sampling), written here so that fitting does not
        # import scikit-learn; only the seeding is used, no Lloyd iterations.
        rng = np.random.default_rng(self.random_state)
        centres = np.empty((k, Xc.shape[1]))
        centres[0] = Xc[rng.integers(n)]
        d2 = ((Xc - centres[0]) ** 2).sum(axis=1)
        for j in range(1, k):
            total = d2.sum()
            if total <= 0:
                centres[j] = Xc[rng.integers(n)]
            else:
                centres[j] = Xc[rng.choice(n, p=d2 / total)]
            d2 = np.minimum(d2, ((Xc - centres[j]) ** 2).sum(axis=1))
        return centres

    def fit(self, X: Any, y: Any = None) -> MDLGaussianMixture:
        """Fit mixtures from ``k0_`` components down to ``min_components``; keep min MDL.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
            Points (any unit; the result is unit-independent).
        y : ignored

        Returns
        -------
        self : MDLGaussianMixture

        Raises
        ------
        InputError
            Too few points for ``min_components`` ("Expected at least 10 points
            for 1 component in 3-D, got 4"), NaN/inf, all points identical, or
            invalid parameters.
        """
        k0, kmin, max_iter = self._validate_params()
        X = _check_data(X)
        # BLAS threads on matrices of a few thousand entries cost more in hand-offs than
        # they gain (up to 12x slower per EM iteration on 2 loaded cores): one thread
        with _blas_controller().limit(limits=1, user_api="blas"):
            return self._fit(X, k0, kmin, max_iter)

    def _fit(self, X: np.ndarray, k0: int, kmin: int, max_iter: int) -> MDLGaussianMixture:
        n_all, m = X.shape
        fit_index = None
        if self.max_samples is not None and n_all > self.max_samples:
            rng = np.random.default_rng(self.random_state)
            fit_index = np.sort(rng.choice(n_all, int(self.max_samples), replace=False))
        n = n_all if fit_index is None else len(fit_index)
        k_cap = max_components(n, m)
        if k_cap < kmin:
            need = min_samples_for(kmin, m)
            plural = "component" if kmin == 1 else "components"
            raise InputError(
                f"Expected at least {need} points for {kmin} {plural} in {m}-D, got {n}"
            )
        k_start = min(k0, k_cap)

        self.offset_ = X.mean(axis=0)
        Xc_all = X - self.offset_
        Xc = Xc_all if fit_index is None else Xc_all[fit_index]
        variances = (Xc**2).mean(axis=0)
        mean_var = float(variances.mean())
        scale = float(np.abs(X).max())
        # spread below ~1e-12 of the coordinates' magnitude is rounding noise
        if not mean_var > (1e-12 * max(scale, 1e-300)) ** 2:
            raise InputError(
                f"All {n} points are identical (spread {np.sqrt(mean_var):.3g}); "
                "a Gaussian mixture needs points that spread"
            )
        reg = float(self.reg_covar) * mean_var
        tol = (
            0.01 * _params_per_component(m) * float(np.log(n * m))
            if self.tol is None
            else float(self.tol)
        )
        em = _EM(Xc, k_start, reg)

        cov_all = (Xc.T @ Xc) / n + reg * np.eye(m)
        mix = _Mixture(
            np.full(k_start, n / k_start),
            self._initial_means(Xc, k_start),
            np.repeat(cov_all[None], k_start, axis=0),
        )

        path: list[tuple[int, float]] = []
        merges: list[tuple[int, int]] = []
        best: tuple[float, np.ndarray, float] | None = None
        total_iter = 0
        all_converged = True
        for k in range(k_start, kmin - 1, -1):
            mix, ll, n_iter, converged = em.run(mix, tol, max_iter)
            total_iter += n_iter
            all_converged &= converged
            mdl = mdl_criterion(ll, k, n, m)
            path.append((k, mdl))
            if best is None or mdl < best[0]:
                best = (mdl, em.responsibilities() if fit_index is None else None, ll, mix)
            if k > kmin:
                mix, pair, _ = _merge_closest(mix)
                merges.append(pair)

        mdl, resp, ll, best_mix = best  # type: ignore[misc]
        if fit_index is None:
            resp = np.ascontiguousarray(resp.T)  # (n, K)
        else:  # every point's responsibilities under the mixture fitted to the subset
            resp, _ = _posterior(best_mix, Xc_all)
        counts, means, covs = _weighted_covariances(Xc_all, resp)
        self.n_features_in_ = m
        self.k0_ = k_start
        self.n_components_ = resp.shape[1]
        self.reg_covar_ = reg
        self.tol_ = tol
        self.weights_ = counts / counts.sum()
        self.means_ = means + self.offset_
        self.covariances_ = covs
        self.covariances_reg_ = covs + reg * np.eye(m)
        self.responsibilities_ = resp
        self.labels_ = np.argmax(resp, axis=1)
        self.fit_index_ = fit_index
        self.log_likelihood_ = ll
        self.mdl_ = mdl
        self.mdl_path_ = path
        self.merges_ = merges
        self.n_iter_ = total_iter
        self.converged_ = bool(all_converged)
        self._model = _Mixture(counts, means, self.covariances_reg_)
        return self

    def fit_predict(self, X: Any, y: Any = None) -> np.ndarray:
        """Fit and return ``labels_``, shape (n_samples,)."""
        return self.fit(X).labels_

    # -- using the fitted mixture ----------------------------------------------
    def _check_fitted_data(self, X: Any) -> np.ndarray:
        if not hasattr(self, "_model"):
            raise InputError("This MDLGaussianMixture is not fitted yet; call fit(X) first")
        X = _check_data(X)
        if X.shape[1] != self.n_features_in_:
            raise InputError(
                f"Expected X with {self.n_features_in_} features (as in fit), got shape {X.shape}"
            )
        return X

    def _e_step_on(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        X = self._check_fitted_data(X)
        if X.shape[0] == 0:
            return np.empty((0, self.n_components_)), np.empty(0)
        return _posterior(self._model, X - self.offset_)

    def predict_proba(self, X: Any) -> np.ndarray:
        """Posterior membership of each point, shape (n_samples, n_components_)."""
        return self._e_step_on(X)[0]

    def predict(self, X: Any) -> np.ndarray:
        """Most probable component of each point, shape (n_samples,)."""
        return np.argmax(self.predict_proba(X), axis=1)

    def score_samples(self, X: Any) -> np.ndarray:
        """Log-density of the mixture at each point (nats), shape (n_samples,)."""
        return self._e_step_on(X)[1]

    def score(self, X: Any, y: Any = None) -> float:
        """Mean log-density per point (nats), as scikit-learn's ``GaussianMixture.score``."""
        return float(np.mean(self.score_samples(X)))

    def mahalanobis_sq(self, X: Any) -> np.ndarray:
        """Squared Mahalanobis distance of each point to each component, shape (n, K).

        Uses ``covariances_reg_``.
        """
        X = self._check_fitted_data(X)
        return _mahalanobis_sq(X - self.offset_, self._model.means, self._model.covs)
