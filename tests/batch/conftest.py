"""Sessions and pipelines for the batch tests (copied from datasets/ into tmp folders)."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
OBJECTS = ROOT / "datasets" / "objects"
BOTTLE = ROOT / "datasets" / "wine_bottle"
DEVICE = ROOT / "configs" / "devices" / "polhemus_liberty.yaml"
POINTSHAPE = Path(sys.executable).with_name("pointshape")


def cli_env() -> dict[str, str]:
    """The environment of a CLI subprocess: this checkout first on the path."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def pointshape_cmd(*args: str | Path) -> list[str]:
    """``pointshape ARGS`` as a subprocess command (the venv's console script)."""
    prog = [str(POINTSHAPE)] if POINTSHAPE.exists() else [sys.executable, "-m", "pointshape.cli"]
    return [*prog, *map(str, args)]


def run_cli(*args: str | Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        pointshape_cmd(*args),
        capture_output=True,
        text=True,
        env=cli_env(),
        timeout=timeout,
        cwd=ROOT,
    )


def tactile_pipeline(folder: Path) -> Path:
    """pipelines/tactile_shape.yaml without its render steps, recordings in cm."""
    data = yaml.safe_load((ROOT / "pipelines" / "tactile_shape.yaml").read_text())
    data["steps"] = [s for s in data["steps"] if s["op"] != "render"]
    data["steps"][0]["device"] = str(DEVICE)
    data["steps"][0]["units"] = "cm"
    path = folder / "tactile_norender.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def touch_stereo_pipeline(folder: Path) -> Path:
    """Touch and vision of a session folder (recording.txt, stereo/{left,right,rig})."""
    text = f"""\
name: touch_and_stereo
steps:
  - op: read_tracker
    device: {DEVICE}
    units: cm
  - op: filter_outliers
  - op: retrieve_shapes
  - op: export_meshes
    formats: [ply]
  - op: export_cloud
    name: points
    formats: [ply]
  - op: read_stereo
    left: stereo/left.png
    right: stereo/right.png
    rig: stereo/rig.json
    rectify: true
  - op: disparity
    method: sgbm
    num_disparities: 144
  - op: stereo_cloud
    output: stereo
    frame: world
    max_depth_m: 1.5
"""
    path = folder / "touch_and_stereo.yaml"
    path.write_text(text)
    return path


def copy_object(name: str, dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    for f in ("recording.txt", "truth.json"):
        shutil.copy(OBJECTS / name / f, dest / f)
    return dest / "recording.txt"


def add_stereo(session: Path) -> None:
    (session / "stereo").mkdir(exist_ok=True)
    for f in ("left.png", "right.png", "rig.json"):
        shutil.copy(BOTTLE / "stereo" / "bottle" / f, session / "stereo" / f)


# ------------------------------------------------------------------ external cluster


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class dask_cluster:  # noqa: N801 - used as a context manager like a function
    """``dask scheduler`` and ``dask worker`` subprocesses on 127.0.0.1 (the venv's dask)."""

    def __init__(self, n_workers: int) -> None:
        self.n_workers = n_workers
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> str:
        dask = Path(sys.executable).with_name("dask")
        if not dask.exists():
            pytest.skip(f"no dask command beside {sys.executable}")
        port = _free_port()
        address = f"tcp://127.0.0.1:{port}"
        env = cli_env()
        common = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.procs.append(
            subprocess.Popen(
                [
                    str(dask),
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    str(port),
                    "--no-dashboard",
                ],
                **common,
            )
        )
        for _ in range(self.n_workers):
            self.procs.append(
                subprocess.Popen(
                    [
                        str(dask),
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                        "--memory-limit",
                        "2GiB",
                    ],
                    **common,
                )
            )
        from distributed import Client

        client = Client(address, timeout="60s")
        try:
            client.wait_for_workers(self.n_workers, timeout=90)
        finally:
            client.close()
        return address

    def __exit__(self, *exc) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.fixture(scope="session")
def bt() -> SimpleNamespace:
    """The helpers of this folder, for the tests (conftest is not importable by name)."""
    return SimpleNamespace(
        cli_env=cli_env,
        pointshape_cmd=pointshape_cmd,
        run_cli=run_cli,
        tactile_pipeline=tactile_pipeline,
        copy_object=copy_object,
        dask_cluster=dask_cluster,
        free_port=_free_port,
    )


@pytest.fixture(scope="session")
def mixed_sessions(tmp_path_factory) -> dict:
    """Two good touch+stereo sessions and three broken ones (empty, junk, no right image)."""
    root = tmp_path_factory.mktemp("mixed")
    sessions = root / "sessions"
    good = []
    for name, obj in (("s1_can", "can"), ("s2_ball", "ball")):
        rec = copy_object(obj, sessions / name)
        add_stereo(sessions / name)
        good.append(rec)
    empty = sessions / "s3_empty"
    empty.mkdir()
    (empty / "recording.txt").write_bytes(b"")
    add_stereo(empty)
    junk = sessions / "s4_junk"
    junk.mkdir()
    (junk / "recording.txt").write_bytes(bytes(range(256)) * 8)
    add_stereo(junk)
    nostereo = copy_object("mug", sessions / "s5_nostereo")
    add_stereo(sessions / "s5_nostereo")
    (sessions / "s5_nostereo" / "stereo" / "right.png").unlink()
    return {
        "root": root,
        "pipeline": touch_stereo_pipeline(root),
        "pattern": str(sessions / "*" / "recording.txt"),
        "good": good,
        "bad": {
            "empty": empty / "recording.txt",
            "junk": junk / "recording.txt",
            "nostereo": nostereo,
        },
    }


@pytest.fixture(scope="session")
def mixed_batch(mixed_sessions) -> dict:
    """``pointshape batch`` over the mixed sessions on 2 local workers (run once)."""
    out = mixed_sessions["root"] / "out_local"
    proc = run_cli(
        "batch",
        mixed_sessions["pipeline"],
        mixed_sessions["pattern"],
        "--out",
        out,
        "--workers",
        "2",
    )
    summary = (
        json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None
    )
    return {**mixed_sessions, "out": out, "proc": proc, "summary": summary}
