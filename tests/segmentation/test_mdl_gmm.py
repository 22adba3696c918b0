"""Tests of pointshape.segmentation.mdl_gmm (Bouman's agglomerative MDL Gaussian mixture)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from pointshape.errors import InputError
from pointshape.segmentation import (
    MDLGaussianMixture,
    max_components,
    mdl_criterion,
    min_samples_for,
    n_mixture_parameters,
)
from pointshape.segmentation.mdl_gmm import _merge_closest, _Mixture

# Tolerances in one place.
ATOL_COV = 1e-12  # weighted covariance identity (data of unit scale)
MDL_MATCH = 2.0  # nats: agglomerative MDL vs brute force (Bouman's tol is ~0.6 nats here)
CENTRES_3 = np.array([[0.0, 0, 0], [6, 0, 0], [0, 6, 0]])
CENTRES_5 = np.array([[0.0, 0, 0], [6, 0, 0], [0, 6, 0], [0, 0, 6], [6, 6, 6]])


def blobs(centres, n_per=150, seed=0, shuffle=True):
    """Well-separated anisotropic Gaussian blobs with known labels."""
    rng = np.random.default_rng(seed)
    parts, labels = [], []
    for i, c in enumerate(centres):
        A = rng.normal(size=(len(c), len(c))) * 0.3
        parts.append(c + rng.normal(size=(n_per, len(c))) @ A)
        labels.append(np.full(n_per, i))
    X, y = np.vstack(parts), np.concatenate(labels)
    if shuffle:
        p = rng.permutation(len(X))
        X, y = X[p], y[p]
    return X, y


def same_partition(a, b):
    """True when two labelings are equal up to renaming of the labels."""
    pairs = set(zip(a.tolist(), b.tolist(), strict=True))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


# -- smoke and shapes ------------------------------------------------------------------


def test_smoke_fit_returns_self():
    X, _ = blobs(CENTRES_3)
    gmm = MDLGaussianMixture()
    assert gmm.fit(X) is gmm
    assert gmm.n_components_ == 3
    assert gmm.converged_


def test_shapes_and_normalisation():
    X, _ = blobs(CENTRES_3, n_per=100)
    gmm = MDLGaussianMixture().fit(X)
    n, k = len(X), gmm.n_components_
    assert gmm.labels_.shape == (n,)
    assert gmm.responsibilities_.shape == (n, k)
    assert gmm.means_.shape == (k, 3)
    assert gmm.covariances_.shape == (k, 3, 3)
    assert gmm.covariances_reg_.shape == (k, 3, 3)
    assert gmm.weights_.shape == (k,)
    np.testing.assert_allclose(gmm.responsibilities_.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(gmm.weights_.sum(), 1.0, atol=1e-12)
    np.testing.assert_allclose(gmm.covariances_, gmm.covariances_.transpose(0, 2, 1))
    assert gmm.predict_proba(X[:7]).shape == (7, k)
    assert gmm.predict(X[:7]).shape == (7,)
    assert gmm.score_samples(X[:7]).shape == (7,)
    assert gmm.predict_proba(np.empty((0, 3))).shape == (0, k)
    assert gmm.mahalanobis_sq(X[:5]).shape == (5, k)


def test_works_in_other_dimensions():
    X, y = blobs(np.array([[0.0, 0], [5, 0], [0, 5], [5, 5]]), n_per=120)
    gmm = MDLGaussianMixture().fit(X)
    assert gmm.n_components_ == 4
    assert same_partition(gmm.labels_, y)
    rng = np.random.default_rng(0)
    X1 = np.r_[rng.normal(0, 1, 300), rng.normal(20, 1, 300)]
    assert MDLGaussianMixture().fit(X1[:, None]).n_components_ == 2


# -- bad input ---------------------------------------------------------------------------


def test_too_few_points_names_the_numbers():
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="at least 10 points for 1 component in 3-D, got 4"):
        MDLGaussianMixture().fit(rng.random((4, 3)))
    with pytest.raises(InputError, match="at least 17 points for 2 components in 3-D, got 15"):
        MDLGaussianMixture(min_components=2).fit(rng.random((15, 3)))


def test_nan_and_inf_rejected():
    X = np.random.default_rng(0).random((50, 3))
    X[17, 1] = np.nan
    with pytest.raises(InputError, match=r"NaN or inf in 1 rows \(first: row 17\)"):
        MDLGaussianMixture().fit(X)
    X[17, 1] = np.inf
    with pytest.raises(InputError, match="NaN or inf"):
        MDLGaussianMixture().fit(X)


def test_identical_points_rejected():
    with pytest.raises(InputError, match="All 60 points are identical"):
        MDLGaussianMixture().fit(np.tile([0.1, 0.2, 0.3], (60, 1)))


@pytest.mark.parametrize(
    "X, match",
    [
        (np.zeros(30), r"shape \(n_samples, n_features\), got shape \(30,\)"),
        (np.zeros((3, 4, 5)), "got shape"),
        ("points", "numeric array"),
    ],
)
def test_bad_shapes_rejected(X, match):
    with pytest.raises(InputError, match=match):
        MDLGaussianMixture().fit(X)


@pytest.mark.parametrize(
    "params, match",
    [
        ({"k0": 0}, "k0 >= 1"),
        ({"k0": 2.5}, "k0 to be an integer"),
        ({"min_components": 5, "k0": 3}, "min_components <= k0"),
        ({"reg_covar": 0.0}, "reg_covar > 0"),
        ({"tol": -1.0}, "tol >= 0"),
        ({"init": "random"}, "init 'index' or 'kmeans\\+\\+'"),
        ({"max_iter": 0}, "max_iter >= 1"),
        ({"max_samples": 5}, "max_samples >= 10"),
        ({"max_samples": 100.5}, "max_samples to be an integer"),
    ],
)
def test_bad_parameters_rejected(params, match):
    X, _ = blobs(CENTRES_3, n_per=40)
    with pytest.raises(InputError, match=match):
        MDLGaussianMixture(**params).fit(X)


def test_unfitted_and_wrong_features():
    with pytest.raises(InputError, match="not fitted"):
        MDLGaussianMixture().predict(np.zeros((3, 3)))
    gmm = MDLGaussianMixture().fit(blobs(CENTRES_3, n_per=40)[0])
    with pytest.raises(InputError, match="Expected X with 3 features"):
        gmm.predict(np.zeros((3, 2)))
    with pytest.raises(InputError, match="Unknown parameter 'k'"):
        gmm.set_params(k=3)


# -- degenerate data: the regularisation keeps EM alive, covariances_ stay unregularised ---


def test_collinear_points_do_not_crash():
    t = np.linspace(0.0, 1.0, 300)[:, None]
    X = 0.05 + t * np.array([1.0, 2.0, 3.0])
    gmm = MDLGaussianMixture().fit(X)
    assert np.isfinite(gmm.mdl_)
    assert np.all(np.isfinite(gmm.covariances_))
    # the data have no spread off the line: the unregularised covariances are rank 1
    eig = np.linalg.eigvalsh(gmm.covariances_)
    assert np.all(np.abs(eig[:, :2]) <= 1e-12 * eig[:, 2:])
    assert np.all(np.linalg.eigvalsh(gmm.covariances_reg_) > 0)


def test_coplanar_points_do_not_crash():
    rng = np.random.default_rng(3)
    uv = rng.random((500, 2))
    X = np.c_[uv, np.zeros(500)] @ np.linalg.qr(rng.normal(size=(3, 3)))[0].T
    gmm = MDLGaussianMixture().fit(X)
    assert gmm.n_components_ >= 1
    eig = np.linalg.eigvalsh(gmm.covariances_)
    assert np.all(np.abs(eig[:, 0]) <= 1e-12 * eig[:, 2])
    np.testing.assert_allclose(
        gmm.covariances_reg_ - gmm.covariances_,
        np.broadcast_to(gmm.reg_covar_ * np.eye(3), gmm.covariances_.shape),
        atol=1e-18,
    )


def test_two_repeated_points_do_not_crash():
    X = np.repeat(np.array([[0.0, 0, 0], [1.0, 1, 1]]), 40, axis=0)
    gmm = MDLGaussianMixture().fit(X)
    assert gmm.n_components_ == 2
    assert np.isfinite(gmm.score(X))


# -- numbers against known answers --------------------------------------------------------


def test_parameter_count_and_cap():
    assert n_mixture_parameters(1, 3) == 9
    assert n_mixture_parameters(20, 3) == 199
    assert n_mixture_parameters(3, 2) == 17  # K (1 + 2 + 3) - 1
    assert max_components(2000, 3) == 299
    assert max_components(137, 3) == 20
    assert max_components(136, 3) == 19
    assert min_samples_for(1, 3) == 10
    assert min_samples_for(20, 3) == 137
    X = np.random.default_rng(0).normal(size=(60, 3))
    gmm = MDLGaussianMixture(k0=20).fit(X)
    assert gmm.k0_ == max_components(60, 3) == 8
    # the cap keeps the parameter count under half the data
    assert n_mixture_parameters(gmm.k0_, 3) < 60 * 3 / 2


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 6))
def test_cap_and_minimum_are_consistent(k, m):
    n = min_samples_for(k, m)
    assert max_components(n, m) >= k
    assert max_components(n - 1, m) < k
    assert n_mixture_parameters(max_components(n, m), m) < n * m / 2


def test_mdl_criterion_formula():
    # -log L + 1/2 L log(N M) with L = 10 K - 1 in 3-D
    assert mdl_criterion(-100.0, 2, 500, 3) == pytest.approx(100.0 + 0.5 * 19 * np.log(1500))


def test_single_component_is_the_sample_gaussian():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(400, 3)) @ np.array([[2.0, 0, 0], [0.5, 1, 0], [0, 0, 0.2]])
    gmm = MDLGaussianMixture(k0=1).fit(X)
    mu = X.mean(axis=0)
    cov = (X - mu).T @ (X - mu) / len(X)
    np.testing.assert_allclose(gmm.means_[0], mu, atol=1e-12)
    np.testing.assert_allclose(gmm.covariances_[0], cov, atol=1e-12)
    reg = 1e-5 * np.mean(np.diag(cov))
    assert gmm.reg_covar_ == pytest.approx(reg)
    ll = multivariate_normal(mu, cov + reg * np.eye(3)).logpdf(X).sum()
    assert gmm.log_likelihood_ == pytest.approx(ll, rel=1e-10)
    assert gmm.mdl_ == pytest.approx(-ll + 0.5 * 9 * np.log(1200), rel=1e-10)
    assert gmm.tol_ == pytest.approx(0.01 * 10 * np.log(1200))


def test_score_samples_match_scipy():
    X, _ = blobs(CENTRES_3, n_per=80)
    gmm = MDLGaussianMixture().fit(X)
    Y = np.r_[X[:20], [[1e4, -3e4, 5e3]]]  # includes a point far from every component
    logs = np.stack(
        [
            np.log(w) + multivariate_normal(mu, c).logpdf(Y)
            for w, mu, c in zip(gmm.weights_, gmm.means_, gmm.covariances_reg_, strict=True)
        ],
        axis=1,
    )
    np.testing.assert_allclose(gmm.score_samples(Y), logsumexp(logs, axis=1), rtol=1e-9)
    expected = np.exp(logs - logsumexp(logs, axis=1, keepdims=True))
    proba = gmm.predict_proba(Y)
    assert np.all(np.isfinite(proba))
    np.testing.assert_allclose(proba, expected, atol=1e-9)
    d2 = np.stack(
        [
            np.einsum("ni,ij,nj->n", Y - mu, np.linalg.inv(c), Y - mu)
            for mu, c in zip(gmm.means_, gmm.covariances_reg_, strict=True)
        ],
        axis=1,
    )
    np.testing.assert_allclose(gmm.mahalanobis_sq(Y), d2, rtol=1e-8)


def test_unregularised_covariances_are_weighted_sample_covariances():
    rng = np.random.default_rng(2)
    X = np.r_[rng.normal(0, 1, (200, 3)), rng.normal(2.5, 0.5, (200, 3))]
    gmm = MDLGaussianMixture().fit(X)
    r = gmm.responsibilities_
    nk = r.sum(axis=0)
    mu = (r.T @ X) / nk[:, None]
    np.testing.assert_allclose(gmm.means_, mu, atol=ATOL_COV)
    for k in range(gmm.n_components_):
        d = X - mu[k]
        cov = (r[:, k, None] * d).T @ d / nk[k]
        np.testing.assert_allclose(gmm.covariances_[k], cov, atol=ATOL_COV)
    np.testing.assert_allclose(gmm.weights_, nk / len(X), atol=1e-12)
    np.testing.assert_array_equal(gmm.labels_, np.argmax(r, axis=1))


def test_merge_distance_and_moments():
    # two components: the merged Gaussian is the moment-matched one and the distance
    # is Bouman's N/2 log|R_merged| - sum N_i/2 log|R_i|
    counts = np.array([30.0, 70.0])
    means = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    covs = np.array([np.eye(3) * 0.1, np.diag([0.2, 0.1, 0.3])])
    merged, pair, dist = _merge_closest(_Mixture(counts, means, covs))
    assert pair == (0, 1)
    w = counts / counts.sum()
    mu = w @ means
    R = sum(w[i] * (covs[i] + np.outer(means[i] - mu, means[i] - mu)) for i in range(2))
    np.testing.assert_allclose(merged.means[0], mu)
    np.testing.assert_allclose(merged.covs[0], R)
    assert merged.counts[0] == pytest.approx(100.0)
    expected = 0.5 * (
        100 * np.linalg.slogdet(R)[1]
        - 30 * np.linalg.slogdet(covs[0])[1]
        - 70 * np.linalg.slogdet(covs[1])[1]
    )
    assert dist == pytest.approx(expected, rel=1e-12)


def test_merge_picks_the_closest_pair():
    means = np.array([[0.0, 0, 0], [10.0, 0, 0], [10.2, 0, 0]])
    covs = np.repeat(np.eye(3)[None] * 0.1, 3, axis=0)
    _, pair, _ = _merge_closest(_Mixture(np.array([50.0, 50, 50]), means, covs))
    assert pair == (1, 2)


# -- order selection ----------------------------------------------------------------------


@pytest.mark.parametrize("centres", [CENTRES_3, CENTRES_5], ids=["3 blobs", "5 blobs"])
@pytest.mark.parametrize("shuffle", [True, False], ids=["shuffled", "ordered"])
@pytest.mark.parametrize("init", ["index", "kmeans++"])
def test_right_number_of_blobs(centres, shuffle, init):
    for seed in range(3):
        X, y = blobs(centres, seed=seed, shuffle=shuffle)
        gmm = MDLGaussianMixture(init=init, random_state=seed).fit(X)
        assert gmm.n_components_ == len(centres), (seed, gmm.mdl_path_)
        assert same_partition(gmm.labels_, y)


def brute_force_mdl(X, k_max, n_inits=5):
    """min over K and over k-means++ starts of MDL(K), each EM run at fixed K to tight tol."""
    best = {}
    for k in range(1, k_max + 1):
        best[k] = min(
            MDLGaussianMixture(k0=k, min_components=k, init="kmeans++", random_state=s, tol=1e-6)
            .fit(X)
            .mdl_
            for s in range(n_inits)
        )
    k_best = min(best, key=best.get)
    return k_best, best


@pytest.mark.parametrize(
    "centres, n_per",
    [
        (CENTRES_3[:2], 60),
        (CENTRES_3, 50),
        (np.array([[0.0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 0]]), 40),
    ],
)
def test_equal_to_brute_force_mdl(centres, n_per):
    X, _ = blobs(centres, n_per=n_per, seed=7)
    gmm = MDLGaussianMixture(k0=8).fit(X)
    k_best, best = brute_force_mdl(X, 6)
    assert gmm.n_components_ == k_best
    assert gmm.mdl_ == pytest.approx(best[k_best], abs=MDL_MATCH)
    # and at every K the merge-down is not worse than the brute force by more than tol
    for k, mdl in gmm.mdl_path_:
        if k <= 6:
            assert mdl <= best[k] + MDL_MATCH + 0.02 * abs(best[k]), k


def test_mdl_path_bookkeeping():
    X, _ = blobs(CENTRES_5, n_per=60)
    gmm = MDLGaussianMixture(k0=12, min_components=2).fit(X)
    ks = [k for k, _ in gmm.mdl_path_]
    assert ks == list(range(12, 1, -1))
    assert len(gmm.merges_) == len(ks) - 1
    assert all(a < b for a, b in gmm.merges_)
    mdls = dict(gmm.mdl_path_)
    assert gmm.mdl_ == min(mdls.values())
    assert gmm.n_components_ == min(mdls, key=mdls.get)
    assert gmm.mdl_ == pytest.approx(
        mdl_criterion(gmm.log_likelihood_, gmm.n_components_, len(X), 3)
    )
    # the likelihood part of the MDL can only fall when components are merged away
    # (more components fit at least as well), up to the EM stopping tolerance
    penalty = {k: 0.5 * n_mixture_parameters(k, 3) * np.log(len(X) * 3) for k in ks}
    lls = [penalty[k] - mdl for k, mdl in gmm.mdl_path_]
    assert all(b <= a + 10 * gmm.tol_ for a, b in zip(lls, lls[1:], strict=False))
    assert gmm.n_iter_ >= 2 * len(ks)


def test_reproducible():
    X, _ = blobs(CENTRES_5, n_per=80, seed=4)
    a = MDLGaussianMixture().fit(X)
    b = MDLGaussianMixture().fit(X)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    assert a.mdl_path_ == b.mdl_path_
    c = MDLGaussianMixture(init="kmeans++", random_state=11).fit(X)
    d = MDLGaussianMixture(init="kmeans++", random_state=11).fit(X)
    assert c.mdl_path_ == d.mdl_path_
    np.testing.assert_array_equal(c.means_, d.means_)


def test_unit_invariance():
    # metres vs millimetres with an offset: same partition, covariances scale by 1e6
    X, _ = blobs(CENTRES_3, n_per=80)
    a = MDLGaussianMixture().fit(X)
    b = MDLGaussianMixture().fit(X * 1000.0 + 5000.0)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_allclose(b.covariances_, a.covariances_ * 1e6, rtol=1e-6)
    np.testing.assert_allclose(b.means_, a.means_ * 1000.0 + 5000.0, rtol=1e-9)


def test_predict_agrees_with_labels():
    X, _ = blobs(CENTRES_5, n_per=80)
    gmm = MDLGaussianMixture().fit(X)
    assert np.mean(gmm.predict(X) == gmm.labels_) > 0.99
    assert gmm.score(X) == pytest.approx(gmm.log_likelihood_ / len(X), rel=1e-3)


def test_get_params_roundtrip_and_clone():
    from sklearn.base import clone

    gmm = MDLGaussianMixture(k0=7, init="kmeans++", random_state=3)
    twin = clone(gmm)
    assert twin.get_params() == gmm.get_params()
    assert twin is not gmm
    assert "k0=7" in repr(gmm)


def test_surface_trace_over_segments(trace):
    # DESIGN.md: MDL over-segments surface traces -- a cylinder trace becomes several
    # Gaussians, each a thin patch (smallest eigenvalue far below the largest).
    X, is_outlier, _ = trace
    gmm = MDLGaussianMixture().fit(X[~is_outlier])
    assert gmm.n_components_ >= 4
    eig = np.linalg.eigvalsh(gmm.covariances_)
    heavy = gmm.weights_ > 0.03
    assert np.median(eig[heavy, 0] / eig[heavy, 2]) < 0.1


# -- large point sets: EM on a subset, every point's statistics (issue 11) -----------------


def test_subset_fit_gives_every_point_its_statistics():
    X, y = blobs(CENTRES_3, n_per=4000, seed=4)
    gmm = MDLGaussianMixture(max_samples=1500).fit(X)
    assert gmm.fit_index_.shape == (1500,) and np.all(np.diff(gmm.fit_index_) > 0)
    assert gmm.n_components_ == 3 and same_partition(gmm.labels_, y)
    r = gmm.responsibilities_
    assert r.shape == (len(X), 3)
    np.testing.assert_allclose(r.sum(axis=1), 1.0, atol=1e-12)
    # means, weights and covariances are the weighted statistics of ALL points
    counts = r.sum(axis=0)
    means = (r.T @ X) / counts[:, None]
    np.testing.assert_allclose(gmm.means_, means, atol=1e-10)
    np.testing.assert_allclose(gmm.weights_, counts / len(X), atol=1e-12)
    for k in range(3):
        d = X - means[k]
        cov = (r[:, k, None] * d).T @ d / counts[k]
        np.testing.assert_allclose(gmm.covariances_[k], cov, atol=1e-10)
    np.testing.assert_array_equal(gmm.predict(X), gmm.labels_)


def test_subset_only_above_max_samples():
    X, _ = blobs(CENTRES_3, n_per=300)
    a = MDLGaussianMixture(max_samples=900).fit(X)
    b = MDLGaussianMixture(max_samples=None).fit(X)
    assert a.fit_index_ is None and b.fit_index_ is None
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_allclose(a.covariances_, b.covariances_, atol=1e-14)


def test_mahalanobis_in_blocks_matches_direct_solve():
    from pointshape.segmentation import mdl_gmm

    rng = np.random.default_rng(5)
    X = 0.4 + 1e-3 * rng.normal(size=(70_000, 3))  # more than one block, far from 0
    means = X[:4] + 1e-4
    A = 1e-4 * rng.normal(size=(4, 3, 3))
    covs = A @ A.transpose(0, 2, 1) + 1e-10 * np.eye(3)
    d2 = mdl_gmm._mahalanobis_sq(X, means, covs)
    L = np.linalg.cholesky(covs)
    for k in range(4):
        sol = np.linalg.solve(L[k], (X - means[k]).T)
        np.testing.assert_allclose(d2[:, k], (sol * sol).sum(axis=0), rtol=1e-8, atol=1e-8)
