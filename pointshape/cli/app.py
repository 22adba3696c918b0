"""The Typer application and its command groups; commands live in sibling modules."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="pointshape",
    help="Object shape retrieval from grasp exploration (tracker + stereo point clouds).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
evaluate_app = typer.Typer(help="Score components against known answers.", no_args_is_help=True)
calibrate_app = typer.Typer(
    help="Calibrate the stereo rig and the tracker-camera transform.", no_args_is_help=True
)
app.add_typer(evaluate_app, name="evaluate")
app.add_typer(calibrate_app, name="calibrate")


def print_json_line(obj) -> None:
    """Print one JSON object on one line (the machine-readable last line of ``--json``)."""
    import json

    typer.echo(json.dumps(obj, allow_nan=False, separators=(",", ":")))
