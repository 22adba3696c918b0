"""``pointshape render CLOUD --out X.png`` and ``pointshape simulate-stereo SCENE --out DIR``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from pointshape.cli.app import app, print_json_line


class ColorBy(StrEnum):
    auto = "auto"
    station = "station"
    label = "label"
    height = "height"
    file = "file"
    none = "none"


class ViewName(StrEnum):
    iso = "iso"
    front = "front"
    top = "top"


@app.command()
def render(
    cloud: Annotated[Path, typer.Argument(help="Point cloud file (PLY, PCD, XYZ, CSV).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG file to write.")],
    color_by: Annotated[
        ColorBy,
        typer.Option(help="auto: station, else label, else the file's colours, else height."),
    ] = ColorBy.auto,
    view: Annotated[
        ViewName, typer.Option(help="Camera direction (framed on the cloud).")
    ] = ViewName.iso,
    width: Annotated[int, typer.Option(min=64, max=4096)] = 1280,
    height: Annotated[int, typer.Option(min=64, max=4096)] = 960,
    point_size: Annotated[float, typer.Option(min=0.5, max=32)] = 4.0,
    json: Annotated[bool, typer.Option("--json", help="Print a JSON summary line.")] = False,
) -> None:
    """Render a point cloud offscreen into a PNG (thumb red, index blue when it has stations)."""
    import time

    from pointshape.cloud import attributes_of, points_of
    from pointshape.errors import InputError
    from pointshape.io.clouds import read_cloud
    from pointshape.render import colors_for, render_scene, resolve_color_by

    t0 = time.perf_counter()
    if out.suffix.lower() != ".png":
        raise InputError(f"--out {out}: must end in .png")
    pcd = read_cloud(cloud)
    pts, attrs = points_of(pcd), attributes_of(pcd)
    how = resolve_color_by("colors" if color_by.value == "file" else color_by.value, attrs)
    try:
        colors = colors_for(how, pts, attrs)
    except InputError as exc:
        raise exc.add_context(path=cloud) from None
    render_scene(
        out,
        clouds=[{"points": pts, "colors": colors, "point_size": point_size}],
        width=width,
        height=height,
        view=view.value,
    )
    summary = {
        "out": str(out),
        "n_points": int(len(pts)),
        "color_by": how,
        "view": view.value,
        "width": width,
        "height": height,
        "seconds": round(time.perf_counter() - t0, 3),
    }
    typer.echo(f"rendered {len(pts)} points ({how}, {view.value} view) into {out}")
    if json:
        print_json_line(summary)


@app.command("simulate-stereo")
def simulate_stereo(
    scene: Annotated[Path, typer.Argument(help="Scene YAML (see configs/scenes/).")],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Output folder (replaced if pointshape made it).")
    ],
    json: Annotated[bool, typer.Option("--json", help="Print a JSON summary line.")] = False,
) -> None:
    """Render a scene's stereo pairs (with depth and disparity truth) and its tracker-camera
    calibration session from a calibrated virtual rig."""
    import shlex
    import time

    from pointshape.sim.stereo import simulate_stereo as _simulate

    t0 = time.perf_counter()
    command = f"pointshape simulate-stereo {shlex.quote(str(scene))} --out {shlex.quote(str(out))}"
    summary = _simulate(scene, out, command=command)
    dt = time.perf_counter() - t0
    pairs = ", ".join(summary["pairs"]) or "none"
    cal = summary["calibration"]
    cal_text = f"{cal['n_positions']} calibration positions" if cal else "no calibration session"
    typer.echo(
        f"{summary['scene']}: pairs {pairs}; {cal_text}; {len(summary['files'])} files "
        f"in {dt:.1f} s"
    )
    typer.echo(f"results in {summary['out_dir']}/ (README.md, truth.json)")
    if json:
        print_json_line({**summary, "seconds": round(dt, 3)})
