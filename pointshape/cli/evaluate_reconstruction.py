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
    object_only: Annotated[
        bool,
        typer.Option(
            "--object-only",
            help="Voxels: only the object is solid (default: the table below the object's "
            "lowest point is solid too).",
        ),
    ] = False,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object last.")] = False,
) -> None:
    """Score each map of a fusion run: completeness (share of the true surface within 3 mm,
    the face on the table left out), accuracy (median / 90th percentile distance of the mesh
    near the object to the truth), Brier score and ECE (10 bins) of the observed voxels."""
    from pointshape.evaluation import evaluate_run, load_truth

    true = load_truth(truth, support_is_solid=not object_only)
    report = evaluate_run(run_dir, true)
    report["support_is_solid"] = not object_only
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
    parts = [(name, m) for name, m, _ in rows if m and m.get("completeness_by_part")]
    if parts:
        typer.echo("completeness by part (primitive of the truth):")
    for name, m in parts:
        by_part = ", ".join(f"{k} {v:.3f}" for k, v in m["completeness_by_part"].items())
        typer.echo(f"  {name:<26}{by_part}")
    if json_:
        print_json_line(report)


@evaluate_app.command("stereo-depth")
def evaluate_stereo_depth_cmd(
    pair_dir: Annotated[
        Path,
        typer.Argument(
            metavar="PAIR_DIR",
            help="A simulated parallel pair: left.png, right.png, rig.json, depth.npy.",
        ),
    ],
    truth: Annotated[Path, typer.Argument(metavar="TRUTH.json", help="The session's truth.json.")],
    matcher: Annotated[
        str,
        typer.Option(
            help="sgbm (compute_disparity, the default), sgbm-8 (the same, 8 paths), "
            "sgbm-raw (OpenCV 3-way SGBM, no "
            "post-processing), sgbm-raw-flipped (the same on the images upside down), "
            "sgbm-raw-hh (8 paths)."
        ),
    ] = "sgbm",
    ndisp: Annotated[int, typer.Option(help="Disparity range, a multiple of 16.")] = 144,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object last.")] = False,
) -> None:
    """Per-pixel errors of a simulated pair's stereo points against its depth truth, on the
    object's lids (inner part, 3 mm rim band), its sides and the table."""
    from pointshape.evaluation import MATCHERS, evaluate_pair, load_truth

    if matcher not in MATCHERS:
        raise typer.BadParameter(f"expected one of {', '.join(MATCHERS)}", param_hint="--matcher")
    if ndisp <= 0 or ndisp % 16:
        raise typer.BadParameter(
            f"must be a positive multiple of 16, got {ndisp}", param_hint="--ndisp"
        )
    report = evaluate_pair(pair_dir, load_truth(truth), matcher, ndisp)
    typer.echo(f"{pair_dir} ({matcher}): stereo z minus true z per pixel")
    typer.echo(
        f"{'region':<10}{'pixels':>8}{'median_mm':>11}{'p10_mm':>9}{'p90_mm':>9}"
        f"{'disp_px':>9}{'grad_px/row':>12}{'>3mm':>7}{'lost':>7}{'far':>6}"
    )
    for name in ("lid", "lid_rim", "side", "table"):
        r = report[name]
        if not r["n_pixels"]:
            typer.echo(f"{name:<10}{0:>8}")
            continue
        z = r["z_error_m"]
        far = "-" if r["far_side_of_lost"] is None else f"{r['far_side_of_lost']:.2f}"
        typer.echo(
            f"{name:<10}{r['n_pixels']:>8}{z['median'] * 1000:>+11.2f}{z['p10'] * 1000:>+9.2f}"
            f"{z['p90'] * 1000:>+9.2f}{r['disparity_error_px']:>+9.3f}"
            f"{r['gradient_px_per_row']:>+12.2f}{r['share_over_3mm']:>7.3f}"
            f"{r['share_lost_to_background']:>7.3f}{far:>6}"
        )
    if json_:
        print_json_line(report)
