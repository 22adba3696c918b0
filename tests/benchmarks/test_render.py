"""Benchmarks of offscreen rendering and the stereo simulator against peers, in the same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_render.py --benchmark-enable -s``

- a 1280x960 PNG of an 1800-point two-finger trace on the warm render worker vs matplotlib
  (mplot3d scatter + ``savefig``, the usual way to get a PNG of a cloud without a display);
- starting a render worker (child process, Open3D, renderer, probe) vs one warm render:
  why a batch of renders shares one worker;
- a 640x480 image + depth of the stereo simulator's bottle scene (Vulkan / lavapipe) vs
  Open3D's CPU ray caster (``RaycastingScene.cast_rays``) for the depth of the same meshes,
  with the largest depth difference between the two.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from pointshape import render

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def trace():
    rng = np.random.default_rng(0)
    th = np.linspace(0, 60 * np.pi, 1800) + rng.normal(0, 0.02, 1800)
    z = np.linspace(0.01, 0.3, 1800)
    r = np.where(z < 0.21, 0.037, 0.015)
    pts = np.c_[r * np.cos(th), r * np.sin(th), z] + rng.normal(0, 0.0008, (1800, 3))
    return pts, np.where(np.arange(1800) % 2 == 0, 1, 2)


def _matplotlib_png(path, pts, colors):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12.8, 9.6), dpi=100)
    ax = fig.add_subplot(projection="3d")
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=colors, s=4, depthshade=False)
    ax.view_init(elev=30, azim=-45)
    ax.set_axis_off()
    fig.savefig(path)
    plt.close(fig)


def test_png_1280x960_vs_matplotlib(benchmark, renderer, trace, tmp_path):
    pts, st = trace
    colors = render.colors_by_station(st)
    cloud = [{"points": pts, "colors": colors, "point_size": 4}]
    render.render_scene(tmp_path / "warm.png", clouds=cloud)
    benchmark.pedantic(
        render.render_scene,
        args=(tmp_path / "o.png",),
        kwargs={"clouds": cloud},
        rounds=5,
        iterations=1,
    )
    ours = benchmark.stats.stats.min
    peer = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        _matplotlib_png(tmp_path / "mpl.png", pts, colors)
        peer = min(peer, time.perf_counter() - t0)
    print(
        f"\n1280x960 PNG of 1800 points: pointshape.render {ours * 1e3:.0f} ms; matplotlib "
        f"mplot3d {peer * 1e3:.0f} ms; ratio matplotlib / ours = {peer / ours:.2f}"
    )


def test_worker_start_vs_warm_render(benchmark, renderer, trace, tmp_path):
    pts, st = trace
    cloud = [{"points": pts, "colors": render.colors_by_station(st)}]

    def cold():
        with render.RenderWorker() as w:
            render.render_scene(None, clouds=cloud, width=320, height=240, worker=w)

    benchmark.pedantic(cold, rounds=3, iterations=1)
    start = benchmark.stats.stats.min
    warm = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        render.render_scene(None, clouds=cloud, width=320, height=240)
        warm = min(warm, time.perf_counter() - t0)
    print(
        f"\nnew worker + one 320x240 render: {start:.2f} s; the same render on a warm worker: "
        f"{warm * 1e3:.0f} ms; ratio = {start / warm:.0f}"
    )


def test_stereo_view_vs_raycasting(benchmark, renderer):
    import open3d as o3d

    from pointshape.sim import stereo as S
    from pointshape.sim.objects import load_object

    cfg, obj_path = S.load_scene(ROOT / "configs" / "scenes" / "wine_bottle_table.yaml")
    rng = np.random.default_rng(0)
    meshes = S.object_meshes(load_object(obj_path), cfg.object_feature_m, rng)
    meshes += [
        S._surface_mesh(cfg.table, False, rng, True),
        S._surface_mesh(cfg.wall, True, rng, True),
    ]
    rig = S._rig_for(cfg, 0.0)
    cam = S.render_cameras(rig)[0]
    render.render_pinhole_views([cam], meshes=meshes)

    out = benchmark.pedantic(
        render.render_pinhole_views,
        args=([cam],),
        kwargs={"meshes": meshes},
        rounds=3,
        iterations=1,
    )
    ours = benchmark.stats.stats.min
    depth = out[0][1]

    scene = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        scene.add_triangles(
            o3d.core.Tensor(m["vertices"].astype(np.float32)),
            o3d.core.Tensor(m["triangles"].astype(np.uint32)),
        )
    w, h = rig.image_size
    # the ray caster puts pixel centres at (i + 0.5, j + 0.5); OpenCV (and render) at (i, j)
    K_peer = cam.K + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]]
    peer = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3d.core.Tensor(K_peer), o3d.core.Tensor(cam.world2camera), w, h
        )
        t_hit = scene.cast_rays(rays)["t_hit"].numpy()
        peer = min(peer, time.perf_counter() - t0)
    # the ray directions have camera z = 1, so t_hit is the depth along the optical axis
    z_dir = rays.numpy()[..., 3:] @ cam.world2camera[:3, :3].T
    ray_depth = t_hit * z_dir[..., 2]
    both = np.isfinite(depth) & np.isfinite(ray_depth)
    diff = np.abs(depth[both] - ray_depth[both])
    print(
        f"\n640x480 image + depth of the bottle scene: pointshape.render {ours * 1e3:.0f} ms; "
        f"Open3D RaycastingScene depth only {peer * 1e3:.0f} ms; ratio = {peer / ours:.2f}; "
        f"depth difference median {np.median(diff) * 1e6:.2f} um, 99th percentile "
        f"{np.percentile(diff, 99) * 1e6:.2f} um, max {diff.max() * 1e6:.1f} um"
    )
