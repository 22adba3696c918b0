"""Generic cloud steps: outlier filter and export."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from pointshape.cloud import n_points, points_of, select
from pointshape.filtering import radius_inliers, statistical_inliers
from pointshape.io.clouds import write_cloud
from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import StepParams, register_step


class FilterOutliersParams(StepParams):
    """Drop isolated points with Open3D's statistical or radius filter."""

    op: Literal["filter_outliers"] = "filter_outliers"
    cloud: str = "points"
    output: str | None = None
    method: Literal["statistical", "radius"] = "statistical"
    nb_neighbors: int = Field(20, ge=1, le=1000, description="statistical: neighbours per point")
    std_ratio: float = Field(2.0, gt=0, le=100, description="statistical: threshold in std devs")
    nb_points: int = Field(8, ge=1, le=1000, description="radius: minimum neighbours")
    radius: float = Field(0.01, gt=0, le=10, description="radius: metres")


@register_step(FilterOutliersParams)
def filter_outliers(ctx: RunContext, p: FilterOutliersParams) -> None:
    pcd = ctx.cloud(p.cloud)
    pts = points_of(pcd)
    if p.method == "statistical":
        mask = statistical_inliers(pts, p.nb_neighbors, p.std_ratio)
    else:
        mask = radius_inliers(pts, p.nb_points, p.radius)
    ctx.put_cloud(p.output or p.cloud, select(pcd, mask), ctx.cloud_frames.get(p.cloud, "world"))
    removed = int((~mask).sum())
    ctx.result["n_outliers"] = ctx.result.get("n_outliers", 0) + removed
    ctx.result.setdefault("filters", []).append(
        {"step": ctx.step, "method": p.method, "removed": removed, "kept": int(mask.sum())}
    )


class ExportCloudParams(StepParams):
    """Write a cloud to PLY / PCD / XYZ in the run folder."""

    op: Literal["export_cloud"] = "export_cloud"
    cloud: str = "points"
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.-]+$", description="file stem")
    formats: list[Literal["ply", "pcd", "xyz"]] = Field(
        default_factory=lambda: ["ply", "pcd"], min_length=1
    )


@register_step(ExportCloudParams)
def export_cloud(ctx: RunContext, p: ExportCloudParams) -> None:
    pcd = ctx.cloud(p.cloud)
    stem = p.name or p.cloud
    for fmt in p.formats:
        write_cloud(ctx.output(f"{stem}.{fmt}"), pcd)
    ctx.result.setdefault("exports", {})[stem] = {
        "n_points": n_points(pcd),
        "formats": list(p.formats),
    }
