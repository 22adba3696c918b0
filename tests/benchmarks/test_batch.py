"""Benchmark of ``pointshape batch`` against a serial loop of ``pointshape run``, same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_batch.py --benchmark-enable --benchmark-only -s``
(about 10 minutes on 2 cores; ``POINTSHAPE_BENCH_SESSIONS=20`` for a quick look).

- 200 simulated sessions (the simulator of ``pointshape simulate``: the seven objects of
  ``configs/objects`` but the wine bottle, seeds 1..200; 60 s at 15 Hz = 1,800 points), the
  tactile pipeline with its render steps removed;
- the peer: a serial loop of ``pointshape run`` (a subprocess per session, as a user's shell
  loop would do); ours: ``run_batch`` on an embedded LocalCluster of 2 workers;
- targets: throughput >= 1.7x the loop; scheduling overhead < 50 ms a session, measured as
  (seconds from the first session sent to the last back x workers - summed in-worker
  seconds) / sessions; the cluster's start-up (and worker warm-up) is printed beside it,
  and the same figure over the whole wall time; a few run folders identical (but for
  timings and the ``--out`` in the command) to what ``pointshape run`` wrote for the
  same session.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from pointshape.batch import run_batch, run_folder_name

ROOT = Path(__file__).resolve().parents[2]
N_SESSIONS = int(os.environ.get("POINTSHAPE_BENCH_SESSIONS", "200"))
N_WORKERS = 2
THROUGHPUT_TARGET = 1.7
OVERHEAD_TARGET_S = 0.050
OBJECTS = ("can", "tilted_can", "ball", "box", "mug", "board", "ball_on_post")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    from pointshape.sim import load_object, resolve_object, simulate_exploration
    from pointshape.sim.writer import write_simulation

    root = tmp_path_factory.mktemp("study")
    objects = {
        n: load_object(resolve_object(ROOT / "configs" / "objects" / f"{n}.yaml")) for n in OBJECTS
    }
    recordings = []
    for i in range(N_SESSIONS):
        name = OBJECTS[i % len(OBJECTS)]
        sim = simulate_exploration(objects[name], duration_s=60.0, rate_hz=15.0, seed=i + 1)
        folder = root / "sessions" / f"{i:03d}_{name}"
        write_simulation(folder, sim, units="cm")
        recordings.append(folder / "recording.txt")
    data = yaml.safe_load((ROOT / "pipelines" / "tactile_shape.yaml").read_text())
    data["steps"] = [s for s in data["steps"] if s["op"] != "render"]
    data["steps"][0].update(
        device=str(ROOT / "configs" / "devices" / "polhemus_liberty.yaml"),
        units="cm",
        sensor_offset_m=[0.0, 0.0, 0.006],
    )
    pipeline = root / "tactile_norender.yaml"
    pipeline.write_text(yaml.safe_dump(data, sort_keys=False))
    return {"root": root, "pipeline": pipeline, "recordings": recordings}


def _strip(obj):
    if isinstance(obj, dict):
        return {
            k: _strip(v)
            for k, v in obj.items()
            if k not in ("started_utc", "seconds", "command") and not k.endswith("_seconds")
        }
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def test_batch_vs_serial_pointshape_run(benchmark, study):
    prog = Path(sys.executable).with_name("pointshape")
    serial_out = study["root"] / "serial"
    t0 = time.perf_counter()
    for rec in study["recordings"]:
        subprocess.run(
            [str(prog), "run", str(study["pipeline"]), "--input", str(rec),
             "--out", str(serial_out / run_folder_name(rec))],
            check=True, env=_env(), capture_output=True,
        )  # fmt: skip
    serial_s = time.perf_counter() - t0

    batch_out = study["root"] / "batch"
    timing = {}

    def batch():
        t = time.perf_counter()
        res = run_batch(study["pipeline"], [str(r) for r in study["recordings"]], batch_out,
                        workers=N_WORKERS)  # fmt: skip
        timing["wall"] = time.perf_counter() - t
        return res

    res = benchmark.pedantic(batch, rounds=1, iterations=1)
    assert res.counts() == {"ok": N_SESSIONS}
    wall = timing["wall"]
    in_worker = sum(r["seconds"] for r in res.rows)
    overhead = (res.run_seconds * N_WORKERS - in_worker) / N_SESSIONS
    overhead_all = (wall * N_WORKERS - in_worker) / N_SESSIONS
    ratio = serial_s / wall
    print(
        f"\n{N_SESSIONS} sessions: serial pointshape run loop {serial_s:.1f} s "
        f"({serial_s / N_SESSIONS * 1e3:.0f} ms a session); batch on {N_WORKERS} local workers "
        f"{wall:.1f} s; throughput ratio {ratio:.2f}x (target >= {THROUGHPUT_TARGET}x); "
        f"in-worker {in_worker:.1f} s ({in_worker / N_SESSIONS * 1e3:.0f} ms a session); "
        f"scheduling overhead {overhead * 1e3:.1f} ms a session (target < "
        f"{OVERHEAD_TARGET_S * 1e3:.0f} ms); cluster start-up {res.startup_seconds:.1f} s; "
        f"overhead with start-up and summary {overhead_all * 1e3:.1f} ms a session"
    )
    for rec in study["recordings"][:: max(1, N_SESSIONS // 5)]:
        name = run_folder_name(rec)
        a, b = serial_out / name, batch_out / name
        files = sorted(p.name for p in a.iterdir())
        assert files == sorted(p.name for p in b.iterdir())
        for f in files:
            da, db = (a / f).read_bytes(), (b / f).read_bytes()
            if f.endswith(".json"):
                assert _strip(json.loads(da)) == _strip(json.loads(db)), f"{name}/{f}"
            elif f != "report.html":  # the page shows the command and timings
                assert da == db, f"{name}/{f}"
    assert ratio >= THROUGHPUT_TARGET
    assert overhead < OVERHEAD_TARGET_S
