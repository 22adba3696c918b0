"""Stereo steps: calibrate, read a pair and its rig, disparity, horopter, cloud, images.

The steps hand images, the rig and the disparity map on through the run context's
typed slot ``ctx.stereo`` (:class:`~pointshape.pipeline.context.StereoState`). Clouds go
into ``ctx.clouds`` as usual, and the rig's ``camera_left2world`` (and ``tracker2camera``)
into ``ctx.frames``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from pointshape.errors import ConfigError
from pointshape.pipeline.context import RunContext, StereoState
from pointshape.pipeline.registry import StepParams, register_step
from pointshape.rig import StereoRig


def stereo_state(ctx: RunContext) -> StereoState:
    """The run's :class:`~pointshape.pipeline.context.StereoState` (``ctx.stereo``)."""
    return ctx.stereo


def _need(ctx: RunContext, what: str, earlier: str) -> Any:
    value = getattr(stereo_state(ctx), what)
    if value is None:
        raise ConfigError(
            f"step {ctx.step}: needs the stereo {what}, which no earlier step "
            f"produced (add {earlier} before it)"
        )
    return value


def _input_dir(ctx: RunContext) -> Path:
    inp = ctx.require_input()
    return inp if inp.is_dir() else inp.parent


def _resolve_in_input(ctx: RunContext, name: str) -> Path:
    p = Path(name).expanduser()
    return p if p.is_absolute() else _input_dir(ctx) / p


def _register_frames(ctx: RunContext, rig: StereoRig) -> None:
    ctx.frames.add("camera_left", "world", rig.camera_left2world)
    ctx.frames.add("camera_right", "world", rig.camera_right2world)
    if rig.tracker2camera is not None:
        ctx.frames.add("tracker", "camera_left", rig.tracker2camera)


# --- calibrate_stereo -----------------------------------------------------------------------


class CalibrateStereoParams(StepParams):
    """Chessboard stereo calibration of the left<N>/right<N> images in the input folder."""

    op: Literal["calibrate_stereo"] = "calibrate_stereo"
    board: tuple[int, int] = Field((9, 6), description="inner corners (columns, rows)")
    square: float = Field(0.030, gt=0, le=10, description="square side, metres")
    fix_k3: bool = True
    min_views: int = Field(3, ge=1, le=1000)
    name: str = Field(
        "stereo_calibration",
        pattern=r"^[A-Za-z0-9_.-]+$",
        description="stem of the .yml and .json files",
    )


@register_step(CalibrateStereoParams)
def calibrate_stereo(ctx: RunContext, p: CalibrateStereoParams) -> None:
    from pointshape.calibration.stereo import calibrate_stereo as calibrate
    from pointshape.io.images import find_stereo_pairs, read_stereo_pair

    folder = _input_dir(ctx)
    pairs, unmatched = find_stereo_pairs(folder)
    for pair in pairs:
        ctx.add_input(pair[0])
        ctx.add_input(pair[1])
    calib = calibrate(pairs, p.board, p.square, fix_k3=p.fix_k3, min_views=p.min_views)
    for key in ("yml", "json"):
        ctx.output(f"{p.name}.{key}")
    calib.save(ctx.out_dir, stem=p.name)
    state = stereo_state(ctx)
    state.rig = calib.to_rig()
    first = next(pr for pr in pairs if pr[0].name == calib.views_used[0])
    state.left, state.right = state.rig.rectify(*read_stereo_pair(*first))
    _register_frames(ctx, state.rig)
    ctx.result["stereo_calibration"] = {
        "rms_px": calib.rms_px,
        "baseline_m": calib.baseline_m,
        "fx_left_px": float(calib.K_left[0, 0]),
        "fx_right_px": float(calib.K_right[0, 0]),
        "epipolar_error_px": calib.epipolar_error_px,
        "rectified_y_error_px": calib.rectified_y_error_px,
        "views_used": calib.views_used,
        "views_skipped": calib.views_skipped,
        "unmatched_images": unmatched,
        "files": [f"{p.name}.yml", f"{p.name}.json"],
    }


# --- read_stereo ----------------------------------------------------------------------------


class ReadStereoParams(StepParams):
    """Read a stereo pair and its rig (relative paths: in the input folder)."""

    op: Literal["read_stereo"] = "read_stereo"
    left: str = "left.png"
    right: str = "right.png"
    rig: str = Field("rig.json", description="rig JSON, calibration JSON or rig config YAML")
    rectify: bool = Field(
        True,
        description="undistort and rectify with the rig (false: the images are rectified already)",
    )
    vergence_deg: float | None = Field(
        None,
        gt=-90,
        lt=90,
        description="vergence the images were taken at, when "
        "the rig file holds another (StereoRig.with_vergence)",
    )


@register_step(ReadStereoParams)
def read_stereo(ctx: RunContext, p: ReadStereoParams) -> None:
    from pointshape.calibration.rig import load_rig
    from pointshape.errors import DataFormatError
    from pointshape.io.images import read_stereo_pair

    left, right = _resolve_in_input(ctx, p.left), _resolve_in_input(ctx, p.right)
    rig_path = _resolve_in_input(ctx, p.rig)
    img_l, img_r = read_stereo_pair(left, right)
    rig = load_rig(rig_path)
    if p.vergence_deg is not None:
        rig = rig.with_vergence(p.vergence_deg)
    h, w = img_l.shape[:2]
    if (w, h) != rig.image_size:
        raise DataFormatError(
            f"images are {w}x{h} but the rig {rig_path.name} is for "
            f"{rig.image_size[0]}x{rig.image_size[1]}",
            path=left,
        )
    for path in (left, right, rig_path):
        ctx.add_input(path)
    state = stereo_state(ctx)
    state.rig = rig
    state.left, state.right = rig.rectify(img_l, img_r) if p.rectify else (img_l, img_r)
    state.disparity = state.mask = None
    _register_frames(ctx, rig)
    ctx.result["stereo"] = {
        "left": str(left),
        "right": str(right),
        "rig": str(rig_path),
        "image_size": [w, h],
        "baseline_m": rig.baseline_m,
        "vergence_deg": rig.vergence_deg,
    }


# --- disparity ------------------------------------------------------------------------------


class DisparityParams(StepParams):
    """Disparity of the rectified pair (see ``pointshape.sources.stereo.compute_disparity``)."""

    op: Literal["disparity"] = "disparity"
    method: Literal["sgbm", "bm"] = "sgbm"
    num_disparities: int = Field(64, ge=16, le=1024, multiple_of=16)
    nearest_m: float | None = Field(
        None,
        gt=0,
        description="derive num_disparities from the rig so that depths down to this are matched",
    )
    block_size: int | None = Field(None, ge=1, le=255)
    min_disparity: int = Field(0, ge=-1024, le=1024)
    lr_max_diff: int | None = Field(1, ge=0, le=1000)
    uniqueness_ratio: int = Field(10, ge=0, le=100)
    speckle_window: int = Field(100, ge=0, le=100000)
    speckle_range: int = Field(2, ge=0, le=1000)
    fill_holes: bool = True
    max_hole_px: int | None = Field(None, ge=0, description="default: num_disparities")
    median_size: Literal[0, 1, 3, 5] = 5
    full_width: bool = True
    sgbm_paths: Literal[3, 5, 8] = Field(
        3, description="SGBM aggregation paths: 3 (3-way, fast), 5, 8 (no slant lag, 3x time)"
    )


@register_step(DisparityParams)
def disparity(ctx: RunContext, p: DisparityParams) -> None:
    from pointshape.sources.stereo import compute_disparity, num_disparities_for

    left = _need(ctx, "left", "read_stereo")
    right = _need(ctx, "right", "read_stereo")
    nd = p.num_disparities
    if p.nearest_m is not None:
        nd = min(num_disparities_for(_need(ctx, "rig", "read_stereo"), p.nearest_m), 1024)
    kwargs = p.model_dump(
        exclude={"op", "id", "method", "num_disparities", "block_size", "nearest_m"}
    )
    d = compute_disparity(left, right, p.method, nd, p.block_size, **kwargs)
    state = stereo_state(ctx)
    state.disparity, state.mask = d, None
    known = np.isfinite(d)
    ctx.result.setdefault("stereo", {})["disparity"] = {
        "method": p.method,
        "sgbm_paths": p.sgbm_paths if p.method == "sgbm" else None,
        "num_disparities": nd,
        "coverage": float(known.mean()),
        "median_px": float(np.median(d[known])) if known.any() else None,
    }


# --- horopter -------------------------------------------------------------------------------


class HoropterParams(StepParams):
    """Keep the pixels in front of the horopter (inside the Vieth-Mueller circle)."""

    op: Literal["horopter"] = "horopter"
    fixation_distance_m: float | None = Field(
        None, gt=0, le=1e4, description="default: from the rig"
    )
    surface: Literal["vieth_mueller", "fronto_parallel"] = "vieth_mueller"
    median_size: int = Field(5, ge=0, le=51, description="0 or 1 = off, else odd")
    min_region_px: int = Field(100, ge=0)

    @field_validator("median_size")
    @classmethod
    def _odd(cls, v: int) -> int:
        # checked here too (horopter_mask checks it), so the error names the file, line, key
        if v > 1 and v % 2 == 0:
            raise ValueError(f"median_size must be 0, 1 or an odd number >= 3, got {v}")
        return v


@register_step(HoropterParams)
def horopter(ctx: RunContext, p: HoropterParams) -> None:
    from pointshape.sources.stereo import horopter_disparity, horopter_mask

    d = _need(ctx, "disparity", "disparity")
    rig = _need(ctx, "rig", "read_stereo")
    mask = horopter_mask(d, rig, p.fixation_distance_m, p.surface, p.median_size, p.min_region_px)
    stereo_state(ctx).mask = mask
    zf = rig.fixation_distance if p.fixation_distance_m is None else p.fixation_distance_m
    ctx.result.setdefault("stereo", {})["horopter"] = {
        "fixation_distance_m": zf,
        "surface": p.surface,
        "disparity_px": horopter_disparity(rig, zf),
        "kept_fraction": float(mask.mean()),
    }


# --- stereo_cloud ---------------------------------------------------------------------------


class StereoCloudParams(StepParams):
    """Disparity to a coloured point cloud, stored under ``output`` in ``frame``."""

    op: Literal["stereo_cloud"] = "stereo_cloud"
    output: str = "stereo"
    frame: Literal["world", "camera_left"] = "world"
    horopter_only: bool = Field(False, description="only the pixels the horopter step kept")
    min_depth_m: float = Field(0.0, ge=0)
    max_depth_m: float | None = Field(None, gt=0, description="default: no limit")


@register_step(StereoCloudParams)
def stereo_cloud(ctx: RunContext, p: StereoCloudParams) -> None:
    from pointshape.cloud import n_points
    from pointshape.errors import InputError
    from pointshape.sources.stereo import cloud_from_disparity

    d = _need(ctx, "disparity", "disparity")
    rig = _need(ctx, "rig", "read_stereo")
    mask = _need(ctx, "mask", "horopter") if p.horopter_only else None
    max_depth = math.inf if p.max_depth_m is None else p.max_depth_m
    if max_depth <= p.min_depth_m:
        raise ConfigError(
            f"step {ctx.step}: max_depth_m {p.max_depth_m} must exceed min_depth_m {p.min_depth_m}"
        )
    pcd = cloud_from_disparity(
        d, rig, stereo_state(ctx).left, mask, p.frame, p.min_depth_m, max_depth
    )
    n = n_points(pcd)
    if n == 0:
        raise InputError(
            f"step {ctx.step}: no pixel gave a 3-D point (no disparity, or none "
            f"in the depth range {p.min_depth_m}..{max_depth} m)"
        )
    ctx.put_cloud(p.output, pcd, p.frame)
    ctx.result.setdefault("stereo", {})["cloud"] = {
        "name": p.output,
        "frame": p.frame,
        "n_points": n,
    }


# --- export_image ---------------------------------------------------------------------------


class ExportImageParams(StepParams):
    """Write one of the stereo images as PNG into the run folder."""

    op: Literal["export_image"] = "export_image"
    image: Literal["left", "right", "rectified_pair", "disparity", "horopter_mask", "segmented"] = (
        "disparity"
    )
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9_.-]+$", description="file stem")
    lines: int = Field(16, ge=0, le=200, description="rectified_pair: horizontal lines")


@register_step(ExportImageParams)
def export_image(ctx: RunContext, p: ExportImageParams) -> None:
    from pointshape.io.images import disparity_to_color, side_by_side, write_image
    from pointshape.sources.stereo import segment_image

    earlier = "read_stereo or calibrate_stereo"
    if p.image == "left":
        img = _need(ctx, "left", earlier)
    elif p.image == "right":
        img = _need(ctx, "right", earlier)
    elif p.image == "rectified_pair":
        img = side_by_side(_need(ctx, "left", earlier), _need(ctx, "right", earlier), p.lines)
    elif p.image == "disparity":
        img = disparity_to_color(_need(ctx, "disparity", "disparity"))
    elif p.image == "horopter_mask":
        img = _need(ctx, "mask", "horopter").astype(np.uint8) * 255
    else:
        img = segment_image(_need(ctx, "left", earlier), _need(ctx, "mask", "horopter"))
    filename = f"{p.name or p.image}.png"
    write_image(ctx.output(filename), img)
    ctx.result.setdefault("images", []).append(filename)
