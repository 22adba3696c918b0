"""``pointshape calibrate stereo`` and ``pointshape evaluate disparity``."""

from __future__ import annotations

import math
import time
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from pointshape.cli.app import calibrate_app, evaluate_app, print_json_line


class MethodChoice(StrEnum):
    sgbm = "sgbm"
    bm = "bm"


def _parse_board(text: str) -> tuple[int, int]:
    parts = text.lower().replace("*", "x").split("x")
    try:
        cols, rows = (int(p) for p in parts)
    except ValueError:
        raise typer.BadParameter(
            f"expected COLUMNSxROWS of inner corners, e.g. 9x6, got {text!r}", param_hint="--board"
        ) from None
    if cols < 2 or rows < 2:
        raise typer.BadParameter(
            f"each side needs >= 2 inner corners, got {text!r}", param_hint="--board"
        )
    return cols, rows


@calibrate_app.command("stereo")
def calibrate_stereo_cmd(
    folder: Annotated[Path, typer.Argument(help="Folder with left<N>/right<N> chessboard images.")],
    board: Annotated[str, typer.Option(help="Inner corners, COLUMNSxROWS.")] = "9x6",
    square: Annotated[float, typer.Option(help="Square side, metres.", min=1e-6)] = 0.030,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output folder (default: outputs/stereo_calibration)."),
    ] = None,
    fix_k3: Annotated[bool, typer.Option(help="Keep the distortion coefficient k3 at 0.")] = True,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object last.")] = False,
) -> None:
    """Calibrate a stereo camera pair from chessboard views (OpenCV).

    Writes stereo_calibration.yml (OpenCV FileStorage), stereo_calibration.json (rig keys, errors, views) and rectified_pair.png (first view, rectified, with horizontal lines).
    """  # noqa: E501 - one line, so that the help text wraps as a paragraph
    from pointshape.calibration.stereo import calibrate_stereo
    from pointshape.io.images import find_stereo_pairs, read_image, side_by_side, write_image
    from pointshape.io.outdir import check_output_dir, staged_output_dir

    cols_rows = _parse_board(board)
    pairs, unmatched = find_stereo_pairs(folder)
    out_dir = out if out is not None else Path("outputs") / "stereo_calibration"
    check_output_dir(out_dir, [folder])  # before the work, not after it
    calib = calibrate_stereo(pairs, cols_rows, square, fix_k3=fix_k3)
    with staged_output_dir(out_dir, [folder]) as staging:
        paths = calib.save(staging)
        rig = calib.to_rig()
        first = calib.views_used[0]
        pair = next(p for p in pairs if p[0].name == first)
        left_r, right_r = rig.rectify(read_image(pair[0]), read_image(pair[1]))
        write_image(staging / "rectified_pair.png", side_by_side(left_r, right_r, lines=16))
    final = out_dir.resolve()
    summary = calib.summary()
    summary["unmatched_images"] = unmatched
    summary["files"] = [str(final / p.name) for p in paths.values()] + [
        str(final / "rectified_pair.png")
    ]
    fx = calib.K_left[0, 0]
    typer.echo(
        f"views used {len(calib.views_used)}/{len(pairs)}"
        + (
            f", skipped: {', '.join(s['view'] for s in calib.views_skipped)}"
            if calib.views_skipped
            else ""
        )
    )
    typer.echo(
        f"stereo RMS {calib.rms_px:.3f} px (left {calib.rms_left_px:.3f}, right "
        f"{calib.rms_right_px:.3f}), epipolar {calib.epipolar_error_px:.3f} px, "
        f"rectified |dy| {calib.rectified_y_error_px:.3f} px"
    )
    typer.echo(
        f"baseline {calib.baseline_m * 1000:.2f} mm, fx left {fx:.2f} px, "
        f"fx right {calib.K_right[0, 0]:.2f} px"
    )
    worst = int(summary["per_view_rms_px"].index(max(summary["per_view_rms_px"])))
    typer.echo(f"worst view {calib.views_used[worst]}: {summary['per_view_rms_px'][worst]:.3f} px")
    typer.echo(
        f"results in {final}/ (stereo_calibration.yml, stereo_calibration.json, rectified_pair.png)"
    )
    if json_:
        print_json_line(summary)


def _finite_or_none(v: float) -> float | None:
    return v if math.isfinite(v) else None


@evaluate_app.command("disparity")
def evaluate_disparity_cmd(
    left: Annotated[Path, typer.Argument(help="Rectified left image.")],
    right: Annotated[Path, typer.Argument(help="Rectified right image.")],
    gt: Annotated[
        Path,
        typer.Argument(
            help="Ground-truth disparity of the left image: PNG "
            "(0 = unknown), .npy/.npz or .pfm (inf/nan = unknown)."
        ),
    ],
    method: Annotated[MethodChoice, typer.Option(help="Matcher.")] = MethodChoice.sgbm,
    ndisp: Annotated[
        int | None,
        typer.Option(
            help="Disparity range, a multiple of 16 (default: from the ground truth's maximum)."
        ),
    ] = None,
    block_size: Annotated[int | None, typer.Option(help="Matching window (odd).")] = None,
    gt_scale: Annotated[
        float,
        typer.Option(
            help="Ground-truth file units per pixel of "
            "disparity (PNG: 1 for Middlebury full size, "
            "256 for KITTI).",
            min=1e-9,
        ),
    ] = 1.0,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object last.")] = False,
) -> None:
    """Score the disparity of a rectified pair against ground truth, beside OpenCV StereoBM
    (default 21-px window) run on the same pair with the same range."""
    import numpy as np

    from pointshape.errors import DataFormatError
    from pointshape.io.images import read_disparity, read_stereo_pair
    from pointshape.sources.stereo import compute_disparity, disparity_errors, stereobm_reference

    img_l, img_r = read_stereo_pair(left, right)
    truth = read_disparity(gt, scale=gt_scale)
    if truth.shape != img_l.shape[:2]:
        raise DataFormatError(
            f"ground truth is {truth.shape[1]}x{truth.shape[0]} but the "
            f"images are {img_l.shape[1]}x{img_l.shape[0]}",
            path=gt,
        )
    known = np.isfinite(truth)
    if not known.any():
        raise DataFormatError("the ground truth has no known pixel (all 0, NaN or inf)", path=gt)
    if ndisp is None:
        d_max = float(truth[known].max())
        if not 0 < d_max < img_l.shape[1]:
            # a float ground truth may hold any number; a range wider than the image (or
            # none at all) cannot come from a disparity map of this pair
            raise DataFormatError(
                f"the ground truth's largest disparity is {d_max:g} px, outside (0, "
                f"{img_l.shape[1]}) for a {img_l.shape[1]}-pixel-wide pair (wrong --gt-scale, "
                "or not a disparity map?); give --ndisp",
                path=gt,
            )
        ndisp = int(math.ceil((d_max + 1.0) / 16.0) * 16)
    elif ndisp <= 0 or ndisp % 16:
        raise typer.BadParameter(
            f"must be a positive multiple of 16, got {ndisp}", param_hint="--ndisp"
        )
    t0 = time.perf_counter()
    ours = compute_disparity(img_l, img_r, method.value, ndisp, block_size)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    peer = stereobm_reference(img_l, img_r, ndisp)
    t_peer = time.perf_counter() - t0
    s_ours = disparity_errors(ours, truth)
    s_peer = disparity_errors(peer, truth)
    rows = [(f"pointshape {method.value}", s_ours, t_ours), ("OpenCV StereoBM 21", s_peer, t_peer)]
    typer.echo(
        f"{left.name} / {right.name} vs {gt.name}: {img_l.shape[1]}x{img_l.shape[0]}, "
        f"ndisp {ndisp}, {s_ours['n_known']} known ground-truth pixels"
    )
    typer.echo(
        f"{'method':<22}{'bad1_all':>10}{'bad2_all':>10}{'coverage':>10}{'mae_px':>8}{'s':>8}"
    )
    for name, s, t in rows:
        typer.echo(
            f"{name:<22}{s['bad1_all']:>10.4f}{s['bad2_all']:>10.4f}"
            f"{s['coverage']:>10.4f}{s['mae']:>8.3f}{t:>8.3f}"
        )
    ratio = s_ours["bad1_all"] / s_peer["bad1_all"] if s_peer["bad1_all"] > 0 else math.inf
    typer.echo(f"bad1_all ratio pointshape/StereoBM: {ratio:.3f}")
    if json_:
        result: dict = {k: _finite_or_none(float(v)) for k, v in s_ours.items()}
        result["n_known"] = int(s_ours["n_known"])
        result.update(
            {
                "method": method.value,
                "ndisp": ndisp,
                "block_size": block_size,
                "seconds": t_ours,
                "width": int(img_l.shape[1]),
                "height": int(img_l.shape[0]),
                "stereobm": {
                    **{k: _finite_or_none(float(v)) for k, v in s_peer.items()},
                    "block_size": 21,
                    "seconds": t_peer,
                },
                "bad1_ratio_vs_stereobm": _finite_or_none(ratio),
            }
        )
        print_json_line(result)
