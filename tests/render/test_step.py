"""The pipeline step ``render``."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from pointshape.cloud import to_cloud
from pointshape.errors import ConfigError, RenderError
from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import steps
from pointshape.pipeline.steps.render import RenderParams, render

RNG = np.random.default_rng(2)


def _ctx(tmp_path, **attrs):
    th = RNG.uniform(0, 2 * np.pi, 400)
    pts = np.c_[0.037 * np.cos(th), 0.037 * np.sin(th), RNG.uniform(0, 0.2, 400)]
    ctx = RunContext(base_dir=tmp_path, out_dir=tmp_path / "run")
    ctx.put_cloud(
        "points", to_cloud(pts, station=np.where(th < np.pi, 1, 2).astype(np.int32), **attrs)
    )
    ctx.step = "steps[1] (render)"
    return ctx


def test_step_is_registered():
    assert steps()["render"][0] is RenderParams


def test_render_step_writes_one_png_per_view(renderer, tmp_path):
    ctx = _ctx(tmp_path)
    v = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0, 0.2]], float)
    ctx.meshes["body"] = (v, np.array([[0, 1, 2]]), (0.2, 0.6, 0.2))
    render(ctx, RenderParams(views=["iso", "top"], width=160, height=120, meshes=True))
    assert sorted(ctx.outputs) == ["render_iso.png", "render_top.png"]
    assert all((ctx.out_dir / f).stat().st_size > 500 for f in ctx.outputs)
    assert [r["view"] for r in ctx.result["renders"]] == ["iso", "top"]
    assert ctx.result["renders"][0]["n_meshes"] == 1


def test_render_step_single_view_name_and_label_colours(renderer, tmp_path):
    ctx = _ctx(tmp_path, label=np.r_[np.zeros(390), -np.ones(10)].astype(np.int32))
    render(ctx, RenderParams(name="segments", color_by="label", width=96, height=64))
    assert ctx.outputs == ["segments.png"]
    assert ctx.result["renders"][0]["color_by"] == "label"


def test_render_step_up_along_the_support_plane(renderer, tmp_path):
    """``up: support`` takes the views' up from the largest plane found, turned toward
    the sensor at the origin; before any plane it keeps the frame's z."""
    ctx = _ctx(tmp_path)
    render(ctx, RenderParams(name="before", up="support", width=96, height=64))
    ctx.result["primitives"] = [
        {"type": "plane", "n_points": 10, "normal": [1.0, 0, 0], "center": [0, 0, 0.1]},
        {"type": "plane", "n_points": 300, "normal": [0, 0, 1.0], "center": [0, 0, 0.5]},
    ]
    render(ctx, RenderParams(name="after", up="support", width=96, height=64))
    assert [r["up"] for r in ctx.result["renders"]] == [None, [0.0, 0.0, -1.0]]
    assert (ctx.out_dir / "after.png").stat().st_size > 300


def test_render_step_missing_attribute_is_a_config_error(tmp_path):
    ctx = _ctx(tmp_path)
    with pytest.raises(
        ConfigError,
        match=r"steps\[1\] \(render\).*needs the per-point attribute "
        r"'label'.*station",
    ):
        render(ctx, RenderParams(color_by="label"))
    with pytest.raises(ConfigError, match="needs cloud 'fused'"):
        render(ctx, RenderParams(cloud="fused"))


def test_render_step_unavailable_renderer(broken_renderer, tmp_path):
    broken_renderer("abort")
    ctx = _ctx(tmp_path)
    with pytest.raises(
        RenderError,
        match=r"steps\[1\] \(render\): offscreen rendering "
        r"unavailable.*mesa-vulkan-drivers",
    ):
        render(ctx, RenderParams(width=64, height=64))


@pytest.mark.parametrize(
    "bad",
    [
        {"views": []},
        {"views": ["iso", "iso"]},
        {"views": ["side"]},
        {"width": 10},
        {"color_by": "rainbow"},
        {"colour_by": "label"},
        {"name": "a/b"},
        {"point_size": 0},
        {"frame_trim": 0.5},
    ],
)
def test_render_params_reject(bad):
    with pytest.raises(ValidationError):
        RenderParams(**bad)
