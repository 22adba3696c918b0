"""Fusion steps: per-sensor occupancy maps, Bayesian fusion, meshes, exports, renders.

``touch_map`` (decides the grid: the contacts' box plus a margin, or a given ROI),
``stereo_map`` (the rays of the current stereo pair), ``fuse_maps`` (global map and the
three meshes), ``export_fusion`` (the run-folder files of the contract) and
``render_fusion``. They hand on one :class:`FusionState` as ``ctx.state["fusion"]``;
the algorithms are in :mod:`pointshape.fusion` and :mod:`pointshape.sources`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from pointshape.errors import ConfigError, InputError
from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import StepParams, register_step

MAPS = ("tactile", "stereo", "fused")


@dataclass
class FusionState:
    """What the fusion steps hand on."""

    spec: Any = None
    params: Any = None
    maps: dict[str, Any] = field(default_factory=dict)
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    touch_points: np.ndarray | None = None
    stereo_points: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)


def fusion_state(ctx: RunContext) -> FusionState:
    return ctx.state.setdefault("fusion", FusionState())


class UpdateRule(BaseModel):
    """OctoMap's update rule (probabilities)."""

    model_config = ConfigDict(extra="forbid")

    prob_hit: float = Field(0.7, gt=0.5, lt=1)
    prob_miss: float = Field(0.4, gt=0, lt=0.5)
    clamp_min: float = Field(0.12, gt=0, lt=0.5)
    clamp_max: float = Field(0.97, gt=0.5, lt=1)
    occupied: float = Field(0.5, gt=0, lt=1)


# --- touch_map ------------------------------------------------------------------------------


class TouchMapParams(StepParams):
    """The touch map; also decides the grid every later map uses."""

    op: Literal["touch_map"] = "touch_map"
    samples: str = Field("samples", description="cloud of every tracker sample (read_tracker)")
    contacts: str = Field(
        "components",
        description="cloud of contact candidates: its points with label >= 0 (the "
        "mixture's inliers: retrieve_shapes' components cloud), or all without labels",
    )
    anchors: str | None = Field(
        "points",
        description="contacts must lie within near_m of this cloud's points with "
        "label >= 0 (retrieve_shapes' primitives); None: every candidate is a contact",
    )
    near_m: float = Field(0.01, ge=0, le=1)
    voxel_size: float = Field(0.002, gt=0, le=1, description="metres")
    roi_margin_m: float = Field(0.03, ge=0, le=10, description="grown around the contacts' box")
    roi_min: list[float] | None = Field(None, min_length=3, max_length=3, description="m")
    roi_max: list[float] | None = Field(None, min_length=3, max_length=3, description="m")
    max_voxels: int | None = Field(
        None, ge=0, description="largest grid allowed (None: the POINTSHAPE_MAX_VOXELS limit)"
    )
    rule: UpdateRule = Field(default_factory=UpdateRule)
    clearance_m: float = Field(0.002, ge=0, le=0.1, description="free space stops before a contact")
    spread_m: float = Field(0.0015, ge=0, le=0.05, description="hit spread across the normal")
    ball_m: float = Field(
        0.004, ge=0, le=0.05, description="radius of the occupied ball tangent at a contact"
    )
    behind_m: float = Field(0.01, ge=0, le=0.5, description="occupied depth behind a contact")
    behind_weight: float = Field(0.5, ge=0, le=10, description="per voxel length")
    n_sigma: float = Field(3.0, gt=0, le=10)
    floor_rms_m: float = Field(8e-4, gt=0, le=0.1, description="tracker 3-D RMS error floor")
    rms_per_speed_s: float = Field(2.21e-3, ge=0, le=1, description="tracker error per m/s")
    max_step_m: float = Field(0.03, gt=0, le=10, description="longest sensor step swept")


def _flagged(samples, cloud, attr: str | None) -> np.ndarray:
    """Which samples are in ``cloud`` (with ``attr >= 0`` if it has ``attr``), matched by
    their (station, frame) attributes."""
    from pointshape.cloud import attributes_of

    sa, ca = attributes_of(samples), attributes_of(cloud)
    for key in ("station", "frame"):
        if key not in sa or key not in ca:
            raise InputError(f"the sample and contact clouds need a {key!r} attribute")

    def keys(a):
        return a["station"].reshape(-1).astype(np.int64) * (1 << 32) + a["frame"].reshape(-1)

    ck = keys(ca)
    if attr is not None and attr in ca:
        ck = ck[ca[attr].reshape(-1) >= 0]
    return np.isin(keys(sa), ck)


@register_step(TouchMapParams)
def touch_map(ctx: RunContext, p: TouchMapParams) -> None:
    from pointshape.cloud import attributes_of, points_of
    from pointshape.fusion import GridSpec, OccupancyParams, TouchModel, roi_from_points
    from pointshape.fusion import touch_map as build
    from pointshape.sources.tactile import select_contacts, touch_evidence

    t0 = time.perf_counter()
    samples = ctx.cloud(p.samples)
    attrs = attributes_of(samples)
    if "orientation" not in attrs:
        raise ConfigError(
            f"step {ctx.step}: cloud {p.samples!r} has no sensor orientations (use the "
            "cloud read_tracker makes)"
        )
    offset = ctx.result.get("sensor_offset_m") or [0.0, 0.0, 0.0]
    try:
        cand = _flagged(samples, ctx.cloud(p.contacts), "label")
        anc = cand if p.anchors is None else _flagged(samples, ctx.cloud(p.anchors), "label")
        touch = select_contacts(points_of(samples), cand, anc, p.near_m)
        contacts, swept = touch_evidence(
            points_of(samples),
            attrs["orientation"],
            offset,
            attrs["station"],
            attrs["time"],
            touch,
            ctx.frames.get("tracker", "world") if "tracker" in ctx.frames.frames else None,
            clearance_m=p.clearance_m,
            floor_rms_m=p.floor_rms_m,
            rms_per_speed_s=p.rms_per_speed_s,
            max_step_m=p.max_step_m,
        )
    except InputError as exc:
        raise exc.add_context(key=f"step {ctx.step}") from None
    if (p.roi_min is None) != (p.roi_max is None):
        raise ConfigError(f"step {ctx.step}: give both roi_min and roi_max, or neither")
    try:
        if p.roi_min is not None:
            lo, hi = np.asarray(p.roi_min), np.asarray(p.roi_max)
        else:
            if len(contacts) == 0:
                raise InputError("no contact to make the ROI from; give roi_min and roi_max")
            lo, hi = roi_from_points(contacts.points, p.roi_margin_m)
        spec = GridSpec.from_roi(lo, hi, p.voxel_size, p.max_voxels)
    except InputError as exc:  # the ROI and voxel size are the step's parameters
        raise ConfigError.from_error(exc, key=f"step {ctx.step}") from None
    params = OccupancyParams(**p.rule.model_dump())
    model = TouchModel(
        n_sigma=p.n_sigma,
        spread_m=p.spread_m,
        ball_m=p.ball_m,
        behind_m=p.behind_m,
        behind_weight=p.behind_weight,
    )
    state = fusion_state(ctx)
    state.spec, state.params = spec, params
    state.maps = {"tactile": build(contacts, swept, spec, params, model)}
    state.touch_points = contacts.points
    state.counts.update(n_samples=len(touch), n_contacts=len(contacts), n_swept_segments=len(swept))
    state.seconds["tactile"] = time.perf_counter() - t0


# --- stereo_map -----------------------------------------------------------------------------


class StereoMapParams(StepParams):
    """The stereo map of the current pair (read_stereo + disparity), on the touch map's grid."""

    op: Literal["stereo_map"] = "stereo_map"
    sigma_d_px: float = Field(0.25, gt=0, le=100, description="disparity standard deviation")
    min_depth_m: float = Field(0.0, ge=0)
    max_depth_m: float | None = Field(None, gt=0, description="default: no limit")
    horopter_only: bool = False
    n_sigma: float = Field(3.0, gt=0, le=10)
    step_fraction: float = Field(0.5, gt=0, le=1, description="ray sampling step / voxel")
    free_margin_sigma: float = Field(0.0, ge=0, le=10)
    hit_beats_miss: bool = False
    hit_min: float = Field(0.5, gt=0)
    behind_m: float = Field(0.02, ge=0, le=0.5, description="occupied depth behind a hit")
    behind_weight: float = Field(0.5, ge=0, le=10, description="per voxel length")


@register_step(StereoMapParams)
def stereo_map(ctx: RunContext, p: StereoMapParams) -> None:
    import math
    from pathlib import Path

    from pointshape.fusion import OccupancyMap, StereoModel
    from pointshape.fusion import stereo_map as build
    from pointshape.pipeline.steps.stereo import stereo_state
    from pointshape.sources.stereo import rays_from_disparity, rig_file_has_pose

    state = fusion_state(ctx)
    if state.spec is None:
        raise ConfigError(f"step {ctx.step}: needs the grid of a touch_map step before it")
    st = stereo_state(ctx)
    if st.rig is None or st.disparity is None:
        raise ConfigError(f"step {ctx.step}: needs read_stereo and disparity before it")
    rig_file = ctx.result.get("stereo", {}).get("rig")
    if rig_file is None or not rig_file_has_pose(Path(rig_file)):
        where = rig_file or "the calibrated rig"
        raise InputError(
            f"step {ctx.step}: {where} has no camera_left2world: fusion needs the left "
            "camera's pose in the world (tracker) frame"
        )
    if p.horopter_only and st.mask is None:
        raise ConfigError(f"step {ctx.step}: horopter_only needs a horopter step before it")
    t0 = time.perf_counter()
    rays = rays_from_disparity(
        st.disparity,
        st.rig,
        p.sigma_d_px,
        st.mask if p.horopter_only else None,
        p.min_depth_m,
        math.inf if p.max_depth_m is None else p.max_depth_m,
    )
    model = StereoModel(
        n_sigma=p.n_sigma,
        step_fraction=p.step_fraction,
        free_margin_sigma=p.free_margin_sigma,
        hit_beats_miss=p.hit_beats_miss,
        hit_min=p.hit_min,
        behind_m=p.behind_m,
        behind_weight=p.behind_weight,
    )
    m = build(rays, state.spec, state.params, model) if len(rays) else None
    if m is None:
        m = OccupancyMap(state.spec, state.params)
    e = rays.endpoints
    inside = np.all((e >= state.spec.roi_min) & (e <= state.spec.roi_max), axis=1)
    state.stereo_points = e[inside]
    state.counts.update(n_rays=len(rays), n_stereo_points_in_roi=int(inside.sum()))
    if not inside.any():
        state.notes.append("no stereo point inside the ROI: the stereo map holds free space only")
    if m.n_observed == 0:
        state.notes.append("the stereo map is empty (no ray crosses the ROI): fused = tactile")
    state.maps["stereo"] = m
    state.seconds["stereo"] = time.perf_counter() - t0


# --- fuse_maps ------------------------------------------------------------------------------


class FuseMapsParams(StepParams):
    """Fuse the per-sensor maps; meshes of the tactile, stereo and fused maps."""

    op: Literal["fuse_maps"] = "fuse_maps"
    smoothing_voxels: float = Field(1.0, ge=0, le=10, description="normalized convolution sigma")
    min_certainty: float = Field(0.3, gt=0, le=1, description="of all 8 corners of a cube")


@register_step(FuseMapsParams)
def fuse_maps(ctx: RunContext, p: FuseMapsParams) -> None:
    from pointshape.fusion import extract_surface, fuse

    state = fusion_state(ctx)
    if "tactile" not in state.maps:
        raise ConfigError(f"step {ctx.step}: needs a touch_map step before it")
    t0 = time.perf_counter()
    sensors = [state.maps[k] for k in ("tactile", "stereo") if k in state.maps]
    state.maps["fused"] = fuse(sensors)
    state.seconds["fuse"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for name in MAPS:
        if name in state.maps:
            state.meshes[name] = extract_surface(
                state.maps[name], p.smoothing_voxels, p.min_certainty
            )
    state.seconds["mesh"] = time.perf_counter() - t0
    spec = state.spec
    ctx.result["fusion"] = {
        "voxel_size_m": spec.voxel_size,
        "roi_min": spec.roi_min.tolist(),
        "roi_max": spec.roi_max.tolist(),
        "grid_shape": list(spec.shape),
        "update_rule": {
            "prob_hit": state.params.prob_hit,
            "prob_miss": state.params.prob_miss,
            "clamp_min": state.params.clamp_min,
            "clamp_max": state.params.clamp_max,
            "occupied": state.params.occupied,
        },
        **{
            name: {
                "n_observed": m.n_observed,
                "n_occupied": m.n_occupied,
                "n_mesh_vertices": int(len(state.meshes[name][0])),
                "n_mesh_triangles": int(len(state.meshes[name][1])),
            }
            for name, m in state.maps.items()
        },
        **state.counts,
        "stereo_empty": "stereo" not in state.maps or state.maps["stereo"].n_observed == 0,
        "notes": list(state.notes),
        "seconds": {k: round(v, 4) for k, v in state.seconds.items()},
    }


# --- export_fusion --------------------------------------------------------------------------

MESH_RGB = {"tactile": (0.85, 0.35, 0.3), "stereo": (0.3, 0.55, 0.85), "fused": (0.8, 0.72, 0.55)}


class ExportFusionParams(StepParams):
    """Write the maps, meshes and OctoMap file of the contract into the run folder."""

    op: Literal["export_fusion"] = "export_fusion"
    bt: bool = Field(True, description="also write fused.bt (OctoMap binary)")


@register_step(ExportFusionParams)
def export_fusion(ctx: RunContext, p: ExportFusionParams) -> None:
    from pointshape.fusion import (
        write_map_mesh,
        write_occupancy_bt,
        write_occupancy_npz,
        write_occupied_ply,
    )

    state = fusion_state(ctx)
    if "fused" not in state.maps:
        raise ConfigError(f"step {ctx.step}: needs a fuse_maps step before it")
    t0 = time.perf_counter()
    files = []
    for name in MAPS:
        m = state.maps.get(name)
        if m is None:
            from pointshape.fusion import OccupancyMap

            m = OccupancyMap(state.spec, state.params)
        write_occupancy_npz(ctx.output(f"{name}_occupancy.npz"), m)
        files.append(f"{name}_occupancy.npz")
        V, F = state.meshes.get(name, (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)))
        for fmt in ("ply", "obj"):  # every map's mesh in both formats (the contract)
            write_map_mesh(ctx.output(f"{name}_mesh.{fmt}"), V, F, MESH_RGB[name])
            files.append(f"{name}_mesh.{fmt}")
    write_occupied_ply(ctx.output("fused_occupancy.ply"), state.maps["fused"])
    files.append("fused_occupancy.ply")
    if p.bt:
        write_occupancy_bt(ctx.output("fused.bt"), state.maps["fused"])
        files.append("fused.bt")
    state.seconds["export"] = time.perf_counter() - t0
    fus = ctx.result.setdefault("fusion", {})
    fus["files"] = files
    fus.setdefault("seconds", {})["export"] = round(state.seconds["export"], 4)


# --- render_fusion --------------------------------------------------------------------------


class RenderFusionParams(StepParams):
    """PNGs: the fused mesh with touch and stereo points; the three maps; a slice."""

    op: Literal["render_fusion"] = "render_fusion"
    name: str = Field("fusion", pattern=r"^[A-Za-z0-9_.-]+$", description="file stem")
    views: list[Literal["iso", "front", "top"]] = Field(default_factory=lambda: ["iso"])
    width: int = Field(1280, ge=64, le=4096)
    height: int = Field(960, ge=64, le=4096)
    max_points: int = Field(8_000, ge=1, description="stereo points drawn (every k-th)")
    slice_axis: Literal["x", "y", "z"] = "x"
    slice_at_m: float | None = Field(None, description="default: the ROI's middle")


@register_step(RenderFusionParams)
def render_fusion(ctx: RunContext, p: RenderFusionParams) -> None:
    from pointshape.errors import RenderError
    from pointshape.fusion.plots import plot_maps, plot_slice, shaded_vertex_colors
    from pointshape.pipeline.steps.render import view_scenes
    from pointshape.render import INDEX_RGB, render_scenes

    state = fusion_state(ctx)
    if "fused" not in state.maps:
        raise ConfigError(f"step {ctx.step}: needs a fuse_maps step before it")
    clouds = []
    if state.touch_points is not None and len(state.touch_points):
        tp = state.touch_points
        clouds.append({"points": tp, "colors": np.tile(INDEX_RGB, (len(tp), 1)), "point_size": 4})
    if state.stereo_points is not None and len(state.stereo_points):
        sp = state.stereo_points[:: max(1, len(state.stereo_points) // p.max_points)]
        clouds.append(
            {"points": sp, "colors": np.tile((0.1, 0.65, 0.25), (len(sp), 1)), "point_size": 2}
        )
    V, F = state.meshes["fused"]
    # drawn unlit with its own shading: the renderer's head light washes lit meshes out
    shade = shaded_vertex_colors(V, F, MESH_RGB["fused"]) if len(F) else None
    meshes = (
        [{"vertices": V, "triangles": F, "vertex_colors": shade, "shading": "unlit"}]
        if len(F)
        else []
    )
    files, scenes = view_scenes(
        ctx,
        f"{p.name}_mesh",
        p.views,
        clouds=clouds,
        meshes=meshes,
        width=p.width,
        height=p.height,
        trim=0.0,
    )
    try:
        if clouds or meshes:
            render_scenes(scenes)
        else:
            files = []
    except RenderError as exc:
        raise exc.add_context(key=f"step {ctx.step}") from None
    maps = {k: state.maps[k] for k in MAPS if k in state.maps}
    plot_maps(ctx.output(f"{p.name}_maps.png"), maps)
    plot_slice(ctx.output(f"{p.name}_slice.png"), state.maps["fused"], p.slice_axis, p.slice_at_m)
    files += [f"{p.name}_maps.png", f"{p.name}_slice.png"]
    for f in files:
        ctx.result.setdefault("renders", []).append({"file": f, "step": ctx.step})
