"""HTML reports: ``report.html`` of a run folder and of a batch folder.

Both pages work offline. A run's page draws its 3-D view with plotly.js, which lies
beside the page (``plotly.min.js``, from the ``plotly`` package) so the folder is all
it needs: a hard link to the package's file where the file system allows one (4.8 MB a
copy, per session of a study), else a copy. A batch page holds matplotlib plots as
inline PNGs and links to the run folders' renders and reports. The page structure is
plain HTML written here (no template engine is worth a dependency for two pages); the
sortable table is a few lines of inline JavaScript.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.io.outdir import atomic_write_text
from pointshape.render._colors import OUTLIER_RGB, colors_for

#: Files a run's report adds to its run folder.
REPORT_FILES = ("report.html", "plotly.min.js")
#: Meshes the fusion pipeline writes into a run folder (DESIGN.md's contract).
FUSION_MESHES = ("fused_mesh.ply", "tactile_mesh.ply", "stereo_mesh.ply")
#: Meshes of the 3-D view that start hidden (shown by a click on the legend).
HIDDEN_MESHES = ("tactile_mesh", "stereo_mesh")
#: Most points per cloud in the 3-D view (every k-th point beyond that).
MAX_VIEW_POINTS = 20000

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }
h1 { font-size: 1.4em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
table.sortable th { cursor: pointer; user-select: none; }
table.sortable th:after { content: " \\2195"; color: #999; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.error td { background: #fde8e8; } tr.skipped td { background: #eef4fb; }
.renders img { max-width: 420px; margin: 4px; border: 1px solid #ddd; }
img.thumb { width: 120px; border: 1px solid #ddd; }
code { font-size: 0.85em; }
#view3d { width: 100%; max-width: 960px; height: 640px; border: 1px solid #ddd; }
"""

_SORT_JS = """
document.querySelectorAll("table.sortable").forEach(function (table) {
  table.querySelectorAll("th").forEach(function (th, col) {
    th.addEventListener("click", function () {
      var body = table.tBodies[0], rows = Array.from(body.rows);
      var dir = th.dataset.dir === "asc" ? -1 : 1; th.dataset.dir = dir > 0 ? "asc" : "desc";
      rows.sort(function (a, b) {
        var x = a.cells[col].dataset.v || a.cells[col].textContent;
        var y = b.cells[col].dataset.v || b.cells[col].textContent;
        var nx = parseFloat(x), ny = parseFloat(y);
        if (!isNaN(nx) && !isNaN(ny)) return dir * (nx - ny);
        return dir * x.localeCompare(y);
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
});
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.{digits}g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_fmt(v, digits) for v in value) + "]"
    return str(value)


def _page(title: str, body: str, head: str = "") -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{_e(title)}</title>\n<style>{_STYLE}</style>\n{head}</head>\n<body>\n"
        f"{body}\n<script>{_SORT_JS}</script>\n</body>\n</html>\n"
    )


def _table(
    headers: Sequence[str], rows: Sequence[Sequence[Any]], cls: str = "", row_cls=None
) -> str:
    """An HTML table; a cell given as ``(text, sort_value)`` sorts by the value."""
    out = [f'<table class="{cls}">' if cls else "<table>", "<thead><tr>"]
    out += [f"<th>{_e(h)}</th>" for h in headers]
    out.append("</tr></thead><tbody>")
    for i, row in enumerate(rows):
        rc = row_cls(i) if row_cls else ""
        out.append(f'<tr class="{_e(rc)}">' if rc else "<tr>")
        for cell in row:
            if isinstance(cell, tuple):
                text, value = cell
                num = isinstance(value, int | float) and not isinstance(value, bool)
                attr = f' class="num" data-v="{_e(value)}"' if num else f' data-v="{_e(value)}"'
                out.append(f"<td{attr}>{text}</td>")
            else:
                out.append(f"<td>{cell}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


# ------------------------------------------------------------------ run report


def _posterior(prim: Mapping[str, Any]) -> str:
    post = prim.get("posterior") or {}
    if not post:
        return ""
    best = max(post, key=post.get)
    return f"{_e(best)} {post[best]:.3f}"


def primitives_table(primitives: Sequence[Mapping[str, Any]]) -> str:
    """The primitives of ``result.json`` as an HTML table (mm, unit directions)."""
    rows = []
    for i, p in enumerate(primitives):
        size = p.get("height") if p.get("height") is not None else p.get("extent")
        radius = None if p.get("radius") is None else 1000.0 * p["radius"]
        if isinstance(size, list):
            size_mm: Any = [1000.0 * v for v in size]
        else:
            size_mm = None if size is None else 1000.0 * size
        rows.append(
            [
                (str(i), i),
                _e(p.get("type", "")),
                (_fmt(radius), radius if radius is not None else ""),
                _e(_fmt(size_mm)),
                _e(_fmt(p.get("axis") or p.get("normal"), 3)),
                _e(_fmt([c * 1000.0 for c in p.get("center", [])], 4)),
                _posterior(p),
                (str(p.get("n_points", "")), p.get("n_points", "")),
            ]
        )
    headers = ["#", "type", "radius mm", "height / extent mm", "axis / normal", "centre mm"]
    return _table(headers + ["posterior (best)", "points"], rows, cls="sortable")


def _cloud_arrays(pcd) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Points and per-point attributes of an Open3D tensor cloud (or a plain array)."""
    if isinstance(pcd, np.ndarray):
        return np.asarray(pcd, dtype=np.float64).reshape(-1, 3), {}
    from pointshape.cloud import attributes_of, points_of

    return points_of(pcd), attributes_of(pcd)


def _rgb_css(rgb: Sequence[float]) -> str:
    r, g, b = (int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgb[:3])
    return f"rgb({r},{g},{b})"


def _round(a: np.ndarray, decimals: int = 5) -> list:
    return np.round(np.asarray(a, dtype=np.float64), decimals).tolist()


def view_traces(
    clouds: Mapping[str, Any] | None = None,
    meshes: Mapping[str, tuple[Any, Any, Sequence[float]]] | None = None,
    max_points: int = MAX_VIEW_POINTS,
) -> list[dict[str, Any]]:
    """plotly.js traces (plain JSON) of the clouds and triangle meshes of a run.

    The cloud ``points`` is shown, other clouds start hidden (a click on the legend
    shows them); points are coloured by label, then image colour, then station. Of the
    maps' meshes only the fused one is shown at first (the single-sensor meshes would
    cover it).
    """
    traces: list[dict[str, Any]] = []
    for name, pcd in (clouds or {}).items():
        pts, attrs = _cloud_arrays(pcd)
        if len(pts) == 0:
            continue
        step = max(1, math.ceil(len(pts) / max_points))
        keep = slice(None, None, step)
        by = "label" if "label" in attrs else "auto"
        rgb = colors_for(by, pts, attrs)[keep]
        pts = pts[keep]
        traces.append(
            {
                "type": "scatter3d",
                "mode": "markers",
                "name": f"{name} ({len(pts)} points)",
                "x": _round(pts[:, 0]),
                "y": _round(pts[:, 1]),
                "z": _round(pts[:, 2]),
                "marker": {"size": 2, "color": [_rgb_css(c) for c in rgb]},
                "visible": True if name == "points" or len(clouds or {}) == 1 else "legendonly",
            }
        )
    for name, (verts, tris, rgb) in (meshes or {}).items():
        v = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
        if len(v) == 0 or len(t) == 0:
            continue
        traces.append(
            {
                "type": "mesh3d",
                "name": name,
                "x": _round(v[:, 0]),
                "y": _round(v[:, 1]),
                "z": _round(v[:, 2]),
                "i": t[:, 0].tolist(),
                "j": t[:, 1].tolist(),
                "k": t[:, 2].tolist(),
                "color": _rgb_css(rgb),
                "opacity": 0.45,
                "flatshading": True,
                "showlegend": True,
                "visible": "legendonly" if name in HIDDEN_MESHES else True,
            }
        )
    return traces


def _fusion_meshes(folder: Path) -> dict[str, tuple[np.ndarray, np.ndarray, tuple]]:
    from pointshape.primitives.meshes import read_mesh

    colours = {
        "fused": (0.55, 0.55, 0.60),
        "tactile": (0.86, 0.30, 0.20),
        "stereo": (0.2, 0.5, 0.9),
    }
    out = {}
    for filename in FUSION_MESHES:
        path = folder / filename
        if path.is_file():
            verts, tris = read_mesh(path, allow_empty=True)
            if len(tris):  # an empty map (no stereo point in the ROI) draws nothing
                out[path.stem] = (verts, tris, colours[filename.split("_")[0]])
    return out


def _fusion_section(fusion: Mapping[str, Any]) -> str:
    rows = []
    for key, value in fusion.items():
        if isinstance(value, Mapping):
            text = ", ".join(f"{k} {_fmt(v)}" for k, v in value.items())
        else:
            text = _fmt(value)
        timing = key == "seconds" or key.endswith("_seconds")
        rows.append([_e(key), _timing(text) if timing else _e(text)])
    return "<h2>Fusion</h2>\n" + _table(["key", "value"], rows)


def _timing(text: Any) -> str:
    # Timings differ from run to run; marked so that two pages can be compared without them.
    return f'<span class="timing">{_e(text)}</span>'


def _manifest_section(manifest: Mapping[str, Any]) -> str:
    versions = manifest.get("versions") or {}
    rows = [
        ["pipeline", f"<code>{_e(manifest.get('pipeline', ''))}</code>"],
        ["command", f"<code>{_e(' '.join(map(str, manifest.get('command') or [])))}</code>"],
        ["started (UTC)", _timing(manifest.get("started_utc", ""))],
        ["input", f"<code>{_e(manifest.get('resolved_input') or '')}</code>"],
        ["units override", _e(manifest.get("units_override") or "")],
        ["total seconds", _timing(_fmt(manifest.get("total_seconds")))],
        ["versions", _e(", ".join(f"{k} {v}" for k, v in versions.items()))],
    ]
    steps = manifest.get("step_seconds") or {}
    step_rows = [[_e(k), _timing(f"{v:.3f}")] for k, v in steps.items()]
    sums = manifest.get("inputs_sha256") or {}
    sum_rows = [[f"<code>{_e(k)}</code>", f"<code>{_e(v[:16])}</code>"] for k, v in sums.items()]
    return (
        "<h2>Manifest</h2>\n"
        + _table(["", ""], rows)
        + "\n<h3>Steps</h3>\n"
        + _table(["step", "seconds"], step_rows)
        + "\n<h3>Inputs (SHA-256, first 16 digits)</h3>\n"
        + _table(["file", "sha256"], sum_rows)
    )


def plotly_js_path() -> Path:
    """plotly.js as the ``plotly`` package ships it (the page's only script)."""
    path = resources.files("plotly") / "package_data" / "plotly.min.js"
    return Path(str(path))


def place_plotly_js(target: Path) -> Path:
    """Put plotly.js at ``target``: a hard link to the package's file, or a copy.

    A link costs no disk per run folder and reads as an ordinary file (copying or zipping
    the folder copies it); where linking is refused (another file system, a file system
    without links) the file is copied.
    """
    source = plotly_js_path()
    target.unlink(missing_ok=True)
    try:
        os.link(source, target)
    except OSError:
        shutil.copyfile(source, target)
    return target


def run_report_html(
    folder: str | Path,
    result: Mapping[str, Any],
    manifest: Mapping[str, Any],
    traces: list[dict[str, Any]],
) -> str:
    """The HTML of a run folder's report (renders linked by their file names)."""
    folder = Path(folder)
    title = f"{manifest.get('name', 'run')}: {Path(str(result.get('input', ''))).name}"
    parts = [f"<h1>{_e(title)}</h1>"]
    facts = []
    for key, label in (("n_points", "points"), ("n_outliers", "outliers")):
        if key in result:
            facts.append(f"{result[key]} {label}")
    prims = result.get("primitives")
    if prims is not None:
        facts.append(f"{len(prims)} primitive{'' if len(prims) == 1 else 's'}")
    parts.append(
        f"<p>{_e(', '.join(facts))} &mdash; input <code>{_e(result.get('input', ''))}</code></p>"
    )
    parts.append("<h2>3-D view</h2>")
    if traces:
        parts.append(
            "<p>Drag to turn, scroll to zoom; click a legend entry to show or hide it.</p>"
        )
        parts.append('<div id="view3d"></div>')
    else:
        parts.append("<p>No clouds or meshes in this run.</p>")
    pngs = sorted(p.name for p in folder.glob("*.png"))
    if pngs:
        parts.append('<h2>Renders</h2>\n<div class="renders">')
        parts += [
            f'<figure style="display:inline-block"><img src="{_e(n)}" alt="{_e(n)}">'
            f"<figcaption>{_e(n)}</figcaption></figure>"
            for n in pngs
        ]
        parts.append("</div>")
    if prims is not None:
        parts.append("<h2>Primitives</h2>")
        parts.append(primitives_table(prims) if prims else "<p>No primitive found.</p>")
    if isinstance(result.get("fusion"), Mapping):
        parts.append(_fusion_section(result["fusion"]))
    parts.append(_manifest_section(manifest))
    head = '<script src="plotly.min.js"></script>\n'
    if traces:
        layout = {
            "margin": {"l": 0, "r": 0, "t": 0, "b": 0},
            "scene": {
                "aspectmode": "data",
                "xaxis": {"title": {"text": "x (m)"}},
                "yaxis": {"title": {"text": "y (m)"}},
                "zaxis": {"title": {"text": "z (m)"}},
            },
            "legend": {"x": 0, "y": 1},
            "paper_bgcolor": "white",
        }
        payload = json.dumps(traces, allow_nan=False, separators=(",", ":"))
        parts.append(
            "<script>\nPlotly.newPlot('view3d', "
            + payload
            + ", "
            + json.dumps(layout)
            + ", {responsive: true, displaylogo: false});\n</script>"
        )
    return _page(title, "\n".join(parts), head)


def write_run_report(
    folder: str | Path,
    result: Mapping[str, Any] | None = None,
    manifest: Mapping[str, Any] | None = None,
    clouds: Mapping[str, Any] | None = None,
    meshes: Mapping[str, tuple[Any, Any, Sequence[float]]] | None = None,
) -> Path:
    """Write ``report.html`` (and ``plotly.min.js``) into a run folder.

    Parameters
    ----------
    folder : path
        The run folder (or its staging folder); its PNGs are shown, and fusion meshes
        (``fused_mesh.ply`` ...) in it join the 3-D view.
    result, manifest : mapping, optional
        Bodies of ``result.json`` and ``manifest.json``; read from the folder if not given.
    clouds : mapping of str to cloud, optional
        Named Open3D tensor clouds (or ``(n, 3)`` arrays) for the 3-D view. If not given,
        the ``points`` cloud the run exported (``points.ply``) is shown when there is one.
    meshes : mapping, optional
        ``name -> (vertices, triangles, rgb)`` as the run context holds them; if not given,
        the exported ``primitive_*.ply`` meshes.
    """
    folder = Path(folder)
    if result is None:
        result = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    if manifest is None:
        manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    if clouds is None:
        clouds = {}
        if (folder / "points.ply").is_file():
            from pointshape.io.clouds import read_cloud

            clouds = {"points": read_cloud(folder / "points.ply")}
    if meshes is None:
        from pointshape.primitives.meshes import read_mesh

        meshes = {}
        for path in sorted(folder.glob("primitive_*.ply")):
            verts, tris = read_mesh(path)
            meshes[path.stem] = (verts, tris, OUTLIER_RGB)
    all_meshes = dict(meshes)
    for name, mesh in _fusion_meshes(folder).items():
        all_meshes.setdefault(name, mesh)
    traces = view_traces(clouds, all_meshes)
    place_plotly_js(folder / "plotly.min.js")
    return atomic_write_text(
        folder / "report.html", run_report_html(folder, result, manifest, traces)
    )


# ---------------------------------------------------------------- batch report


def _png_data_uri(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def batch_plots(rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """matplotlib plots of a batch as PNG data URIs: radii against truth, time per session."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    plots: dict[str, str] = {}
    matches = [(r, m) for r in rows for m in r.get("truth_matches") or []]
    if matches:
        fig = Figure(figsize=(6.0, 4.2))
        ax = fig.add_subplot()
        objects = sorted({str(r.get("object") or r["run"]) for r, _ in matches})
        for obj in objects:
            pts = [m for r, m in matches if str(r.get("object") or r["run"]) == obj]
            ax.scatter(
                [1000 * m["truth_radius"] for m in pts],
                [1000 * m["radius"] for m in pts],
                label=obj,
                s=22,
                alpha=0.8,
            )
        lim = 1000 * max(max(m["truth_radius"], m["radius"]) for _, m in matches) * 1.1
        ax.plot([0, lim], [0, lim], color="grey", lw=0.8, ls="--", label="estimate = truth")
        ax.set_xlim(0, lim)
        ax.set_ylim(0, lim)
        ax.set_xlabel("true radius (mm)")
        ax.set_ylabel("estimated radius (mm)")
        ax.set_title("Estimated radius per object against the truth")
        ax.legend(fontsize=7, loc="upper left")
        plots["radii"] = _png_data_uri(fig)
    timed = [
        r for r in rows if isinstance(r.get("seconds"), int | float) and r["status"] != "skipped"
    ]
    if timed:
        fig = Figure(figsize=(6.0, 3.2))
        ax = fig.add_subplot()
        colours = ["#c0392b" if r["status"] != "ok" else "#2c7fb8" for r in timed]
        ax.bar(range(len(timed)), [r["seconds"] for r in timed], color=colours, width=0.9)
        ax.set_xlabel("session (in input order; red: failed)")
        ax.set_ylabel("seconds in the worker")
        ax.set_title("Time per session")
        plots["time"] = _png_data_uri(fig)
    return plots


def _thumbnail(out_dir: Path, run: str) -> str:
    folder = out_dir / run
    pngs = sorted(folder.glob("*.png"), key=lambda p: ("iso" not in p.name, p.name))
    if not pngs:
        return ""
    rel = f"{run}/{pngs[0].name}"
    return f'<a href="{_e(rel)}"><img class="thumb" src="{_e(rel)}" alt="{_e(pngs[0].name)}"></a>'


def batch_report_html(
    out_dir: str | Path, rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]
) -> str:
    """The HTML of a batch folder's ``report.html``."""
    out_dir = Path(out_dir)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    title = f"batch: {meta.get('pipeline_name', '')}, {len(rows)} sessions"
    parts = [f"<h1>{_e(title)}</h1>"]
    parts.append(
        "<p>"
        + _e(", ".join(f"{n} {s}" for s, n in sorted(counts.items())))
        + f" &mdash; pipeline <code>{_e(meta.get('pipeline', ''))}</code>"
        + (f", {_e(meta['wall_seconds'])} s wall" if meta.get("wall_seconds") is not None else "")
        + "</p>"
    )
    table_rows = []
    for r in rows:
        prims = r.get("primitives") or []
        run_link = r["run"]
        if (out_dir / r["run"] / "report.html").is_file():
            run_link = f'<a href="{_e(r["run"])}/report.html">{_e(r["run"])}</a>'
        else:
            run_link = _e(r["run"])
        radii = [1000 * p["radius"] for p in prims if p.get("radius") is not None]
        errors = [1000 * m["radius_error"] for m in r.get("truth_matches") or []]
        table_rows.append(
            [
                _thumbnail(out_dir, r["run"]),
                (run_link, r["run"]),
                (_e(r["status"]), r["status"]),
                (
                    _e(_fmt(r.get("seconds"), 3)),
                    r.get("seconds") or 0,
                ),
                (_e(r.get("points") if r.get("points") is not None else ""), r.get("points") or 0),
                (
                    _e(r.get("outliers") if r.get("outliers") is not None else ""),
                    r.get("outliers") or 0,
                ),
                (_e(", ".join(p["type"] for p in prims)), ",".join(p["type"] for p in prims)),
                (_e(", ".join(f"{v:.1f}" for v in radii)), radii[0] if radii else -1),
                (_e(", ".join(f"{v:+.2f}" for v in errors)), abs(errors[0]) if errors else -1),
                _e(r.get("error") or ""),
            ]
        )
    headers = [
        "render",
        "run",
        "status",
        "seconds",
        "points",
        "outliers",
        "primitives",
        "radii mm",
        "radius error mm",
        "error",
    ]
    parts.append("<h2>Sessions</h2>\n<p>Click a column's header to sort by it.</p>")
    parts.append(
        _table(
            headers,
            table_rows,
            cls="sortable",
            row_cls=lambda i: rows[i]["status"] if rows[i]["status"] != "ok" else "",
        )
    )
    plots = meta.get("plots") or {}
    if plots:
        parts.append("<h2>Plots</h2>")
        for name, uri in plots.items():
            parts.append(f'<img alt="{_e(name)}" src="{uri}">')
    return _page(title, "\n".join(parts))


def write_batch_report(
    out_dir: str | Path, rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]
) -> Path:
    """Write ``out_dir/report.html``: thumbnails, a sortable table of sessions, plots."""
    meta = dict(meta)
    meta.setdefault("plots", batch_plots(rows))
    return atomic_write_text(Path(out_dir) / "report.html", batch_report_html(out_dir, rows, meta))
