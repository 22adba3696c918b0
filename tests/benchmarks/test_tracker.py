"""Benchmarks of the tracker readers against their peers, measured in the same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_tracker.py --benchmark-enable -s``

Target (issue 2): a 1,000,000-line Liberty ASCII file in under 2 s and under 500 MB.
Peers: ``numpy.loadtxt`` (NumPy's C parser) on the same ASCII file, and ``numpy.fromfile``
with the record dtype on the same binary file. They parse the same numbers but check
nothing of the format (no stations, flags, frames, units, line-exact errors).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from pointshape.io.liberty import (
    _binary_dtype,
    _layout,
    read_liberty_ascii,
    read_liberty_binary,
    write_liberty_ascii,
    write_liberty_binary,
)
from pointshape.io.recording import TrackerRecording

N_LINES = 1_000_000
TARGET_S = 2.0
TARGET_MB = 500.0


def _recording(n_lines: int) -> TrackerRecording:
    rng = np.random.default_rng(0)
    n_frames = n_lines // 2
    return TrackerRecording(
        station=np.tile([1, 2], n_frames),
        position=rng.uniform(-0.6, 0.6, (n_lines, 3)),
        euler_deg=rng.uniform(-179.0, 179.0, (n_lines, 3)),
        time=np.repeat(np.arange(n_frames) / 240.0, 2),
        frame=np.repeat(np.arange(n_frames), 2),
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("tracker_bench")
    rec = _recording(N_LINES)
    ascii_path = write_liberty_ascii(folder / "1m.txt", rec, units="cm")
    # variable-width variant (what a hand-made or re-exported file may look like)
    table = np.column_stack([rec.station, rec.position * 100, rec.euler_deg])
    var_path = folder / "1m_variable.txt"
    np.savetxt(var_path, table, fmt=["%d"] + ["%.6g"] * 6, newline="\r\n")
    bin_path = write_liberty_binary(folder / "1m.bin", rec, units="cm")
    return {"ascii": ascii_path, "variable": var_path, "binary": bin_path}


def _best(fn, rounds: int = 3) -> float:
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _report(name: str, ours: float, peer: float, peer_name: str) -> None:
    print(
        f"\n{name}: pointshape {ours:.3f} s, {peer_name} {peer:.3f} s, "
        f"ratio pointshape/{peer_name} = {ours / peer:.2f} (target < {TARGET_S} s)"
    )


def test_liberty_ascii_1m_lines(benchmark, files):
    path = files["ascii"]
    rec = benchmark.pedantic(
        read_liberty_ascii,
        args=(path, "cm"),
        kwargs={"sample_rate_hz": 240.0},
        rounds=3,
        iterations=1,
    )
    assert len(rec) == N_LINES and rec.frame[-1] == N_LINES // 2 - 1
    ours = benchmark.stats.stats.min
    peer = _best(lambda: np.loadtxt(path))
    _report("Liberty ASCII, 1,000,000 fixed-width lines", ours, peer, "numpy.loadtxt")


def test_liberty_ascii_1m_lines_variable_width(benchmark, files):
    path = files["variable"]
    rec = benchmark.pedantic(
        read_liberty_ascii,
        args=(path, "cm"),
        kwargs={"sample_rate_hz": 240.0},
        rounds=2,
        iterations=1,
    )
    assert len(rec) == N_LINES
    ours = benchmark.stats.stats.min
    peer = _best(lambda: np.loadtxt(path), rounds=2)
    _report("Liberty ASCII, 1,000,000 variable-width lines", ours, peer, "numpy.loadtxt")


def test_liberty_binary_1m_records(benchmark, files):
    path = files["binary"]
    rec = benchmark.pedantic(
        read_liberty_binary,
        args=(path, "cm"),
        kwargs={"sample_rate_hz": 240.0},
        rounds=3,
        iterations=1,
    )
    assert len(rec) == N_LINES
    ours = benchmark.stats.stats.min
    dtype = _binary_dtype(_layout((2, 4)))
    peer = _best(lambda: np.fromfile(path, dtype=dtype))
    _report("Liberty binary, 1,000,000 records", ours, peer, "numpy.fromfile")


_RSS_SCRIPT = """
import json, sys, time
import numpy as np
from pointshape.io.liberty import read_liberty_ascii
def status_mb(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
before = status_mb("VmRSS")
t0 = time.perf_counter()
c0 = time.process_time()
rec = read_liberty_ascii(sys.argv[1], "cm", sample_rate_hz=240.0)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
# VmHWM, not ru_maxrss: Linux keeps ru_maxrss across execve, so a child forked from a big
# pytest process would report the parent's peak.
peak = status_mb("VmHWM")
print(json.dumps({"rss_before_mb": before, "peak_rss_mb": peak, "n": len(rec),
                  "wall_s": wall, "cpu_s": cpu}))
"""


def test_liberty_ascii_1m_lines_memory(benchmark, files):
    """Peak memory of one read: traced numpy/Python allocations, and the process's peak RSS
    above its size after the imports (in a fresh interpreter, timed by the benchmark)."""
    path = files["ascii"]
    tracemalloc.start()
    read_liberty_ascii(path, "cm", sample_rate_hz=240.0)
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out = benchmark.pedantic(
        subprocess.run,
        args=([sys.executable, "-c", _RSS_SCRIPT, str(path)],),
        kwargs={"capture_output": True, "text": True, "check": True},
        rounds=1,
        iterations=1,
    )
    info = json.loads(out.stdout.strip().splitlines()[-1])
    rss = info["peak_rss_mb"] - info["rss_before_mb"]
    tracemalloc.start()
    np.loadtxt(path)
    _, traced_peer = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(
        f"\nLiberty ASCII 1,000,000 lines ({path.stat().st_size / 1e6:.0f} MB file): "
        f"traced peak {traced / 1e6:.0f} MB (numpy.loadtxt {traced_peer / 1e6:.0f} MB), "
        f"process peak RSS +{rss:.0f} MB over {info['rss_before_mb']:.0f} MB after imports; "
        f"fresh process: {info['wall_s']:.3f} s wall, {info['cpu_s']:.3f} s CPU "
        f"(target < {TARGET_MB:.0f} MB)"
    )
    assert info["n"] == N_LINES
    assert traced / 1e6 < TARGET_MB and rss < TARGET_MB
