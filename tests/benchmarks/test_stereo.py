"""Benchmark: disparity plus reprojection of a real 640x480 pair (target: under 0.2 s).

Run with ``.venv/bin/pytest tests/benchmarks/test_stereo.py --benchmark-enable -s``.
The peer, OpenCV StereoBM with its default 21-px window plus the same reprojection, is
timed in the same run and the ratio printed.
"""

from __future__ import annotations

import pytest

from pointshape.calibration.rig import load_rig
from pointshape.io.images import read_stereo_pair
from pointshape.sources.stereo import (
    cloud_from_disparity,
    compute_disparity,
    stereobm_reference,
)

TARGET_S = 0.2


@pytest.fixture(scope="module")
def pcl_pair():
    from pathlib import Path

    folder = Path(__file__).resolve().parents[2] / "datasets" / "pcl_stereo"
    left, right = read_stereo_pair(folder / "stereo_left.png", folder / "stereo_right.png")
    rig = load_rig(folder / "rig.json")
    _ = rig.Q  # rectification computed once, as a session would
    return left, right, rig


def test_disparity_and_reprojection_640x480(timer, benchmark, pcl_pair):
    left, right, rig = pcl_pair
    assert left.shape[:2] == (480, 640)

    def ours():
        return cloud_from_disparity(compute_disparity(left, right, num_disparities=64), rig, left)

    def peer():
        return cloud_from_disparity(stereobm_reference(left, right, 64), rig, left)

    benchmark.pedantic(ours, rounds=10, iterations=1, warmup_rounds=1)
    t_ours = benchmark.stats.stats.mean
    t_peer = timer(peer, rounds=7)
    t_ours_best = benchmark.stats.stats.min
    print(
        f"\n640x480 disparity + reprojection: pointshape sgbm mean {t_ours:.4f} s "
        f"(best {t_ours_best:.4f} s), OpenCV StereoBM(21) best {t_peer:.4f} s, "
        f"ratio (best/best) {t_ours_best / t_peer:.2f}"
    )
    # the best round: the machine is shared by several jobs, whose load only adds time
    assert t_ours_best < TARGET_S


def test_disparity_only_bm_640x480(timer, benchmark, pcl_pair):
    left, right, _ = pcl_pair
    benchmark.pedantic(
        lambda: compute_disparity(left, right, "bm", 64), rounds=10, iterations=1, warmup_rounds=1
    )
    t_peer = timer(lambda: stereobm_reference(left, right, 64), rounds=7)
    print(
        f"\n640x480 disparity: pointshape bm best {benchmark.stats.stats.min:.4f} s, "
        f"OpenCV StereoBM(21) best {t_peer:.4f} s, ratio "
        f"{benchmark.stats.stats.min / t_peer:.2f}"
    )
