"""Benchmark of the whole tactile shape retrieval, with peers measured in the same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_retrieval.py --benchmark-enable -s``

What is timed: :func:`pointshape.primitives.retrieve_shapes` on the 1,800 contact points of
``datasets/wine_bottle`` (MDL-GMM from K0 = 20, mixture outliers, merging into whole
primitives with least-squares refits, classifier posterior and covariance matching), in
process, after one warm-up call (which loads the classifier's model).

Peers, on the same points in the same run:

- scikit-learn ``GaussianMixture`` fitted once at the K the MDL chose (full covariances,
  its defaults): a single GMM fit, without order selection, merging or fitting;
- Open3D ``segment_plane`` (RANSAC, 2 mm, 3 points, 1000 iterations): one primitive
  hypothesis of one type, without classification.

Target (issue 3): the whole retrieval under 0.3 s.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from pointshape.primitives.retrieval import retrieve_shapes

ROOT = Path(__file__).resolve().parents[2]
TARGET_S = 0.3


def _contact_points(name: str) -> np.ndarray:
    from pointshape.cloud import points_of
    from pointshape.io.tracker import read_tracker
    from pointshape.sources.tactile import recording_to_cloud

    folder = ROOT / "datasets" / ("wine_bottle" if name == "wine_bottle" else f"objects/{name}")
    truth = json.loads((folder / "truth.json").read_text())
    rec = read_tracker(folder / "recording.txt", units="cm")
    return points_of(
        recording_to_cloud(rec, np.asarray(truth["tracker2world"]), truth["sensor_offset_m"])
    )


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def test_whole_retrieval_1800_points(benchmark):
    X = _contact_points("wine_bottle")
    assert len(X) == 1800
    res = retrieve_shapes(X)  # warm-up: loads the classifier model
    res = benchmark.pedantic(lambda: retrieve_shapes(X), rounds=10, iterations=1, warmup_rounds=1)
    t_ours = _median_time(lambda: retrieve_shapes(X), repeats=10)
    stages = {k: [] for k in res.timings}
    for _ in range(5):
        for k, v in retrieve_shapes(X).timings.items():
            stages[k].append(v)
    k = res.gmm.n_components_

    from sklearn.mixture import GaussianMixture

    GaussianMixture(n_components=2, random_state=0).fit(X[:200])  # import, warm up
    t_gmm = _median_time(lambda: GaussianMixture(n_components=k, random_state=0).fit(X), 5)

    import open3d as o3d

    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(X))
    pcd.segment_plane(0.002, 3, 100)
    t_ransac = _median_time(lambda: pcd.segment_plane(0.002, 3, 1000), 5)

    kinds = ", ".join(f"{p.type} r={p.radius * 1e3:.1f} mm" for p in res.primitives)
    print(
        f"\nwhole retrieval, datasets/wine_bottle ({len(X)} points): {t_ours * 1e3:.0f} ms "
        f"(target < {TARGET_S * 1e3:.0f} ms) -> {kinds}\n"
        "  stages (median of 5): "
        + ", ".join(f"{s} {np.median(v) * 1e3:.0f} ms" for s, v in stages.items())
        + f"\n  peer scikit-learn GaussianMixture at K={k} (one fit): {t_gmm * 1e3:.0f} ms, "
        f"ratio ours/peer {t_ours / t_gmm:.2f}"
        f"\n  peer Open3D segment_plane RANSAC (1000 iterations): {t_ransac * 1e3:.1f} ms, "
        f"ratio ours/peer {t_ours / t_ransac:.1f}"
    )
    assert [p.type for p in res.primitives] == ["cylinder", "cylinder"]
    assert t_ours < TARGET_S


def test_whole_retrieval_on_every_object(benchmark):
    """The same timing over the five shipped test objects (a table, no peer)."""
    names = ["wine_bottle", "tilted_can", "ball", "board", "ball_on_post"]
    clouds = {n: _contact_points(n) for n in names}
    retrieve_shapes(clouds["ball"])
    benchmark.pedantic(lambda: retrieve_shapes(clouds["tilted_can"]), rounds=5, iterations=1)
    rows = []
    for n, X in clouds.items():
        t = _median_time(lambda X=X: retrieve_shapes(X), repeats=5)
        res = retrieve_shapes(X)
        rows.append((n, len(X), t, [p.type for p in res.primitives]))
    print("\nwhole retrieval per object (median of 5):")
    for n, size, t, kinds in rows:
        print(f"  {n:13s} {size} points {t * 1e3:6.0f} ms  {', '.join(kinds)}")
    assert max(t for _, _, t, _ in rows) < 2 * TARGET_S
