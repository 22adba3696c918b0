"""Run one pipeline over many sessions on Dask (an embedded LocalCluster or a scheduler).

What crosses the worker boundary is plain data: a :class:`SessionTask` carries the
pipeline's YAML text, its path, the ``--set`` overrides, the input path and the run
folder; a worker answers with a small dict (status, error, seconds). Each session is
run by :func:`~pointshape.pipeline.run_pipeline`, the function ``pointshape run``
calls, so its run folder is the one ``pointshape run`` writes for it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import sys
import time
import traceback
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import yaml

from pointshape.batch.sessions import Session, discover_sessions
from pointshape.batch.summary import session_row, write_summary
from pointshape.errors import ConfigError, PointshapeError
from pointshape.io.outdir import MARKER, check_output_dir
from pointshape.pipeline import apply_override, load_pipeline, parse_pipeline, run_pipeline
from pointshape.pipeline.runner import pipeline_config

#: Times the scheduler reruns a session whose worker died before it counts as failed.
ALLOWED_FAILURES = 2


@dataclass(frozen=True)
class SessionTask:
    """One session as a worker receives it: text and paths only (no Open3D objects)."""

    name: str
    pipeline_yaml: str
    pipeline_path: str
    overrides: tuple[str, ...]
    input: str
    out_dir: str
    units: str | None
    argv: tuple[str, ...]


def _one_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return "; ".join(lines) or type(exc).__name__


def run_session(task: SessionTask) -> dict[str, Any]:
    """Run one session on a worker; bad input is an ``error`` outcome, not an exception.

    Returns
    -------
    dict
        ``name``, ``status`` (``ok``, ``error`` for bad input, ``internal`` for a bug),
        ``error`` (one line) and ``seconds`` (the whole task, in the worker).
    """
    t0 = time.perf_counter()
    status, error = "ok", ""
    try:
        data = yaml.safe_load(task.pipeline_yaml)
        for assignment in task.overrides:
            data = apply_override(data, assignment)
        pipe = parse_pipeline(data, task.pipeline_path)
        inp = Path(task.input)
        if not inp.exists():
            raise ConfigError(f"input {inp}: no such file or folder")
        run_pipeline(pipe, task.out_dir, input_path=inp, units=task.units, argv=list(task.argv))
    except PointshapeError as exc:
        status, error = "error", _one_line(exc)
    except Exception as exc:  # noqa: BLE001 - contained: one session, reported as internal
        status = "internal"
        where = traceback.extract_tb(exc.__traceback__)[-1]
        error = (
            f"{type(exc).__name__}: {_one_line(exc)} ({Path(where.filename).name}:{where.lineno})"
        )
    return {
        "name": task.name,
        "status": status,
        "error": error,
        "seconds": round(time.perf_counter() - t0, 6),
    }


class Progress(Protocol):
    """What the batch tells its caller while it runs (the CLI draws it)."""

    def start(self, total: int, skipped: int, dashboard: str | None) -> None: ...

    def update(self, row: dict[str, Any]) -> None: ...

    def close(self) -> None: ...


@dataclass
class BatchResult:
    """Rows of a finished batch, its timing and its exit status."""

    out_dir: Path
    rows: list[dict[str, Any]]
    wall_seconds: float
    n_workers: int
    dashboard: str | None = None
    #: Seconds to get the cluster ready (start or connect, warm the workers up).
    startup_seconds: float = 0.0
    #: Seconds from the first session sent to the last one back.
    run_seconds: float = 0.0
    files: list[Path] = field(default_factory=list)

    @property
    def exit_status(self) -> int:
        """0 all ok (or skipped), 2 some input was bad, 1 an internal error or crash."""
        statuses = {r["status"] for r in self.rows}
        if statuses & {"internal", "crashed"}:
            return 1
        return 2 if "error" in statuses else 0

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.rows:
            out[r["status"]] = out.get(r["status"], 0) + 1
        return out


def run_command(pipeline: Path, session: Session, run_dir: Path, task_args: dict) -> list[str]:
    """The ``pointshape run`` command line that writes the same run folder alone."""
    # The console script as this process was started (pointshape batch), else its name.
    prog = sys.argv[0] if sys.argv and Path(sys.argv[0]).name == "pointshape" else "pointshape"
    argv = [prog, "run", str(pipeline)]
    argv += ["--input", str(session.input), "--out", str(run_dir)]
    if task_args.get("units"):
        argv += ["--units", task_args["units"]]
    for assignment in task_args.get("overrides", ()):
        argv += ["--set", assignment]
    return argv


def _sha256(path: Path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except OSError:
        return None
    return h.hexdigest()


def is_complete(run_dir: Path, config: dict[str, Any], input_path: Path, units: str | None) -> bool:
    """Whether ``run_dir`` is a finished run of this configuration on this very input.

    Finished: pointshape's marker, manifest.json and result.json, and every output the
    manifest lists. The same run: the manifest's resolved configuration, input and unit
    override are these, and every file it read still has the checksum it recorded.
    """
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
        json.loads((run_dir / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not (run_dir / MARKER).is_file() or not isinstance(manifest, dict):
        return False
    if manifest.get("config") != json.loads(json.dumps(config)):
        return False
    if manifest.get("resolved_input") != str(input_path) or manifest.get("units_override") != units:
        return False
    if not all((run_dir / name).is_file() for name in manifest.get("outputs") or []):
        return False
    sums = manifest.get("inputs_sha256") or {}
    return bool(sums) and all(_sha256(Path(p)) == s for p, s in sums.items())


def remove_partial_folders(out_dir: Path) -> list[Path]:
    """Remove staging (``.NAME.partial-*``) and replaced (``.NAME.old-*``) run folders.

    Only folders pointshape made (they hold its marker file) directly under ``out_dir``;
    a batch that was killed, or a worker that died mid-run, leaves them behind.
    """
    removed = []
    if not out_dir.is_dir():
        return removed
    for path in out_dir.iterdir():
        name = path.name
        if not name.startswith(".") or not (".partial-" in name or ".old-" in name):
            continue
        if path.is_dir() and (path / MARKER).is_file():
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def _warm_up(own_worker: bool) -> bool:
    """Import what every session needs, once per worker, before the sessions are timed.

    A worker of the embedded cluster also ignores Ctrl-C (the terminal sends it to the
    whole process group): the batch process handles it and closes the cluster, so no
    worker prints a traceback of its own.
    """
    import signal
    import threading

    import open3d  # noqa: F401

    from pointshape.pipeline.registry import steps

    steps()
    if own_worker and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return True


def _dashboard_link(client) -> str | None:
    try:
        import bokeh  # noqa: F401 - the dashboard needs it
    except ImportError:
        return None
    try:
        return client.dashboard_link
    except Exception:  # noqa: BLE001 - no dashboard is not an error
        return None


def _start_client(workers: int | None, scheduler: str | None):
    """A Dask client: on an existing scheduler, or on an embedded LocalCluster."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:  # the cluster's own settings (allowed-failures: 3 by default) apply
        try:
            return Client(scheduler, timeout="5s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(
                f"--scheduler {scheduler}: cannot connect ({exc}); "
                "expected the address of a running Dask scheduler, e.g. tcp://HOST:8786"
            ) from None
    n = workers or os.cpu_count() or 1
    try:
        import bokeh  # noqa: F401

        dashboard: str | None = ":0"
    except ImportError:
        dashboard = None
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            memory_limit="auto",  # the machine's memory split between the workers
            dashboard_address=dashboard,
            silence_logs=logging.ERROR,
        )
    return Client(cluster), cluster


def run_batch(
    pipeline: str | Path,
    inputs: Sequence[str],
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    overrides: Sequence[str] = (),
    units: str | None = None,
    progress: Progress | None = None,
    session_fn: Callable[[SessionTask], dict[str, Any]] = run_session,
) -> BatchResult:
    """Run ``pipeline`` on every session of ``inputs``; write the summary and report.

    Parameters
    ----------
    pipeline : path
        Pipeline YAML file; it is validated (with ``overrides``) before anything runs.
    inputs : sequence of str
        Files, folders or glob patterns (:func:`discover_sessions`).
    out_dir : path
        Batch folder: one run folder per session, ``summary.json``, ``summary.csv``,
        ``report.html``.
    workers : int, optional
        Workers of the embedded LocalCluster (default: one per core).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:8786``) instead.
    resume : bool
        Skip sessions whose run folder is complete for this configuration and input.
    session_fn : callable
        What a worker runs per session (:func:`run_session`); importable by the workers.

    Raises
    ------
    ConfigError
        A bad pipeline, override, input pattern or output folder (nothing has run).
    """
    pipeline = Path(pipeline)
    pipe = load_pipeline(pipeline, list(overrides))
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers: expected at least 1, got {workers}")
    pipeline_yaml = pipeline.read_text(encoding="utf-8")
    config = pipeline_config(pipe)
    sessions = discover_sessions(list(inputs))
    out_dir = Path(out_dir).resolve()
    for s in sessions:  # a missing input is that session's own error
        check_output_dir(out_dir / s.name, [s.input] if s.input.exists() else [])
    out_dir.mkdir(parents=True, exist_ok=True)
    remove_partial_folders(out_dir)
    t_start = time.perf_counter()
    outcomes: dict[str, dict[str, Any]] = {}
    todo: list[Session] = []
    for s in sessions:
        if resume and is_complete(out_dir / s.name, config, s.input, units):
            outcomes[s.name] = {"name": s.name, "status": "skipped", "error": "", "seconds": None}
        else:
            todo.append(s)
    rows: dict[str, dict[str, Any]] = {}
    for s in sessions:
        if s.name in outcomes:
            rows[s.name] = session_row(s, outcomes[s.name], out_dir)
    dashboard = None
    n_workers = 0
    startup = run_seconds = 0.0
    if todo:
        client, cluster = _start_client(workers, scheduler)
        try:
            from distributed import as_completed

            client.run(_warm_up, cluster is not None)
            n_workers = len(client.scheduler_info().get("workers", {})) or (workers or 0)
            t_submit = time.perf_counter()
            startup = t_submit - t_start
            dashboard = _dashboard_link(client)
            if progress is not None:
                progress.start(len(sessions), len(sessions) - len(todo), dashboard)
            args = {"units": units, "overrides": tuple(overrides)}
            batch_id = uuid.uuid4().hex[:8]
            futures: dict[str, Session] = {}
            submitted = []
            for s in todo:
                task = SessionTask(
                    name=s.name,
                    pipeline_yaml=pipeline_yaml,
                    pipeline_path=str(pipeline.resolve()),
                    overrides=tuple(overrides),
                    input=str(s.input),
                    out_dir=str(out_dir / s.name),
                    units=units,
                    argv=tuple(run_command(pipeline.resolve(), s, out_dir / s.name, args)),
                )
                key = f"pointshape-{batch_id}-{s.name}"
                submitted.append(client.submit(session_fn, task, key=key, pure=False))
                futures[key] = s
            for fut in as_completed(submitted):
                s = futures[fut.key]
                outcomes[s.name] = _outcome(fut, s)
                rows[s.name] = session_row(s, outcomes[s.name], out_dir)
                if progress is not None:
                    progress.update(rows[s.name])
            run_seconds = time.perf_counter() - t_submit
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
            remove_partial_folders(out_dir)
            if progress is not None:
                progress.close()
    elif progress is not None:
        progress.start(len(sessions), len(sessions), None)
        progress.close()
    wall = time.perf_counter() - t_start
    ordered = [rows[s.name] for s in sessions]
    result = BatchResult(
        out_dir,
        ordered,
        round(wall, 3),
        n_workers,
        dashboard,
        round(startup, 3),
        round(run_seconds, 3),
    )
    meta = {
        "pipeline": str(pipeline.resolve()),
        "pipeline_name": pipe.name,
        "config": config,
        "overrides": list(overrides),
        "units": units,
        "scheduler": scheduler or "LocalCluster",
        "n_workers": n_workers,
        "wall_seconds": result.wall_seconds,
        "startup_seconds": result.startup_seconds,
        "run_seconds": result.run_seconds,
        "counts": result.counts(),
        "exit_status": result.exit_status,
    }
    result.files = write_summary(out_dir, ordered, meta)
    return result


def _outcome(fut, session: Session) -> dict[str, Any]:
    """A worker's answer, or the failure Dask reports for its task."""
    from distributed import KilledWorker

    try:
        return fut.result()
    except KilledWorker as exc:
        return {
            "name": session.name,
            "status": "crashed",
            "error": f"its worker died each time it ran (Dask KilledWorker: {_one_line(exc)})",
            "seconds": None,
        }
    except Exception as exc:  # noqa: BLE001 - any other task failure is contained too
        return {
            "name": session.name,
            "status": "internal",
            "error": f"{type(exc).__name__}: {_one_line(exc)}",
            "seconds": None,
        }
