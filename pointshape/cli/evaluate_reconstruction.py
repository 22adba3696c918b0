"""``pointshape evaluate reconstruction RUN_DIR TRUTH.json``: fusion maps against the truth."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pointshape.cli.app import evaluate_app, print_json_line


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1000:.2f}"


def _num(v: float | None, fmt: str = ".3f") -> str:
    return "-" if v is None else format(v, fmt)


@evaluate_app.command("reconstruction")
def evaluate_reconstruction_cmd(
    run_dir: Annotated[
        Path,
        typer.Argument(
            metavar="RUN_DIR",
            help="Run folder with {tactile,stereo,fused}_mesh.ply and _occupancy.npz.",
        ),
    ],
    truth: Annotated[
        Path,
        typer.Argument(
            metavar="TRUTH.json", help="The session's simulator truth.json (tactile or stereo)."
        ),
    ],
    baselines: Annotated[
        bool,
        typer.Option(
            "--baselines",
            help="Also score points.ply (touch), stereo.ply, their union and Open3D's Poisson "
            "reconstruction of the union, from the same folder.",
        ),
    ] = False,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object last.")] = False,
) -> None:
    """Score each map of a fusion run: completeness (share of the true surface within 3 mm,
    the face on the table left out), accuracy (median / 90th percentile distance of the mesh
    near the object to the truth), Brier score and ECE (10 bins) of the observed voxels."""
    from pointshape.evaluation import evaluate_run, load_truth

    true = load_truth(truth)
    report = evaluate_run(run_dir, true)
    if baselines:
        from pointshape.evaluation import score_baselines

        report["baselines"] = score_baselines(run_dir, true)
    typer.echo(
        f"{run_dir} vs {truth}: {report['n_true_samples']} true-surface samples "
        f"(support at z = {report['support_z']:.4f} m left out)"
    )
    head = (
        f"{'map':<26}{'complete':>9}{'median_mm':>10}{'p90_mm':>8}{'<=3mm':>7}"
        f"{'brier':>7}{'ece':>7}{'observed':>10}"
    )
    typer.echo(head)
    rows = [(name, e.get("mesh"), e.get("occupancy")) for name, e in report["maps"].items()]
    rows += [
        (f"{name} (baseline)", s, None)
        for name, s in report.get("baselines", {}).items()
        if "completeness" in s
    ]
    for name, m, o in rows:
        m = m or {}
        o = o or {}
        typer.echo(
            f"{name:<26}{_num(m.get('completeness')):>9}{_mm(m.get('median_m')):>10}"
            f"{_mm(m.get('p90_m')):>8}{_num(m.get('within_threshold'), '.2f'):>7}"
            f"{_num(o.get('brier')):>7}{_num(o.get('ece')):>7}"
            f"{o.get('n_observed', '-'):>10}"
        )
    if json_:
        print_json_line(report)
