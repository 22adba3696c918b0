"""Benchmarks of fusion against its peer, in the same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_fusion.py --benchmark-enable --benchmark-only -s``

- the stereo map of the shipped wine-bottle session at 2 mm (every ray of the pair, clipped
  to the ROI) vs octomap-python's ``insertPointCloud`` of the same points from the same
  origin, with the same ROI as its bounding-box limit (which drops every ray that ends
  outside the box, so background rays carve nothing there); target: ours at least as fast;
- the whole fusion pipeline on the session without renders; target: under 10 s;
- peak memory of a stereo map over a 0.3 m ROI at 2 mm; target: under 500 MB.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SESSION = ROOT / "datasets" / "wine_bottle"
PIPELINE_BUDGET_S = 10.0
MEMORY_BUDGET_MB = 500.0


@pytest.fixture(scope="module")
def session():
    """Rays of the shipped pair and the touch ROI (the contacts' box + 3 cm)."""
    from pointshape.calibration.rig import load_rig
    from pointshape.fusion import GridSpec
    from pointshape.io.images import read_stereo_pair
    from pointshape.sources.stereo import compute_disparity, rays_from_disparity

    rig = load_rig(SESSION / "stereo/bottle/rig.json")
    left, right = rig.rectify(
        *read_stereo_pair(SESSION / "stereo/bottle/left.png", SESSION / "stereo/bottle/right.png")
    )
    d = compute_disparity(left, right, "sgbm", 144)
    rays = rays_from_disparity(d, rig, 0.25, max_depth_m=1.5)
    # the ROI fusion.yaml makes for this session (touch_map: contacts' box + 3 cm)
    spec = GridSpec.from_roi([0.306, -0.096, -0.022], [0.494, 0.094, 0.37], 0.002)
    return rays, spec


def _best_of(fn, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def test_stereo_map_vs_octomap_insert_point_cloud(benchmark, session):
    import octomap

    from pointshape.fusion import stereo_map

    rays, spec = session
    stereo_map(rays, spec)  # warm
    benchmark.pedantic(stereo_map, args=(rays, spec), rounds=3, iterations=1)
    ours = benchmark.stats.stats.min

    origin = rays.origins[0].astype(np.float64)
    cloud = rays.endpoints.astype(np.float64)

    def octo():
        tree = octomap.OcTree(spec.voxel_size)
        tree.setBBXMin(spec.roi_min.astype(np.float64))
        tree.setBBXMax(spec.roi_max.astype(np.float64))
        tree.useBBXLimit(True)
        tree.insertPointCloud(cloud, origin, -1.0, False, False)
        return tree

    peer = _best_of(octo)
    print(
        f"\nstereo map, {len(rays):,} rays, ROI {spec.shape} at 2 mm: ours {ours:.3f} s; "
        f"octomap insertPointCloud with the ROI as bounding box: {peer:.3f} s; "
        f"ratio peer / ours = {peer / ours:.2f}"
    )
    assert ours <= peer * 1.05


def test_fusion_pipeline_without_renders(benchmark, tmp_path):
    text = (ROOT / "pipelines" / "fusion.yaml").read_text()
    text = text.replace("input: ../", f"input: {ROOT}/").replace("device: ../", f"device: {ROOT}/")
    text = text[: text.index("  - op: render_fusion")]
    pipe = tmp_path / "fusion.yaml"
    pipe.write_text(text)
    runs = iter(range(100))

    def run():
        out = tmp_path / f"run{next(runs)}"
        # a fresh interpreter, as a user runs it (imports included)
        subprocess.run(
            [sys.executable, "-m", "pointshape", "run", str(pipe), "--out", str(out)],
            check=True,
            capture_output=True,
        )

    benchmark.pedantic(run, rounds=2, iterations=1)
    best = benchmark.stats.stats.min
    print(
        f"\nfusion.yaml without renders (fresh process): {best:.2f} s "
        f"(budget {PIPELINE_BUDGET_S} s)"
    )
    assert best < PIPELINE_BUDGET_S


_MEMORY_SCRIPT = """
import resource, sys
import numpy as np
from pointshape.fusion import GridSpec, stereo_map, extract_surface
from pointshape.sources.stereo import RayBundle
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
rng = np.random.default_rng(0)
n = 300_000
ends = np.column_stack([rng.uniform(0.0, 0.3, n), rng.uniform(0.2, 0.3, n), rng.uniform(0, 0.3, n)])
rays = RayBundle(np.array([[0.15, -0.6, 0.15]]), ends, np.full(n, 0.003))
spec = GridSpec.from_roi([0, 0, 0], [0.3, 0.3, 0.3], 0.002)
m = stereo_map(rays, spec)
extract_surface(m)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(peak / 1024, (peak - base) / 1024, spec.n_voxels)
"""


def test_peak_memory_of_a_03_m_roi(benchmark):
    def run():
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY_SCRIPT], check=True, capture_output=True, text=True
        )
        return out.stdout.split()

    peak_mb, grew_mb, n = benchmark.pedantic(run, rounds=1, iterations=1)
    print(
        f"\n0.3 m ROI at 2 mm ({int(n):,} voxels), 300k rays through it: peak RSS "
        f"{float(peak_mb):.0f} MB, of which the map and its rays {float(grew_mb):.0f} MB "
        f"(budget {MEMORY_BUDGET_MB:.0f} MB)"
    )
    assert float(peak_mb) < MEMORY_BUDGET_MB
