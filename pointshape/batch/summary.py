"""Summary of a batch: one row per session in summary.json and summary.csv, and the page.

A row is built from the session's outcome and its run folder (result.json): the
points, outliers and primitives, and, where a ``truth.json`` lies beside the input
(the simulator writes one), each true sphere or cylinder matched with the estimate of
its type nearest to it, and the fused map's scores by ``pointshape.evaluation`` (the
scorer of ``pointshape evaluate reconstruction``, which shares no code with the fusion).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.batch.sessions import Session
from pointshape.io.outdir import atomic_write_json, atomic_write_text
from pointshape.render.report import write_batch_report

#: Columns of summary.csv before the fusion columns (which depend on the pipeline).
CSV_COLUMNS = (
    "run",
    "input",
    "status",
    "error",
    "seconds",
    "points",
    "outliers",
    "n_primitives",
    "primitive_types",
    "radii_m",
    "axes",
    "posteriors",
    "object",
    "truth_radii_m",
    "radius_errors_m",
)


def truth_path(input_path: Path) -> Path:
    """Where a session's truth file lies: ``truth.json`` in or beside the input."""
    return (input_path if input_path.is_dir() else input_path.parent) / "truth.json"


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _primitive_summary(p: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "type": p.get("type"),
        "radius": p.get("radius"),
        "axis": p.get("axis") or p.get("normal"),
        "center": p.get("center"),
        "posterior": p.get("posterior") or {},
    }


def match_truth(
    primitives: Sequence[Mapping[str, Any]], truth: Mapping[str, Any]
) -> list[dict[str, Any]]:
    """Each true sphere or cylinder with the estimate of its type whose centre is nearest."""
    out = []
    for t in truth.get("primitives") or []:
        if t.get("type") not in ("sphere", "cylinder") or t.get("radius") is None:
            continue
        same = [p for p in primitives if p.get("type") == t["type"] and p.get("radius")]
        if not same:
            continue
        tc = np.asarray(t["center"], dtype=np.float64)
        best = min(same, key=lambda p: float(np.linalg.norm(np.asarray(p["center"]) - tc)))
        out.append(
            {
                "name": t.get("name"),
                "type": t["type"],
                "truth_radius": float(t["radius"]),
                "radius": float(best["radius"]),
                "radius_error": float(best["radius"]) - float(t["radius"]),
                "center_error": float(np.linalg.norm(np.asarray(best["center"]) - tc)),
            }
        )
    return out


def fusion_scores(run_dir: Path, truth_file: Path) -> dict[str, Any]:
    """Scores of the fused map against the session's truth, by ``pointshape.evaluation``
    (the same code as ``pointshape evaluate reconstruction``, which does not import the
    fusion it scores): completeness, median / 90th percentile distance and share within
    3 mm of the fused mesh, Brier and ECE of its voxels. Empty without a fused map or a
    truth the scorer can rebuild."""
    if not (run_dir / "fused_mesh.ply").is_file() or not truth_file.is_file():
        return {}
    from pointshape.errors import PointshapeError
    from pointshape.evaluation import evaluate_run, load_truth

    try:
        report = evaluate_run(run_dir, load_truth(truth_file), names=("fused",))
        fused = report["maps"].get("fused", {})
    except PointshapeError:
        return {}
    mesh, occ = fused.get("mesh", {}), fused.get("occupancy", {})
    scores = {
        "completeness": mesh.get("completeness"),
        "median_m": mesh.get("median_m"),
        "p90_m": mesh.get("p90_m"),
        "within_3mm": mesh.get("within_threshold"),
        "brier": occ.get("brier"),
        "ece": occ.get("ece"),
    }
    return {k: round(float(v), 6) for k, v in scores.items() if v is not None}


def session_row(session: Session, outcome: Mapping[str, Any], out_dir: Path) -> dict[str, Any]:
    """One row of the summary from a session's outcome and its run folder."""
    run_dir = out_dir / session.name
    row: dict[str, Any] = {
        "run": session.name,
        "input": str(session.input),
        "status": outcome["status"],
        "error": outcome.get("error") or "",
        "seconds": outcome.get("seconds"),
        "points": None,
        "outliers": None,
        "primitives": [],
        "object": None,
        "truth_matches": [],
        "fusion": None,
    }
    if row["status"] not in ("ok", "skipped"):
        return row
    result = _read_json(run_dir / "result.json") or {}
    row["points"] = result.get("n_points")
    row["outliers"] = result.get("n_outliers")
    row["primitives"] = [_primitive_summary(p) for p in result.get("primitives") or []]
    fusion = result.get("fusion")
    truth = _read_json(truth_path(session.input))
    if isinstance(truth, dict):
        row["object"] = truth.get("object")
        row["truth_matches"] = match_truth(row["primitives"], truth)
    if isinstance(fusion, dict):
        row["fusion"] = dict(fusion)
        scores = fusion_scores(run_dir, truth_path(session.input))
        if scores:
            row["fusion"]["scores"] = scores
    return row


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}", v, out)
    elif isinstance(value, int | float | str | bool) or value is None:
        out[prefix] = value


def _num(v: Any, digits: int = 6) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.{digits}g}"
    return str(v)


def csv_record(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row flattened for summary.csv (lists joined by ``;``, vectors by spaces)."""
    prims = row.get("primitives") or []
    matches = row.get("truth_matches") or []

    def post(p: Mapping[str, Any]) -> str:
        d = p.get("posterior") or {}
        return ",".join(f"{k}:{v:.4f}" for k, v in d.items())

    rec = {
        "run": row["run"],
        "input": row["input"],
        "status": row["status"],
        "error": row.get("error") or "",
        "seconds": _num(row.get("seconds")),
        "points": _num(row.get("points")),
        "outliers": _num(row.get("outliers")),
        "n_primitives": len(prims) if row["status"] in ("ok", "skipped") else "",
        "primitive_types": ";".join(str(p["type"]) for p in prims),
        "radii_m": ";".join(_num(p.get("radius")) for p in prims),
        "axes": ";".join(" ".join(_num(a, 5) for a in p.get("axis") or []) for p in prims),
        "posteriors": ";".join(post(p) for p in prims),
        "object": row.get("object") or "",
        "truth_radii_m": ";".join(_num(m["truth_radius"]) for m in matches),
        "radius_errors_m": ";".join(_num(m["radius_error"]) for m in matches),
    }
    flat: dict[str, Any] = {}
    if row.get("fusion"):
        _flatten("fusion", row["fusion"], flat)
    rec.update({k: _num(v) for k, v in flat.items()})
    return rec


def summary_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    """summary.csv's text: the fixed columns, then every fusion column any row has."""
    records = [csv_record(r) for r in rows]
    extra = sorted({k for rec in records for k in rec} - set(CSV_COLUMNS))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=[*CSV_COLUMNS, *extra], lineterminator="\n")
    writer.writeheader()
    writer.writerows(records)
    return buf.getvalue()


def write_summary(
    out_dir: Path, rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]
) -> list[Path]:
    """Write summary.json, summary.csv and report.html into the batch folder (atomically)."""
    out_dir = Path(out_dir)
    json_path = atomic_write_json(
        out_dir / "summary.json", {"batch": dict(meta), "sessions": list(rows)}
    )
    csv_path = atomic_write_text(out_dir / "summary.csv", summary_csv(rows))
    page = write_batch_report(out_dir, rows, meta)
    return [json_path, csv_path, page]
