"""The ``render`` step: PNGs of a cloud (and the meshes made so far) from fixed views."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from pointshape.errors import ConfigError, InputError, RenderError
from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import StepParams, register_step

View = Literal["iso", "front", "top"]


class RenderParams(StepParams):
    """Render a cloud offscreen into ``<name>.png`` (one view) or ``<name>_<view>.png``."""

    op: Literal["render"] = "render"
    cloud: str = "points"
    name: str = Field("render", pattern=r"^[A-Za-z0-9_.-]+$", description="file stem")
    color_by: Literal["auto", "station", "label", "height", "colors", "none"] = Field(
        "station",
        description="station: thumb red, index blue; label: segment (-1 grey); "
        "height: z; colors: the cloud's own colours; none: one colour; "
        "auto: station, else label, else colors, else height",
    )
    overlay: list[str] = Field(
        default_factory=list,
        description="more clouds drawn in the same "
        "picture, each coloured 'auto' (e.g. stereo points beside touch)",
    )
    meshes: bool = Field(False, description="draw the meshes of earlier steps over the points")
    mesh_style: Literal["transparent", "wireframe"] = "transparent"
    mesh_opacity: float = Field(0.4, gt=0, le=1)
    views: list[View] = Field(default_factory=lambda: ["iso"], min_length=1)
    width: int = Field(1280, ge=64, le=4096)
    height: int = Field(960, ge=64, le=4096)
    point_size: float = Field(4.0, ge=0.5, le=32)
    up: Literal["z", "support"] = Field(
        "z",
        description="z: the frame's +z is up in the views; support: up along the largest "
        "plane found (turned toward the sensor at the origin) and front from the sensor, "
        "for scans in a camera frame (PCL's: y down)",
    )
    frame_trim: float = Field(
        0.01,
        ge=0,
        lt=0.5,
        description="fraction of far points the camera framing ignores (they are still drawn)",
    )

    @field_validator("views")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError(f"views repeat: {v}")
        return v


@register_step(RenderParams)
def render(ctx: RunContext, p: RenderParams) -> None:
    from pointshape.cloud import attributes_of, points_of
    from pointshape.render import colors_for, render_scenes

    clouds = []
    for name, how in [(p.cloud, p.color_by)] + [(o, "auto") for o in p.overlay]:
        pcd = ctx.cloud(name)
        pts = points_of(pcd)
        try:
            colors = colors_for(how, pts, attributes_of(pcd))
        except InputError as exc:
            raise ConfigError.from_error(exc, key=f"step {ctx.step}: cloud {name!r}") from None
        clouds.append({"points": pts, "colors": colors, "point_size": p.point_size})
    meshes = []
    if p.meshes:
        for _, mesh in ctx.mesh_items():
            m = {"vertices": mesh.vertices, "triangles": mesh.triangles, "color": mesh.colour}
            if p.mesh_style == "wireframe":
                m["style"] = "wireframe"
            else:
                m["opacity"] = p.mesh_opacity
            meshes.append(m)
    axes = _support_axes(ctx, clouds) if p.up == "support" else None
    files, scenes = view_scenes(
        ctx,
        p.name,
        p.views,
        clouds=clouds,
        meshes=meshes,
        width=p.width,
        height=p.height,
        trim=p.frame_trim,
        axes=axes,
    )
    try:
        render_scenes(scenes)
    except InputError as exc:
        raise exc.add_context(key=f"step {ctx.step}: cloud {p.cloud!r}") from None
    except RenderError as exc:
        raise exc.add_context(key=f"step {ctx.step}") from None
    for f, v in zip(files, p.views, strict=True):
        ctx.result.setdefault("renders", []).append(
            {
                "file": f,
                "cloud": p.cloud,
                "overlay": list(p.overlay),
                "view": v,
                "color_by": p.color_by,
                "n_points": int(sum(len(c["points"]) for c in clouds)),
                "n_meshes": len(meshes),
                "up": None if axes is None else [round(float(c), 6) for c in axes[2]],
            }
        )


def view_scenes(ctx: RunContext, stem: str, views, **scene) -> tuple[list[str], list[dict]]:
    """One scene of :func:`pointshape.render.render_scenes` per named view, and its file:
    ``STEM.png`` for one view, ``STEM_<view>.png`` for more (each a run output)."""
    files = [f"{stem}.png"] if len(views) == 1 else [f"{stem}_{v}.png" for v in views]
    scenes = [
        {"path_png": ctx.output(f), "view": v, **scene} for f, v in zip(files, views, strict=True)
    ]
    return files, scenes


def _support_axes(ctx: RunContext, clouds: list[dict]):
    """View axes from the largest plane of the retrieval (None before one, or without)."""
    import numpy as np

    from pointshape.render import support_axes

    planes = [q for q in ctx.result.get("primitives", []) if q.get("type") == "plane"]
    if not planes:
        return None
    support = max(planes, key=lambda q: q["n_points"])
    center = np.median(np.concatenate([c["points"] for c in clouds]), axis=0)
    return support_axes(support["normal"], support["center"], center)
