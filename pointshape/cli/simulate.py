"""``pointshape simulate OBJECT.yaml --out DIR``: a simulated grasp-exploration recording."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from pointshape.cli.app import app, print_json_line


class _Units(StrEnum):
    cm = "cm"
    inch = "in"
    m = "m"


@app.command()
def simulate(
    object_file: Annotated[
        Path,
        typer.Argument(
            metavar="OBJECT.yaml",
            help="Object file (configs/objects/*.yaml, metres) or the name of one (wine_bottle).",
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder (replaced atomically).")],
    seed: Annotated[
        int, typer.Option(help="Random seed; the same seed gives identical files.")
    ] = 0,
    duration: Annotated[float, typer.Option(help="Length of the recording, seconds.")] = 60.0,
    rate: Annotated[
        float, typer.Option(help="Frame rate, Hz (one line per station per frame).")
    ] = 15.0,
    units: Annotated[
        _Units, typer.Option(help="Length unit of the Liberty ASCII file.")
    ] = _Units.cm,
    sensor_offset_mm: Annotated[
        float,
        typer.Option(
            "--sensor-offset-mm", help="Sensor height above the skin contact (fingernail), mm."
        ),
    ] = 6.0,
    json_: Annotated[
        bool, typer.Option("--json", help="Print a JSON summary as the last line.")
    ] = False,
) -> None:
    """Simulate two fingertips exploring an object; write DIR/recording.txt and DIR/truth.json.

    The recording is Liberty ASCII (stations 1 = thumb, 2 = index; sensor poses in the
    tracker frame); truth.json holds the object's primitives (metres, world frame), the
    sensor offset and which samples are approach, retreat, transitions and lift-offs.
    """
    from pointshape.errors import ConfigError
    from pointshape.io.outdir import staged_output_dir
    from pointshape.sim import load_object, resolve_object, simulate_exploration
    from pointshape.sim.writer import write_simulation

    if seed < 0:
        raise ConfigError(f"--seed: expected a non-negative integer, got {seed}")
    if not 0.0 < duration <= 3600.0:
        raise ConfigError(f"--duration: expected seconds in (0, 3600], got {duration:g}")
    if not 0.0 < rate <= 1000.0:
        raise ConfigError(f"--rate: expected Hz in (0, 1000], got {rate:g}")
    if not 0.0 <= sensor_offset_mm <= 50.0:
        raise ConfigError(f"--sensor-offset-mm: expected mm in [0, 50], got {sensor_offset_mm:g}")
    path = resolve_object(object_file)
    obj = load_object(path)
    sim = simulate_exploration(
        obj, duration_s=duration, rate_hz=rate, sensor_offset_m=sensor_offset_mm / 1000.0, seed=seed
    )
    with staged_output_dir(out, inputs=[path]) as staging:
        write_simulation(staging, sim, units=units.value)
    truth = sim.truth
    n_frames = truth["n_frames"]
    counts = ", ".join(f"{p['name']} {p['n_samples']}" for p in truth["primitives"])
    typer.echo(
        f"{obj.name}: {n_frames} frames x 2 stations = {truth['n_samples']} samples "
        f"({duration:g} s at {rate:g} Hz, seed {seed}); on the surface: {counts}; "
        f"{truth['n_outlier_samples']} outlier samples"
    )
    typer.echo(
        f"wrote {out / 'recording.txt'} (Liberty ASCII, {units.value}) and {out / 'truth.json'}"
    )
    if json_:
        print_json_line(
            {
                "object": obj.name,
                "out": str(out),
                "recording": str(out / "recording.txt"),
                "truth": str(out / "truth.json"),
                "n_samples": truth["n_samples"],
                "n_outlier_samples": truth["n_outlier_samples"],
                "seed": seed,
                "units": units.value,
            }
        )
