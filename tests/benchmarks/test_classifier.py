"""Benchmarks of the shape classifier and covariance matching against peers, in the same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_classifier.py --benchmark-enable -s``

- classifying one 1,800-point cloud (features + Bayes lookup) vs Open3D's RANSAC
  ``segment_plane`` on the same points (the usual "is it a plane?" test);
- the histogram classifier vs scikit-learn's ``GaussianNB`` and ``KNeighborsClassifier``
  trained on the same 20,000 feature vectors: accuracy on the same 3000 test shapes and
  prediction time;
- training on 20,000 synthetic shapes (target: under 10 s);
- covariance matching of one Gaussian (``match_all``: three LM fits) vs one ``numpy.linalg.eigh``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from pointshape.primitives import ShapeClassifier, match_all
from pointshape.sim.training import (
    RandomShapes,
    sample_cylinder,
    synthetic_features,
    train_classifier,
)

TRAIN_BUDGET_S = 10.0


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(0)
    return sample_cylinder(1800, 0.04, 0.3, rng) + 0.001 * rng.standard_normal((1800, 3))


@pytest.mark.parametrize("kind", ["paper", "extended"])
def test_classify_1800_points(timer, benchmark, cloud, kind):
    import open3d as o3d

    clf = ShapeClassifier.load_default(kind)
    clf.predict_proba(cloud)
    benchmark(clf.predict_proba, cloud)
    ours = benchmark.stats.stats.min
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    o3d.utility.random.seed(0)
    peer = timer(lambda: pcd.segment_plane(0.003, 3, 1000), repeats=5)
    print(
        f"\nclassify 1800 points ({kind}): {ours * 1e3:.3f} ms; Open3D segment_plane "
        f"(1000 iterations): {peer * 1e3:.3f} ms; ratio peer / ours = {peer / ours:.1f}"
    )


def test_histogram_vs_sklearn_on_the_same_features(timer, benchmark):
    from sklearn.naive_bayes import GaussianNB
    from sklearn.neighbors import KNeighborsClassifier

    for kind in ("paper", "extended"):
        X, y = synthetic_features(RandomShapes(20000, random_state=0), kind)
        Xt, yt = synthetic_features(RandomShapes(3000, random_state=1), kind)
        ours = ShapeClassifier.load_default(kind)
        peers = {
            "GaussianNB": GaussianNB().fit(X, y),
            "KNeighbors(15)": KNeighborsClassifier(15).fit(X, y),
        }
        t_ours = timer(lambda: ours.predict_proba_features(Xt), repeats=3)  # noqa: B023
        acc = (ours.predict_proba_features(Xt).argmax(1) == yt).mean()
        line = f"\n{kind}: histogram {100 * acc:.2f} % in {t_ours * 1e3:.2f} ms"
        for name, est in peers.items():
            t = timer(lambda: est.predict_proba(Xt), repeats=1)  # noqa: B023
            a = (est.predict(Xt) == yt).mean()
            line += f"; {name} {100 * a:.2f} % in {t * 1e3:.2f} ms (time ratio {t / t_ours:.1f})"
        print(line)
    benchmark(ours.predict_proba_features, Xt)


def test_training_under_budget(benchmark):
    clf = benchmark.pedantic(lambda: train_classifier("extended"), rounds=1, iterations=1)
    seconds = benchmark.stats.stats.max
    t0 = time.perf_counter()
    train_classifier("paper")
    paper = time.perf_counter() - t0
    print(
        f"\ntraining on 20000 shapes: extended {seconds:.2f} s, paper {paper:.2f} s "
        f"(budget {TRAIN_BUDGET_S:.0f} s)"
    )
    assert clf.n_shapes_ == 20000
    assert seconds < TRAIN_BUDGET_S and paper < TRAIN_BUDGET_S


def test_match_all(timer, benchmark, cloud):
    cov = np.cov(cloud.T)
    benchmark(match_all, cov)
    ours = benchmark.stats.stats.min
    peer = timer(lambda: np.linalg.eigh(cov), repeats=200)
    print(
        f"\nmatch_all (3 LM fits): {ours * 1e3:.3f} ms; one numpy eigh {peer * 1e6:.1f} us; "
        f"ratio {ours / peer:.0f}"
    )
