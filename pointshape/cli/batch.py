"""``pointshape batch PIPELINE.yaml INPUT... --out DIR``: one pipeline over many sessions."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from pointshape.cli.app import app
from pointshape.cli.run import UnitChoice


class _PlainProgress:
    """One line per finished session (when the output is not a terminal)."""

    def __init__(self) -> None:
        self.done = 0
        self.failed = 0
        self.total = 0

    def start(self, total: int, skipped: int, dashboard: str | None) -> None:
        self.total, self.done = total, skipped
        todo = total - skipped
        typer.echo(
            f"batch: {total} sessions, {skipped} complete (skipped), {todo} to run", err=True
        )
        if dashboard:
            typer.echo(f"dashboard: {dashboard}", err=True)

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row["status"] not in ("ok", "skipped")
        secs = "" if row.get("seconds") is None else f" {row['seconds']:.2f} s"
        err = f": {row['error']}" if row.get("error") else ""
        typer.echo(f"[{self.done}/{self.total}] {row['status']} {row['run']}{secs}{err}", err=True)

    def close(self) -> None:
        pass


class _RichProgress(_PlainProgress):
    """A rich progress bar: counts, failures, ETA; errors printed above it."""

    def __init__(self) -> None:
        super().__init__()
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.console = Console(stderr=True)
        self.bar = Progress(
            TextColumn("batch"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failed]} failed"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=self.console,
        )
        self.task = None

    def start(self, total: int, skipped: int, dashboard: str | None) -> None:
        self.total, self.done = total, skipped
        if dashboard:
            self.console.print(f"dashboard: {dashboard}")
        if skipped:
            self.console.print(f"{skipped} of {total} sessions complete (skipped)")
        self.bar.start()
        self.task = self.bar.add_task("batch", total=total, completed=skipped, failed=0)

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        if row["status"] not in ("ok", "skipped"):
            self.failed += 1
            self.bar.console.print(f"[red]{row['status']}[/red] {row['run']}: {row['error']}")
        self.bar.update(self.task, completed=self.done, failed=self.failed)

    def close(self) -> None:
        self.bar.stop()


@app.command()
def batch(
    pipeline: Annotated[Path, typer.Argument(help="Pipeline YAML file (see pipelines/).")],
    inputs: Annotated[
        list[str],
        typer.Argument(
            metavar="INPUT...", help="Input files, folders or glob patterns: one session each."
        ),
    ],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Batch folder: a run folder per session.")
    ],
    workers: Annotated[
        int | None,
        typer.Option(help="Workers of the embedded Dask LocalCluster (default: one per core)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(help="Address of an existing Dask scheduler, e.g. tcp://HOST:8786."),
    ] = None,
    resume: Annotated[
        bool,
        typer.Option(help="Skip sessions whose run folder is complete for this config and input."),
    ] = False,
    units: Annotated[
        UnitChoice | None,
        typer.Option(help="Length unit of the tracker recordings (overrides the device config)."),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Override a parameter: key.path=value (step id or op first).",
            metavar="KEY=VALUE",
        ),
    ] = None,
) -> None:
    """Run a pipeline on many sessions on Dask; writes summary.json, summary.csv, report.html.

    Exit status 0 when every session succeeded (or was complete), 2 when some input was
    bad (each is a row with its error), 1 on an internal error.
    """
    from pointshape.batch import run_batch

    progress = _RichProgress() if sys.stderr.isatty() else _PlainProgress()
    res = run_batch(
        pipeline,
        inputs,
        out,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        overrides=set_ or [],
        units=units.value if units else None,
        progress=progress,
    )
    counts = ", ".join(f"{n} {s}" for s, n in sorted(res.counts().items()))
    typer.echo(
        f"batch: {len(res.rows)} sessions ({counts}) in {res.wall_seconds:.1f} s "
        f"on {res.n_workers} worker{'' if res.n_workers == 1 else 's'}"
    )
    for row in res.rows:
        if row["status"] not in ("ok", "skipped"):
            typer.echo(f"  {row['status']}: {row['run']}: {row['error']}")
    typer.echo(f"summary in {res.out_dir}/ (summary.json, summary.csv, report.html)")
    if res.exit_status:
        raise typer.Exit(res.exit_status)
