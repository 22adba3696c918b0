"""``pointshape calibrate tracker-camera``: Arun's tracker2camera from pairs or a marker session."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from pointshape.cli.app import calibrate_app, print_json_line


class EvaluateChoice(StrEnum):
    all = "all"
    held_out = "held_out"


@calibrate_app.command("tracker-camera")
def tracker_camera(
    pairs: Annotated[
        Path | None,
        typer.Option(
            "--pairs",
            help="CSV with tracker_x,tracker_y,tracker_z,camera_x,camera_y,"
            "camera_z (metres; optional left_u,left_v,right_u,right_v pixels).",
        ),
    ] = None,
    session: Annotated[
        Path | None,
        typer.Option(
            "--session",
            help="Session folder: rig JSON, positions CSV, left/right "
            "images of the white-tape marker (detected and triangulated).",
        ),
    ] = None,
    rig: Annotated[
        Path | None,
        typer.Option(
            "--rig",
            help="Stereo rig JSON (for reprojection errors; a session's default is its own rig).",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output folder (default: outputs/tracker_camera)."),
    ] = None,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object last.")] = False,
    ransac_threshold_mm: Annotated[
        float | None,
        typer.Option(
            "--ransac-threshold-mm",
            min=0.0,
            help="Drop pairs farther than this (mm) from the fit (RANSAC).",
        ),
    ] = None,
    repeats: Annotated[
        int,
        typer.Option(min=1, max=10000, help="Random subsets per N for the error-against-N table."),
    ] = 20,
    evaluate: Annotated[
        EvaluateChoice,
        typer.Option(
            help="Score the error-against-N fits on all positions or on the held-out ones."
        ),
    ] = EvaluateChoice.all,
    seed: Annotated[int, typer.Option(min=0, help="Seed of RANSAC and of the subsets.")] = 0,
) -> None:
    """Calibrate the tracker against the stereo camera (Arun's SVD method, paper V-B).

    Writes tracker_camera.json (and, with a rig, error_vs_n.csv/.json/.png; with
    --session, pairs.csv) into the output folder.
    """
    import numpy as np

    from pointshape.calibration.rig import load_rig
    from pointshape.calibration.session import load_session, observe_session
    from pointshape.calibration.tracker_camera import (
        calibrate_tracker_camera,
        calibration_summary,
        inlier_error_vs_n,
    )
    from pointshape.errors import ConfigError, InputError
    from pointshape.io.outdir import atomic_write_json, atomic_write_text, staged_output_dir
    from pointshape.io.pairs import read_pairs_csv, write_pairs_csv
    from pointshape.render.calibration import plot_error_vs_n

    if (pairs is None) == (session is None):
        raise ConfigError("give exactly one of --pairs FILE.csv or --session DIR")
    threshold_m = None if ransac_threshold_mm is None else ransac_threshold_mm / 1000.0
    if threshold_m is not None and threshold_m <= 0:
        raise ConfigError("--ransac-threshold-mm must be positive")
    skipped: list[dict] = []
    reference = None
    if session is not None:
        sess = load_session(session, rig)
        obs = observe_session(sess)
        data, rig_data, skipped = obs.pairs, sess.rig, obs.skipped
        reference = sess.tracker2camera_truth
        source = session
    else:
        data = read_pairs_csv(pairs)
        rig_data = None if rig is None else load_rig(rig)
        source = pairs
    try:
        cal = calibrate_tracker_camera(
            data.tracker, data.camera, ransac_threshold_m=threshold_m, random_state=seed
        )
    except InputError as exc:
        raise exc.add_context(path=source) from None
    summary = calibration_summary(cal, data, rig_data, reference)
    summary["source"] = str(source)
    if skipped:
        summary["skipped"] = skipped
    curve = None
    if rig_data is not None:
        curve = inlier_error_vs_n(
            data,
            rig_data,
            cal.inlier_mask,
            n_repeats=repeats,
            evaluate=evaluate.value,
            reference=reference,
            random_state=seed,
        )
        summary["error_vs_n"] = curve.table()
    out_dir = out if out is not None else Path("outputs") / "tracker_camera"
    with staged_output_dir(out_dir, [source]) as staging:
        atomic_write_json(staging / "tracker_camera.json", summary)
        if session is not None:
            write_pairs_csv(staging / "pairs.csv", data)
        if curve is not None:
            atomic_write_text(staging / "error_vs_n.csv", curve.to_csv())
            atomic_write_json(staging / "error_vs_n.json", curve.to_json())
            plot_error_vs_n(curve, staging / "error_vs_n.png")
    summary["out"] = str(Path(out_dir).resolve())

    t = np.asarray(summary["t"]) * 1000.0
    lines = [
        f"tracker2camera from {summary['n_inliers']} of {summary['n_pairs']} pairs: "
        f"RMS {summary['rms_m'] * 1000:.3f} mm, t = [{t[0]:.1f}, {t[1]:.1f}, {t[2]:.1f}] mm"
    ]
    if skipped:
        lines.append(
            f"skipped {len(skipped)} stereo pair(s): " + "; ".join(s["reason"] for s in skipped[:3])
        )
    if "reprojection" in summary:
        r = summary["reprojection"]
        lines.append(
            f"reprojection error: mean {r['mean_px']:.3f} px (left "
            f"{r['left_mean_px']:.3f}, right {r['right_mean_px']:.3f}), max "
            f"{r['max_px']:.3f} px ({r['pixels']} pixels)"
        )
    if "truth" in summary:
        tr = summary["truth"]
        lines.append(
            f"against the truth: {tr['rotation_deg']:.3f} deg, {tr['translation_m'] * 1000:.3f} mm"
        )
    lines.append(f"results in {summary['out']}/")
    for line in lines:
        typer.echo(line, err=json_)
    if json_:
        print_json_line(summary)
