"""Run a validated pipeline into a run folder: result.json, manifest.json and step outputs."""

from __future__ import annotations

import hashlib
import platform
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from pointshape.io.outdir import atomic_write_json, raise_if_interrupted, staged_output_dir
from pointshape.pipeline.config import Pipeline, step_label
from pointshape.pipeline.context import RunContext
from pointshape.pipeline.registry import steps
from pointshape.render.report import REPORT_FILES, write_run_report

_PACKAGES = (
    "pointshape",
    "numpy",
    "scipy",
    "scikit-learn",
    "open3d-cpu",
    "open3d",
    "opencv-python-headless",
    "pydantic",
    "PyYAML",
)


@dataclass
class RunReport:
    out_dir: Path
    result: dict[str, Any]
    step_seconds: dict[str, float]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _checksums(paths: list[Path]) -> dict[str, str]:
    out = {}
    for p in paths:
        files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
        for f in files:
            out[str(f)] = _sha256(f)
    return out


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def pipeline_config(pipeline: Pipeline) -> dict[str, Any]:
    """The resolved configuration of a run, as ``manifest.json["config"]`` stores it."""
    return {
        "name": pipeline.name,
        "input": pipeline.input,
        "seed": pipeline.seed,
        "steps": [s.model_dump(mode="json") for s in pipeline.steps],
    }


def run_pipeline(
    pipeline: Pipeline,
    out_dir: str | Path,
    input_path: str | Path | None = None,
    units: str | None = None,
    argv: list[str] | None = None,
    allow_input_folder: bool = False,
) -> RunReport:
    """Run ``pipeline``; the outputs appear in ``out_dir`` only if every step succeeds.

    ``out_dir`` may lie in the input's folder only with ``allow_input_folder=True``; a folder
    pointshape did not make is never replaced.
    """
    base_dir = pipeline.source.parent.resolve()
    if input_path is not None:
        inp: Path | None = Path(input_path).resolve()
    elif pipeline.input is not None:
        inp = (base_dir / pipeline.input).resolve()
    else:
        inp = None
    registry = steps()
    started = datetime.now(UTC)
    protected = [inp] if inp is not None and not allow_input_folder else []
    with staged_output_dir(out_dir, protected) as staging:
        ctx = RunContext(
            base_dir=base_dir, out_dir=staging, input_path=inp, units=units, seed=pipeline.seed
        )
        if inp is not None:
            ctx.result["input"] = str(inp)
        timings: dict[str, float] = {}
        for index, params in enumerate(pipeline.steps):
            raise_if_interrupted()
            label = step_label(index, params)
            ctx.step = label
            t0 = time.perf_counter()
            registry[params.op][1](ctx, params)
            timings[label] = round(time.perf_counter() - t0, 6)
        ctx.outputs[:0] = ["result.json", "manifest.json", *REPORT_FILES]
        atomic_write_json(staging / "result.json", ctx.result)
        manifest = {
            "pipeline": str(pipeline.source.resolve()),
            "name": pipeline.name,
            "command": argv if argv is not None else sys.argv,
            "started_utc": started.isoformat(timespec="seconds"),
            "config": pipeline_config(pipeline),
            "resolved_input": None if inp is None else str(inp),
            "units_override": units,
            "inputs_sha256": _checksums(ctx.inputs),
            "versions": package_versions(),
            "step_seconds": timings,
            "total_seconds": round(sum(timings.values()), 6),
            "outputs": ctx.outputs,
        }
        atomic_write_json(staging / "manifest.json", manifest)
        write_run_report(staging, ctx.result, manifest, clouds=ctx.clouds, meshes=ctx.meshes)
    return RunReport(out_dir=Path(out_dir).resolve(), result=ctx.result, step_seconds=timings)
