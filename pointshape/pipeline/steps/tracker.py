"""Pipeline step ``read_tracker``: tracker recording -> world-frame cloud of contact points."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import StepParams, register_step


class ReadTrackerParams(StepParams):
    """Read the run's input (a tracker file, or a folder holding exactly one)."""

    op: Literal["read_tracker"] = "read_tracker"
    device: str = Field(
        "../configs/devices/polhemus_liberty.yaml",
        description="device YAML, relative to the pipeline file",
    )
    format: Literal["auto", "liberty-ascii", "liberty-binary", "csv"] = "auto"
    units: Literal["in", "cm", "m"] | None = Field(
        None, description="unit of the file; None: the device config's; --units overrides"
    )
    on_error: Literal["raise", "skip"] = "raise"
    sample_rate_hz: float | None = Field(
        None, gt=0, le=100_000, description="None: the device config's"
    )
    sensor_offset_m: list[float] | None = Field(
        None,
        min_length=3,
        max_length=3,
        description="sensor -> skin contact in the sensor frame, m; None: the device's",
    )
    output: str = Field("points", min_length=1, description="name of the cloud made")

    @field_validator("sensor_offset_m")
    @classmethod
    def _offset(cls, v: list[float] | None) -> list[float] | None:
        from pointshape.io.tracker import check_sensor_offset_m

        return check_sensor_offset_m(v)


@register_step(ReadTrackerParams)
def read_tracker(ctx: RunContext, p: ReadTrackerParams) -> None:
    from pointshape.io.tracker import find_tracker_file, load_device_config
    from pointshape.io.tracker import read_tracker as read
    from pointshape.sources.tactile import recording_to_cloud

    device_path = ctx.resolve(p.device)
    device = load_device_config(device_path)
    ctx.add_input(device_path)
    path = ctx.require_input()
    if path.is_dir():
        path = find_tracker_file(path)
    ctx.add_input(path)
    units = ctx.units or p.units or device.units
    offset = p.sensor_offset_m if p.sensor_offset_m is not None else device.sensor_offset_m
    rec = read(
        path,
        p.format,
        units=units,
        device=device,
        on_error=p.on_error,
        sample_rate_hz=p.sample_rate_hz,
    )
    T = device.tracker2world_matrix
    ctx.frames.add("tracker", "world", T)
    ctx.put_cloud(p.output, recording_to_cloud(rec, T, offset), "world")
    ctx.result["n_points"] = len(rec)
    ctx.result["n_skipped_lines"] = rec.n_skipped
    ctx.result["units"] = units
    ctx.result["stations"] = {str(s): device.stations.get(s, "") for s in rec.stations}
    ctx.result["duration_s"] = float(rec.time.max() - rec.time.min())
    ctx.result["tracker_file"] = str(path)
    ctx.result["sensor_offset_m"] = offset
