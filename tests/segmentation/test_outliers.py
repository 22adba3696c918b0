"""Tests of pointshape.segmentation.outliers on traces with known outliers."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.segmentation import MDLGaussianMixture, component_density, mixture_outliers

# Tolerances in one place (measured over seeds 0-9: recall >= 0.963, false positives
# <= 1.2%; the false positives are path samples within 5 mm of the surface).
MIN_RECALL = 0.93
MAX_FALSE_POSITIVE = 0.02
MIN_PATH_RECALL = 0.95


@pytest.fixture(scope="module")
def fitted_traces(make_trace):
    out = []
    for seed in range(3):
        X, is_outlier, kind = make_trace(seed)
        out.append((X, is_outlier, kind, MDLGaussianMixture().fit(X)))
    return out


def test_smoke_and_shape(trace):
    X, _, _ = trace
    gmm = MDLGaussianMixture().fit(X)
    mask = mixture_outliers(gmm, X)
    assert mask.shape == (len(X),)
    assert mask.dtype == bool


def test_recall_and_false_positives(fitted_traces):
    for X, is_outlier, kind, gmm in fitted_traces:
        mask = mixture_outliers(gmm, X)
        recall = (mask & is_outlier).sum() / is_outlier.sum()
        false_pos = (mask & ~is_outlier).sum() / (~is_outlier).sum()
        assert recall >= MIN_RECALL, recall
        assert false_pos <= MAX_FALSE_POSITIVE, false_pos
        # the approach and retreat paths, off the surface, are found
        for path in ("approach", "retreat"):
            sel = (kind == path) & is_outlier
            assert (mask & sel).sum() / sel.sum() >= MIN_PATH_RECALL, path


def test_reasons_are_consistent(fitted_traces):
    X, _, _, gmm = fitted_traces[0]
    mask, reasons = mixture_outliers(gmm, X, return_reasons=True)
    union = reasons["low_likelihood"] | reasons["low_membership"] | reasons["outlier_component"]
    np.testing.assert_array_equal(mask, union)
    assert reasons["counts"]["total"] == int(mask.sum())
    assert np.isin(gmm.labels_[reasons["outlier_component"]], reasons["components"]).all()
    # the approach path is one of the light, sparse components
    assert reasons["components"]
    assert all(gmm.weights_[k] < 0.05 for k in reasons["components"])


def test_clean_blobs_have_few_outliers():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(c, 0.2, (300, 3)) for c in ([0, 0, 0], [3, 0, 0], [0, 3, 0])])
    gmm = MDLGaussianMixture().fit(X)
    assert mixture_outliers(gmm, X).mean() < 0.005


def test_far_point_is_low_likelihood():
    rng = np.random.default_rng(1)
    X = np.vstack([rng.normal(c, 0.2, (300, 3)) for c in ([0, 0, 0], [3, 0, 0])])
    gmm = MDLGaussianMixture().fit(X)
    probe = np.array([[1.5, 0.0, 0.0], [0.0, 0.0, 0.1], [20.0, 20.0, 20.0]])
    mask, reasons = mixture_outliers(gmm, probe, return_reasons=True)
    np.testing.assert_array_equal(reasons["low_likelihood"], [True, False, True])
    np.testing.assert_array_equal(mask[1], False)


def test_score_quantile_flags_that_fraction():
    rng = np.random.default_rng(2)
    X = rng.normal(0, 1, (1000, 3))
    gmm = MDLGaussianMixture(k0=1).fit(X)
    mask, reasons = mixture_outliers(
        gmm,
        X,
        alpha=0.0,
        min_membership=0.0,
        min_weight=0.0,
        score_quantile=0.05,
        return_reasons=True,
    )
    assert reasons["counts"]["low_likelihood"] == 50
    assert mask.sum() == 50


def test_rules_can_be_disabled(fitted_traces):
    X, _, _, gmm = fitted_traces[0]
    mask = mixture_outliers(gmm, X, alpha=0.0, min_membership=0.0, min_weight=0.0)
    assert not mask.any()


def test_low_membership_rule():
    # two overlapping identical components: every point is shared half-half
    rng = np.random.default_rng(3)
    X = rng.normal(0, 1, (200, 3))
    gmm = MDLGaussianMixture(k0=1).fit(X)
    gmm.weights_ = np.array([0.5, 0.5])
    gmm.means_ = np.repeat(gmm.means_, 2, axis=0)
    gmm.covariances_ = np.repeat(gmm.covariances_, 2, axis=0)
    gmm.covariances_reg_ = np.repeat(gmm.covariances_reg_, 2, axis=0)

    class Half:
        weights_, means_ = gmm.weights_, gmm.means_
        covariances_, covariances_reg_ = gmm.covariances_, gmm.covariances_reg_

        def predict_proba(self, pts):
            return np.full((len(pts), 2), 0.5)

    _, reasons = mixture_outliers(Half(), X, min_membership=0.6, return_reasons=True)
    assert reasons["low_membership"].all()
    _, reasons = mixture_outliers(Half(), X, return_reasons=True)
    assert not reasons["low_membership"].any()


def test_works_with_scikit_learn_mixture(trace):
    from sklearn.mixture import GaussianMixture

    X, is_outlier, _ = trace
    gmm = GaussianMixture(15, random_state=0).fit(X)
    mask = mixture_outliers(gmm, X)
    assert mask.shape == (len(X),)
    assert (mask & is_outlier).sum() / is_outlier.sum() > 0.5


def test_component_density_known_answer():
    class Fake:
        weights_ = np.array([0.25, 0.75])
        means_ = np.zeros((2, 3))
        covariances_ = np.array([np.diag([1.0, 2.0, 1.0]), np.diag([0.5, 0.25, 0.25])])

    # density = N w / trace(Sigma)
    np.testing.assert_allclose(component_density(Fake(), np.zeros((100, 3))), [6.25, 75.0])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"alpha": 1.5}, "0 <= alpha < 1"),
        ({"min_membership": -0.1}, "0 <= min_membership < 1"),
        ({"min_weight": np.nan}, "0 <= min_weight < 1"),
        ({"density_ratio": -1.0}, "density_ratio >= 0"),
        ({"score_quantile": 1.0}, "0 < score_quantile < 1"),
    ],
)
def test_bad_parameters(trace, kwargs, match):
    X, _, _ = trace
    gmm = MDLGaussianMixture(k0=3).fit(X)
    with pytest.raises(InputError, match=match):
        mixture_outliers(gmm, X, **kwargs)


def test_bad_input(trace):
    X, _, _ = trace
    with pytest.raises(InputError, match="fitted Gaussian mixture"):
        mixture_outliers(MDLGaussianMixture(), X)
    gmm = MDLGaussianMixture(k0=3).fit(X)
    with pytest.raises(InputError, match=r"shape \(n_samples, 3\), got shape \(10, 2\)"):
        mixture_outliers(gmm, np.zeros((10, 2)))
    bad = X.copy()
    bad[3] = np.nan
    with pytest.raises(InputError, match="NaN or inf in 1 rows"):
        mixture_outliers(gmm, bad)


def test_component_density_volume_and_bad_kind():
    class Fake:
        weights_ = np.array([0.5, 0.5])
        means_ = np.zeros((2, 3))
        covariances_ = np.array([np.diag([1.0, 4.0, 9.0]), np.diag([1.0, 1.0, 0.0])])
        covariances_reg_ = np.array([np.diag([1.0, 4.0, 9.0]), np.diag([1.0, 1.0, 0.01])])

    # density = N w / sqrt(det Sigma_reg)
    np.testing.assert_allclose(
        component_density(Fake(), np.zeros((12, 3)), "volume"), [6 / 6.0, 6 / 0.1]
    )
    with pytest.raises(InputError, match="kind 'areal' or 'volume'"):
        component_density(Fake(), np.zeros((12, 3)), "linear")


def test_simulated_wine_bottle_recording(datasets):
    """The simulator's bottle trace: the far approach/retreat paths are found, few false alarms.

    Measured (docs/segmentation.md): 54 of 187 off-surface samples flagged, 5 of 1,613
    surface samples; the rest (transitions between body, shoulder and neck, the last
    centimetres of the approach) sit inside surface components.
    """
    import json

    from pointshape.io.tracker import read_tracker

    folder = datasets / "wine_bottle"
    if not (folder / "recording.txt").exists():
        pytest.skip("datasets/wine_bottle not present")
    truth = json.loads((folder / "truth.json").read_text())
    rec = read_tracker(folder / "recording.txt", units=truth["recording"]["units"])
    is_outlier = np.zeros(len(rec.position), dtype=bool)
    for iv in truth["outlier_intervals_s"]:
        is_outlier |= (
            (rec.station == iv["station"])
            & (rec.frame >= iv["start_frame"])
            & (rec.frame <= iv["end_frame"])
        )
    gmm = MDLGaussianMixture().fit(rec.position)
    mask = mixture_outliers(gmm, rec.position)
    assert (mask & ~is_outlier).sum() / (~is_outlier).sum() <= 0.01
    assert (mask & is_outlier).sum() / is_outlier.sum() >= 0.2


def test_given_responsibilities_give_the_same_mask(trace):
    X = trace[0]
    gmm = MDLGaussianMixture().fit(X)
    a = mixture_outliers(gmm, X)
    b = mixture_outliers(gmm, X, responsibilities=gmm.responsibilities_)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="responsibilities of shape"):
        mixture_outliers(gmm, X, responsibilities=gmm.responsibilities_[:5])
