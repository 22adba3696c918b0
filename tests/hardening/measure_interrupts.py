"""Measure how long the CLI takes to exit after SIGINT / SIGTERM at random moments.

    PYTHONPATH=. python tests/hardening/measure_interrupts.py [TRIALS]

Runs ``pipelines/cloud_shape.yaml`` (read, filter, retrieve, three renders, exports),
signals its process group (as Ctrl-C in a terminal does) at a seeded random moment, and
prints the exit status, the first line of stderr and the seconds from signal to exit.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def main(trials: int = 10) -> None:
    rng = np.random.default_rng(0)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    waits = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(trials):
            sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
            out = Path(tmp) / f"run{i}"
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "pointshape",
                    "run",
                    str(ROOT / "pipelines/cloud_shape.yaml"),
                ]
                + ["--out", str(out)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
                start_new_session=True,
            )
            delay = float(rng.uniform(0.5, 8.0))
            time.sleep(delay)
            t0 = time.monotonic()
            os.killpg(proc.pid, sig)
            _, err = proc.communicate()
            dt = time.monotonic() - t0
            staging = [p.name for p in Path(tmp).iterdir() if ".partial-" in p.name]
            waits.append(dt)
            first = (err.strip().splitlines() or [""])[0]
            print(
                f"{sig.name:7s} at {delay:4.1f} s: exit {proc.returncode:3d} {first!r:16s} "
                f"after {dt:.3f} s; staging left: {staging or 'none'}; "
                f"run folder: {'yes' if out.exists() else 'no'}"
            )
    print(f"exit after the signal: median {np.median(waits):.3f} s, max {max(waits):.3f} s")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10)
