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
import pytest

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


@pytest.fixture
def one_thread():
    """BLAS and OpenMP pinned to one thread, ours and the peers' alike (issue 11)."""
    import sklearn.mixture  # noqa: F401  (its OpenMP runtime must be loaded to be limited)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield


def test_whole_retrieval_1800_points(benchmark, one_thread):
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


def test_whole_retrieval_on_every_object(benchmark, one_thread):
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


# --------------------------------------------------------------------------- scale (issue 11)
#: (duration s, rate Hz) of the simulated wine-bottle explorations: 1,800 to 1,000,800 samples
SCALE_RUNS = [(60, 15), (60, 120), (120, 240), (600, 240), (600, 834)]
MAX_EXPONENT = 1.1
WHOLE_RUN_S = 60.0
WHOLE_RUN_BYTES = 2 * 1024**3


def _simulated_bottle(duration: float, rate: float, seed: int = 0):
    from pointshape.sim import load_object, simulate_exploration

    obj = load_object(ROOT / "configs" / "objects" / "wine_bottle.yaml")
    return simulate_exploration(obj, duration_s=duration, rate_hz=rate, seed=seed)


def _truth_cylinders(sim) -> dict[str, tuple[float, np.ndarray]]:
    return {
        p["name"]: (float(p["radius"]), np.asarray(p["axis"], dtype=float))
        for p in sim.truth["primitives"]
        if p["type"] == "cylinder"
    }


def _bottle_errors(res, truth) -> tuple[float, float]:
    """Largest radius error (m) and axis error (deg) of the body and neck, matched by radius
    (the scoring uses the simulator's truth, not the retrieval's code)."""
    cyl = [p for p in res.primitives if p.type == "cylinder"]
    assert len(cyl) == 2, [p.type for p in res.primitives]
    dr, da = 0.0, 0.0
    for r_true, a_true in truth.values():
        p = min(cyl, key=lambda p: abs(p.radius - r_true))
        dr = max(dr, abs(p.radius - r_true))
        c = abs(float(np.dot(p.axis, a_true / np.linalg.norm(a_true))))
        da = max(da, float(np.degrees(np.arccos(min(1.0, c)))))
    return dr, da


def test_shape_step_is_linear_to_a_million_points(benchmark):
    """Shape-step seconds against points, 1,800 to 1,000,800 (issue 11): fitted exponent
    <= 1.1, body and neck within 1.5 mm and 2 degrees at every size. Peer in the same run:
    the same retrieval with every point in EM and merge (``max_samples=None``,
    ``max_points=None``: the cost before issue 11) up to 57,600 points."""
    from threadpoolctl import threadpool_limits

    rows = []
    for duration, rate in SCALE_RUNS:
        sim = _simulated_bottle(duration, rate)
        X = sim.contacts_from_recording()
        truth = _truth_cylinders(sim)
        del sim
        retrieve_shapes(X[:2000])  # warm-up (classifier model)
        repeats = 3 if len(X) < 100_000 else 1
        t = _median_time(lambda X=X: retrieve_shapes(X), repeats)
        res = retrieve_shapes(X)
        dr, da = _bottle_errors(res, truth)
        t_all = None
        if len(X) <= 60_000:
            with threadpool_limits(limits=1, user_api="blas"):
                t_all = _median_time(
                    lambda X=X: retrieve_shapes(X, max_samples=None, merge={"max_points": None}),
                    1,
                )
        rows.append((len(X), t, dr, da, t_all, res.timings))
        del X, res
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    n = np.array([r[0] for r in rows], dtype=float)
    t = np.array([r[1] for r in rows])
    exponent = float(np.polyfit(np.log(n), np.log(t), 1)[0])
    print("\nshape step (retrieve_shapes) on simulated wine-bottle explorations:")
    for size, secs, dr, da, t_all, stages in rows:
        peer = (
            "" if t_all is None else f"; all points in EM+merge {t_all:.2f} s ({t_all / secs:.1f}x)"
        )
        print(
            f"  {size:9,d} points {secs:7.2f} s  radius err {dr * 1e3:.3f} mm, axis err "
            f"{da:.2f} deg  [" + ", ".join(f"{k} {v:.2f}" for k, v in stages.items()) + f"]{peer}"
        )
    print(f"  fitted exponent (log t vs log N): {exponent:.2f} (target <= {MAX_EXPONENT})")
    assert exponent <= MAX_EXPONENT
    for _size, _secs, dr, da, *_ in rows:
        assert dr < 1.5e-3 and da < 2.0


def test_whole_run_at_a_million_points(benchmark, tmp_path):
    """``pointshape run pipelines/tactile_shape.yaml`` on a 1,000,800-sample recording (600 s
    at 834 Hz): whole run under 60 s and 2 GB peak memory (the child's max RSS)."""
    import os
    import resource
    import subprocess
    import sys

    from pointshape.sim import write_simulation

    sim = _simulated_bottle(600, 834)
    write_simulation(tmp_path / "rec", sim)
    truth = _truth_cylinders(sim)
    del sim
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-c",
        "from pointshape.cli import main; main()",
        "run",
        str(ROOT / "pipelines" / "tactile_shape.yaml"),
        "--input",
        str(tmp_path / "rec" / "recording.txt"),
        "--units",
        "cm",
        "--set",
        "read_tracker.sensor_offset_m=[0,0,0.006]",
        "--out",
        str(out),
    ]
    t0 = time.perf_counter()
    proc = benchmark.pedantic(
        lambda: subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy()),
        rounds=1,
        iterations=1,
    )
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # kB on Linux
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads((out / "result.json").read_text())
    cyl = sorted(
        (p for p in result["primitives"] if p["type"] == "cylinder"), key=lambda p: -p["radius"]
    )
    print(
        f"\nwhole run, 1,000,800 samples: {wall:.1f} s, peak RSS {peak / 1024**3:.2f} GB; "
        f"shape step {result['retrieval']['seconds']}; cylinders "
        + ", ".join(f"r {p['radius'] * 1e3:.2f} mm ({p['n_points']} points)" for p in cyl)
    )
    assert wall < WHOLE_RUN_S and peak < WHOLE_RUN_BYTES
    assert len(cyl) == 2
    for p, (r_true, a_true) in zip(cyl, sorted(truth.values(), key=lambda v: -v[0]), strict=True):
        assert abs(p["radius"] - r_true) < 1.5e-3
        c = abs(float(np.dot(p["axis"], a_true / np.linalg.norm(a_true))))
        assert np.degrees(np.arccos(min(1.0, c))) < 2.0
