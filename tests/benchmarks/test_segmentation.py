"""Benchmarks of the MDL Gaussian mixture against scikit-learn, measured in the same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_segmentation.py --benchmark-enable -s``

Peer: scikit-learn's ``GaussianMixture`` (full covariances, its defaults: k-means
initialisation, ``tol=1e-3``, ``max_iter=100``) fitted at every K from 1 to K0 and the
K of minimum BIC kept -- the usual way to choose the order with scikit-learn -- against
one agglomerative MDL merge-down from K0 = 20, on the same 2,000-point trace.

Target (issue 3): the MDL-GMM at least 5 times faster; the budget inside the whole
tactile retrieval is about 0.15 s for 1,800 points at K0 = 20.

Threads (issue 11): every timing here runs with BLAS and OpenMP pinned to one thread
(``threadpoolctl``), ours and the peer's alike; on this shared 2-core machine the default
threads oversubscribe and the ratio then mostly measures scikit-learn's k-means threads
under load (the README's earlier 193x). A second peer, one scikit-learn fit at the K the
MDL chose (no order selection), is timed in the same run.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from pointshape.segmentation import MDLGaussianMixture, mixture_outliers

K0 = 20
MIN_SPEEDUP = 5.0


def bottle_trace(n: int = 2000, seed: int = 0) -> np.ndarray:
    """A fingertip trace of a wine bottle: body and neck cylinders, approach path, glitches.

    Body r = 37 mm, h = 210 mm; neck r = 15 mm, h = 90 mm above a 40 mm shoulder gap;
    the finger zigzags round each, 0.8 mm tracker noise; a 60-sample approach path
    from 25 cm away and 20 glitches. Exactly ``n`` points, in time order, metres.
    """
    rng = np.random.default_rng(seed)
    n_approach, n_glitch = 60, 20
    n_surface = n - n_approach - n_glitch
    n_body = int(0.7 * n_surface)
    n_neck = n_surface - n_body

    def zigzag(k, radius, z0, height, turns, strokes):
        t = np.linspace(0.0, 1.0, k)
        theta = 2 * np.pi * turns * t
        z = z0 + height * (0.5 + 0.45 * np.sin(2 * np.pi * strokes * t))
        return np.c_[radius * np.cos(theta), radius * np.sin(theta), z]

    body = zigzag(n_body, 0.037, 0.0, 0.21, 5, 12)
    neck = zigzag(n_neck, 0.015, 0.25, 0.09, 4, 8)
    start = np.array([0.25, 0.10, 0.30])
    s = np.linspace(0.0, 1.0, n_approach)[:, None]
    approach = start + s * (body[0] - start)
    glitches = rng.uniform([-0.2, -0.2, -0.05], [0.2, 0.2, 0.4], (n_glitch, 3))
    points = np.vstack([approach, body, neck])
    points += rng.normal(0.0, 0.0008 / np.sqrt(3), points.shape)
    points = np.vstack([points, glitches]) + np.array([0.4, 0.0, 0.0])
    return points


def sklearn_bic_sweep(X: np.ndarray, k_max: int):
    """The peer: scikit-learn GaussianMixture at K = 1..k_max, keep the minimum BIC."""
    from sklearn.mixture import GaussianMixture

    best, best_bic = None, np.inf
    for k in range(1, k_max + 1):
        gmm = GaussianMixture(n_components=k, covariance_type="full", random_state=0).fit(X)
        bic = gmm.bic(X)
        if bic < best_bic:
            best, best_bic = gmm, bic
    return best


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


@pytest.fixture(scope="module")
def recording() -> np.ndarray:
    return bottle_trace(2000)


@pytest.fixture(autouse=True)
def one_thread():
    import sklearn.mixture  # noqa: F401  (its OpenMP runtime must be loaded to be limited)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield


def test_mdl_gmm_vs_sklearn_bic_sweep(benchmark, recording):
    from sklearn.mixture import GaussianMixture

    X = recording
    gmm = benchmark.pedantic(
        lambda: MDLGaussianMixture(k0=K0).fit(X), rounds=10, iterations=1, warmup_rounds=1
    )
    assert gmm.k0_ == K0
    t_ours = _median_time(lambda: MDLGaussianMixture(k0=K0).fit(X), repeats=10)
    sklearn_bic_sweep(X[:200], 3)  # import and warm up outside the timing
    t0 = time.perf_counter()  # one sweep: it takes seconds
    peer = sklearn_bic_sweep(X, gmm.k0_)
    t_peer = time.perf_counter() - t0
    ratio = t_peer / t_ours
    k = gmm.n_components_
    t_one = _median_time(lambda: GaussianMixture(n_components=k, random_state=0).fit(X), 5)
    print(
        f"\nMDL-GMM on {len(X)} points, K0={K0}, one BLAS/OpenMP thread: {t_ours * 1e3:.1f} ms "
        f"(K={gmm.n_components_}, {gmm.n_iter_} EM iterations); scikit-learn GaussianMixture "
        f"K=1..{gmm.k0_} by BIC: {t_peer * 1e3:.0f} ms (K={peer.n_components}); "
        f"speed-up {ratio:.1f}x (target >= {MIN_SPEEDUP:g}x); one scikit-learn fit at K={k}: "
        f"{t_one * 1e3:.1f} ms ({t_one / t_ours:.2f}x the whole merge-down)"
    )
    assert ratio >= MIN_SPEEDUP


def test_mdl_gmm_budget_1800_points(benchmark, datasets):
    """The GMM's share of the 0.3 s retrieval budget on an 1,800-point recording."""
    path = datasets / "wine_bottle" / "recording.txt"
    if path.exists():
        from pointshape.io.tracker import read_tracker

        X = read_tracker(path, units="cm").position  # the simulator writes cm
        source = "datasets/wine_bottle/recording.txt"
    else:
        X = bottle_trace(1800)
        source = "simulated bottle trace"
    assert len(X) == 1800

    def fit_and_flag():
        gmm = MDLGaussianMixture(k0=K0).fit(X)
        return gmm, mixture_outliers(gmm, X)

    gmm, _ = benchmark.pedantic(fit_and_flag, rounds=10, iterations=1, warmup_rounds=1)
    t_fit = _median_time(lambda: MDLGaussianMixture(k0=K0).fit(X), repeats=10)
    t_all = _median_time(fit_and_flag, repeats=10)
    print(
        f"\n{source}: {len(X)} points, MDL-GMM fit {t_fit * 1e3:.1f} ms "
        f"(K={gmm.n_components_}, {gmm.n_iter_} EM iterations), fit + outliers "
        f"{t_all * 1e3:.1f} ms (budget ~150 ms)"
    )
    assert t_all < 0.3
