"""Tracker-camera calibration steps (paper V-B): markers -> Arun -> error against N -> overlay.

The steps share their state through the run context: ``detect_markers`` keeps the
session's rig in ``ctx.tracker_camera.rig`` and puts a
cloud (default ``markers``, frame ``camera_left``) of triangulated marker centres
with the per-point attributes ``tracker`` (n, 3), ``uv_left`` (n, 2),
``uv_right`` (n, 2) and ``position`` (row of the session CSV);
``calibrate_tracker_camera`` adds ``tracker -> camera_left`` to ``ctx.frames`` and keeps its
inlier mask in ``ctx.tracker_camera`` (the error-against-N curve uses those pairs);
``result["tracker_camera"]`` collects the numbers (and the rig file used).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from pointshape.calibration.marker import MarkerDetection, MarkerDetectionFields
from pointshape.errors import ConfigError
from pointshape.io.pairs import Pairs
from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import StepParams, register_step
from pointshape.rig import StereoRig

_NAME = r"^[A-Za-z0-9_.-]+$"


def _section(ctx: RunContext) -> dict[str, Any]:
    return ctx.result.setdefault("tracker_camera", {})


def _rig(ctx: RunContext, rig: str | None) -> StereoRig:
    """The rig a step names, else the one ``detect_markers`` used, else the stereo steps' rig."""
    from pointshape.calibration.rig import load_rig

    if rig is not None:
        path = ctx.resolve(rig)
        ctx.add_input(path)
        return load_rig(path)
    if ctx.tracker_camera.rig is not None:
        return ctx.tracker_camera.rig
    if ctx.stereo.rig is not None:
        return ctx.stereo.rig
    raise ConfigError(
        f"step {ctx.step}: no stereo rig; set 'rig:' or run detect_markers (or read_stereo) first"
    )


def _pairs(ctx: RunContext, name: str) -> Pairs:
    from pointshape.cloud import attributes_of, points_of

    pcd = ctx.cloud(name)
    attrs = attributes_of(pcd)
    missing = [k for k in ("tracker", "uv_left", "uv_right") if k not in attrs]
    if missing:
        raise ConfigError(
            f"step {ctx.step}: cloud {name!r} lacks attribute(s) "
            f"{', '.join(missing)}; make it with detect_markers"
        )
    return Pairs(
        attrs["tracker"].astype(np.float64),
        points_of(pcd),
        attrs["uv_left"].astype(np.float64),
        attrs["uv_right"].astype(np.float64),
    )


class DetectMarkersParams(StepParams, MarkerDetectionFields):
    """Find the white-tape marker in each stereo pair of a session and triangulate it.

    The detector's keys (``select``, ``threshold``, ``min_area``, ...) and their bounds are
    :class:`~pointshape.calibration.marker.MarkerDetectionFields`.
    """

    op: Literal["detect_markers"] = "detect_markers"
    session: str | None = Field(None, description="session folder (default: the run's input)")
    rig: str | None = Field(None, description="rig JSON/YAML (default: the session's rig.json)")
    output: str = "markers"
    on_missing: Literal["skip", "raise"] = "skip"
    pairs_name: str = Field("pairs", pattern=_NAME, description="stem of the pairs CSV")


@register_step(DetectMarkersParams)
def detect_markers(ctx: RunContext, p: DetectMarkersParams) -> None:
    from pointshape.calibration.session import load_session, observe_session
    from pointshape.cloud import to_cloud
    from pointshape.io.pairs import write_pairs_csv

    folder = ctx.resolve(p.session) if p.session is not None else ctx.require_input()
    session = load_session(folder, None if p.rig is None else ctx.resolve(p.rig))
    ctx.add_input(folder)
    detection = MarkerDetection(**p.model_dump(include=set(MarkerDetection.model_fields)))
    obs = observe_session(session, on_missing=p.on_missing, detection=detection)
    pairs = obs.pairs
    ctx.put_cloud(
        p.output,
        to_cloud(
            pairs.camera,
            tracker=pairs.tracker,
            uv_left=pairs.uv_left,
            uv_right=pairs.uv_right,
            position=obs.index.astype(np.int32),
        ),
        "camera_left",
    )
    write_pairs_csv(ctx.output(f"{p.pairs_name}.csv"), pairs)
    ctx.tracker_camera.rig = session.rig
    ctx.add_input(session.rig_path)
    ctx.result.setdefault("n_points", len(pairs))
    sec = _section(ctx)
    sec.update(
        {
            "session": str(session.folder),
            "rig": str(session.rig_path),
            "n_positions": len(session.left),
            "n_detected": len(pairs),
            "skipped": obs.skipped,
            "triangulation_mean_px": float(obs.triangulation_px.mean()),
        }
    )
    if session.tracker2camera_truth is not None:
        sec["tracker2camera_truth"] = session.tracker2camera_truth.tolist()
    if session.marker_truth is not None:
        err = np.linalg.norm(pairs.camera - session.marker_truth[obs.index], axis=1)
        sec["triangulation_error_m"] = {"mean": float(err.mean()), "max": float(err.max())}


class CalibrateTrackerCameraParams(StepParams):
    """Arun's least-squares tracker2camera from the marker pairs (+ RANSAC)."""

    op: Literal["calibrate_tracker_camera"] = "calibrate_tracker_camera"
    markers: str = "markers"
    rig: str | None = Field(None, description="default: the rig detect_markers used")
    ransac_threshold_mm: float | None = Field(None, gt=0, le=1000)
    max_trials: int = Field(1000, ge=1, le=1_000_000)
    name: str = Field("tracker_camera", pattern=_NAME, description="stem of the JSON output")


@register_step(CalibrateTrackerCameraParams)
def calibrate_tracker_camera_step(ctx: RunContext, p: CalibrateTrackerCameraParams) -> None:
    from pointshape.calibration.tracker_camera import calibrate_tracker_camera, calibration_summary
    from pointshape.io.outdir import atomic_write_json

    pairs = _pairs(ctx, p.markers)
    rig = _rig(ctx, p.rig)
    threshold = None if p.ransac_threshold_mm is None else p.ransac_threshold_mm / 1000.0
    cal = calibrate_tracker_camera(
        pairs.tracker,
        pairs.camera,
        ransac_threshold_m=threshold,
        max_trials=p.max_trials,
        random_state=ctx.seed,
    )
    summary = calibration_summary(cal, pairs, rig, rig.tracker2camera)
    ctx.tracker_camera.markers, ctx.tracker_camera.inliers = p.markers, cal.inlier_mask
    ctx.frames.add("tracker", "camera_left", cal.tracker2camera)
    _section(ctx).update(summary)
    atomic_write_json(ctx.output(f"{p.name}.json"), summary)


class ErrorVsNParams(StepParams):
    """Reprojection error against the number of points used (the paper's Fig. 12)."""

    op: Literal["tracker_camera_error_vs_n"] = "tracker_camera_error_vs_n"
    markers: str = "markers"
    rig: str | None = None
    n_min: int = Field(3, ge=3, le=100_000)
    n_max: int | None = Field(None, ge=3, le=100_000)
    repeats: int = Field(20, ge=1, le=10_000)
    evaluate: Literal["all", "held_out"] = "all"
    name: str = Field("error_vs_n", pattern=_NAME, description="stem of the CSV/JSON/PNG")


@register_step(ErrorVsNParams)
def tracker_camera_error_vs_n(ctx: RunContext, p: ErrorVsNParams) -> None:
    from pointshape.calibration.tracker_camera import inlier_error_vs_n
    from pointshape.io.outdir import atomic_write_json, atomic_write_text
    from pointshape.render.calibration import plot_error_vs_n

    pairs = _pairs(ctx, p.markers)
    rig = _rig(ctx, p.rig)
    state = ctx.tracker_camera
    curve = inlier_error_vs_n(
        pairs,
        rig,
        state.inliers if state.markers == p.markers else None,
        n_min=p.n_min,
        n_max=p.n_max,
        n_repeats=p.repeats,
        evaluate=p.evaluate,
        reference=rig.tracker2camera,
        random_state=ctx.seed,
    )
    atomic_write_text(ctx.output(f"{p.name}.csv"), curve.to_csv())
    atomic_write_json(ctx.output(f"{p.name}.json"), curve.to_json())
    plot_error_vs_n(curve, ctx.output(f"{p.name}.png"))
    _section(ctx)["error_vs_n"] = curve.table()


class FingertipOverlayParams(StepParams):
    """Fingertip points reprojected into a camera image (the paper's Fig. 13).

    Uses the run's ``tracker -> camera_left`` transform (from
    ``calibrate_tracker_camera``, or chained through the run's frames), else the rig
    file's ``tracker2camera``.
    """

    op: Literal["fingertip_overlay"] = "fingertip_overlay"
    image: str = Field(description="image of the camera to draw on (path)")
    camera: Literal["left", "right"] = "left"
    rig: str | None = None
    cloud: str | None = Field(
        None,
        description="cloud with a 'station' attribute (any frame "
        "that ctx.frames links to camera_left)",
    )
    recording: str | None = Field(None, description="tracker recording (tracker frame)")
    units: Literal["in", "cm", "m"] | None = Field(
        None, description="unit of the recording (--units overrides it)"
    )
    thumb_station: int = Field(1, ge=0, le=255)
    index_station: int = Field(2, ge=0, le=255)
    radius_px: int = Field(2, ge=1, le=50)
    name: str = Field("fingertips_overlay", pattern=_NAME, description="PNG stem")


@register_step(FingertipOverlayParams)
def fingertip_overlay_step(ctx: RunContext, p: FingertipOverlayParams) -> None:
    from pointshape.cloud import attributes_of, points_of
    from pointshape.frames import transform_points
    from pointshape.io.images import read_image, write_image
    from pointshape.render.calibration import fingertip_overlay

    if (p.cloud is None) == (p.recording is None):
        raise ConfigError(f"step {ctx.step}: give exactly one of 'cloud' or 'recording'")
    if p.cloud is not None:
        pcd = ctx.cloud(p.cloud)
        attrs = attributes_of(pcd)
        if "station" not in attrs:
            raise ConfigError(f"step {ctx.step}: cloud {p.cloud!r} has no 'station' attribute")
        station = attrs["station"].reshape(-1)
        frame = ctx.cloud_frames.get(p.cloud, "world")
        pts = transform_points(ctx.frames.get(frame, "tracker"), points_of(pcd))
    else:
        from pointshape.io.tracker import read_tracker

        path = ctx.resolve(p.recording)
        units = ctx.units or p.units
        if units is None:
            raise ConfigError(
                f"step {ctx.step}: set 'units' (in, cm or m) of {path} or pass --units"
            )
        ctx.add_input(path)
        rec = read_tracker(path, units=units)
        station, pts = rec.station, rec.position
    image_path = ctx.resolve(p.image)
    ctx.add_input(image_path)
    image = read_image(image_path, "color")
    rig = _rig(ctx, p.rig)
    try:
        tracker2camera, source = ctx.frames.get("tracker", "camera_left"), "run frames"
    except ConfigError:
        if rig.tracker2camera is None:
            raise ConfigError(
                f"step {ctx.step}: no tracker2camera: run calibrate_tracker_camera "
                "first or use a rig file that has tracker2camera"
            ) from None
        tracker2camera, source = rig.tracker2camera, "rig"
    drawn, counts = fingertip_overlay(
        image,
        pts[station == p.thumb_station],
        pts[station == p.index_station],
        tracker2camera,
        rig,
        p.camera,
        p.radius_px,
    )
    write_image(ctx.output(f"{p.name}.png"), drawn)
    _section(ctx)["overlay"] = {
        "image": str(image_path),
        "file": f"{p.name}.png",
        "tracker2camera": source,
        "thumb_points_drawn": counts[0],
        "index_points_drawn": counts[1],
    }
