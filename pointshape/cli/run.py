"""``pointshape run PIPELINE.yaml``: validate a pipeline and run it into a run folder."""

from __future__ import annotations

import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from pointshape.cli.app import app


class UnitChoice(StrEnum):
    inch = "in"
    cm = "cm"
    m = "m"


@app.command()
def run(
    pipeline: Annotated[Path, typer.Argument(help="Pipeline YAML file (see pipelines/).")],
    input: Annotated[
        Path | None,
        typer.Option("--input", "-i", help="Input file or folder (overrides the pipeline's)."),
    ] = None,
    units: Annotated[
        UnitChoice | None,
        typer.Option(help="Length unit of the tracker recording (overrides the device config)."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Run folder (default: outputs/<pipeline name>)."),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Override a parameter: key.path=value (step id or op first).",
            metavar="KEY=VALUE",
        ),
    ] = None,
    allow_input_folder: Annotated[
        bool,
        typer.Option(help="Allow --out inside the input's folder (never replaces user files)."),
    ] = False,
) -> None:
    """Run a YAML pipeline; writes result.json, manifest.json, renders and exports."""
    from pointshape.errors import ConfigError
    from pointshape.pipeline import load_pipeline, run_pipeline

    pipe = load_pipeline(pipeline, set_ or [])
    if input is not None and not input.exists():
        raise ConfigError(f"--input {input}: no such file or folder")
    out_dir = out if out is not None else Path("outputs") / pipe.name
    report = run_pipeline(
        pipe,
        out_dir,
        input_path=input,
        units=units.value if units else None,
        argv=sys.argv,
        allow_input_folder=allow_input_folder,
    )
    n_prims = len(report.result.get("primitives", []))
    total = sum(report.step_seconds.values())
    parts = []
    if "n_points" in report.result:
        parts.append(f"{report.result['n_points']} points")
    if "n_outliers" in report.result:
        parts.append(f"{report.result['n_outliers']} outliers")
    if "primitives" in report.result:
        kinds = ", ".join(p["type"] for p in report.result["primitives"]) or "none"
        parts.append(f"{n_prims} primitive{'' if n_prims == 1 else 's'} ({kinds})")
    parts.append(f"{len(report.step_seconds)} steps in {total:.2f} s")
    typer.echo(f"{pipe.name}: {', '.join(parts)}")
    typer.echo(f"results in {report.out_dir}/ (result.json, manifest.json, renders and exports)")
