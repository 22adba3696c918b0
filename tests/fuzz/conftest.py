"""The fuzzing harness: mutate a good file of each kind the CLI reads, run the CLI, judge it.

Budget: ``POINTSHAPE_FUZZ_EXAMPLES`` examples per test (default 4, derandomized, so the
normal test run is quick and reproducible); ``make fuzz`` sets a larger budget and a
random seed. Every run must end with exit 0 and a sane result, or exit 2 and one
``error:`` line per problem; never exit 1, a signal, a hang (``FUZZ_TIMEOUT_S``), a
traceback, library chatter on the terminal, a staging folder left behind, or a file
written outside the run folder.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from pointshape.cli import main
from pointshape.io._native import native_output_captured

ROOT = Path(__file__).resolve().parents[2]
DATASETS = ROOT / "datasets"
DEVICE = ROOT / "configs/devices/polhemus_liberty.yaml"
EXAMPLES = int(os.environ.get("POINTSHAPE_FUZZ_EXAMPLES", "4"))
FUZZ_TIMEOUT_S = float(os.environ.get("POINTSHAPE_FUZZ_TIMEOUT_S", "60"))

settings.register_profile(
    "pointshape-fuzz",
    max_examples=EXAMPLES,
    deadline=None,
    derandomize="POINTSHAPE_FUZZ_EXAMPLES" not in os.environ,
    database=None,
    print_blob=True,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.function_scoped_fixture,
        HealthCheck.data_too_large,
        HealthCheck.large_base_example,
    ],
)
FUZZ = settings.get_profile("pointshape-fuzz")

# --------------------------------------------------------------------------- mutations
#: Tokens that break parsers: numbers at the edges, separators, control bytes, escapes.
TOKENS = [
    b"nan", b"NaN", b"inf", b"-inf", b"1e309", b"-1e309", b"1e-320", b"-0", b"0", b"-1",
    b"1e9", b"1e12", b"99999999999999999999", b"4294967295", b"4294967296", b"65535",
    b"2147483648", b"-2147483649", b"0x10", b"1_000", b"", b" ", b"\t", b"\n", b"\r\n",
    b"\r", b"\x00", b"\x07", b"\x1b[31m", b"\xff\xfe", b"\xef\xbb\xbf", b"\xc3\x28", b",",
    b";", b"#", b"..", b"../", b"/", b"%s", b"{}", b"[]", b"*a", b"&a", b"!!python/object",
    b"~", b"null", b"true", b"'", b'"', b"\\", b"\xe2\x80\xae",
]  # fmt: skip


@st.composite
def mutation_ops(draw, max_ops: int = 4):
    """A list of (op, where in [0, 1), how long, payload) to apply to a byte string."""
    n = draw(st.integers(1, max_ops))
    return [
        (
            draw(st.sampled_from(["flip", "delete", "insert", "replace", "duplicate", "truncate"])),
            draw(st.floats(0, 1, exclude_max=True)),
            draw(st.integers(1, 64)),
            draw(st.one_of(st.sampled_from(TOKENS), st.binary(min_size=1, max_size=8))),
        )
        for _ in range(n)
    ]


def apply_ops(data: bytes, ops, start: int = 0) -> bytes:
    """Apply :func:`mutation_ops` to ``data[start:]`` (``start`` keeps a prefix intact)."""
    buf = bytearray(data)
    for op, where, length, payload in ops:
        span = max(len(buf) - start, 1)
        i = start + int(where * span)
        if op == "flip" and i < len(buf):
            buf[i] ^= 1 << (length % 8)
        elif op == "delete":
            del buf[i : i + length]
        elif op == "insert":
            buf[i:i] = payload
        elif op == "replace":
            buf[i : i + len(payload)] = payload
        elif op == "duplicate":
            buf[i:i] = buf[i : i + length] * 3
        elif op == "truncate":
            del buf[max(i, start + 1) :]
    return bytes(buf)


@st.composite
def token_edits(draw, max_edits: int = 3):
    """Replace whole whitespace-separated tokens of a text file: (which token, new token)."""
    n = draw(st.integers(1, max_edits))
    return [
        (draw(st.floats(0, 1, exclude_max=True)), draw(st.sampled_from(TOKENS))) for _ in range(n)
    ]


def apply_token_edits(data: bytes, edits, first_line: int = 0) -> bytes:
    lines = data.split(b"\n")
    for where, token in edits:
        i = first_line + int(where * max(len(lines) - first_line, 1))
        if i >= len(lines):
            continue
        parts = lines[i].split(b" ")
        j = int(where * 7919) % max(len(parts), 1)
        parts[j] = token
        lines[i] = b" ".join(parts)
    return b"\n".join(lines)


def header_edit(data: bytes, key: bytes, value: bytes) -> bytes:
    """Replace the value of header line ``KEY ...`` (PCD) or ``element vertex N`` (PLY)."""
    out = []
    done = False
    for line in data.split(b"\n"):
        if not done and line.startswith(key + b" "):
            line = key + b" " + value
            done = True
        out.append(line)
    return b"\n".join(out)


# --------------------------------------------------------------------------- the judge
class Hang(BaseException):
    """The CLI ran past ``FUZZ_TIMEOUT_S``."""


@contextlib.contextmanager
def time_limit(seconds: float):
    def on_alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _tree(root: Path, skip: Path) -> dict[str, int]:
    out = {}
    for p in root.rglob("*"):
        if p == skip or skip in p.parents:
            continue
        out[str(p.relative_to(root))] = p.stat().st_size if p.is_file() else -1
    return out


@dataclass
class Outcome:
    code: int
    stdout: str
    stderr: str
    out: Path


def run_cli(argv: list[str], work: Path, out: Path, one_line: bool = True) -> Outcome:
    """Run ``main(argv)`` in-process from ``work`` and check every promise of the CLI."""
    before = _tree(work, out)
    stdout, stderr = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(work)
    try:
        with (
            native_output_captured() as chatter,
            contextlib.redirect_stdout(stdout),
            contextlib.redirect_stderr(stderr),
            time_limit(FUZZ_TIMEOUT_S),
        ):
            code = main(argv)
    finally:
        os.chdir(cwd)
    result = Outcome(code, stdout.getvalue(), stderr.getvalue(), out)
    judge(result, work, before, chatter, one_line)
    return result


def run_cli_subprocess(argv: list[str], work: Path, out: Path) -> Outcome:
    """The same judge for a child process (catches segfaults and aborts as signals)."""
    before = _tree(work, out)
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (
        os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else ""
    )
    proc = subprocess.run(
        [sys.executable, "-m", "pointshape", *argv],
        cwd=work,
        capture_output=True,
        text=True,
        env=env,
        timeout=FUZZ_TIMEOUT_S * 2,
    )
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}: {proc.stderr[-2000:]}"
    result = Outcome(proc.returncode, proc.stdout, proc.stderr, out)
    judge(result, work, before, [], True)
    return result


def _strict_json(text: str):
    def bad_constant(name):
        raise AssertionError(f"result holds {name}")

    return json.loads(text, parse_constant=bad_constant)


def judge(r: Outcome, work: Path, before: dict, chatter: list[str], one_line: bool) -> None:
    assert r.code in (0, 2), f"exit {r.code}: {r.stderr[-3000:]}"
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    assert not chatter, f"library chatter on the terminal: {chatter[:5]}"
    assert "\x1b[" not in r.stdout + r.stderr, "colour codes in the output"
    after = _tree(work, r.out)
    assert after == before, f"written outside the run folder: {set(after) ^ set(before)}"
    parent = r.out.parent
    left = [p.name for p in parent.iterdir() if ".partial-" in p.name or p.name.endswith(".lock")]
    assert not left, f"left behind: {left}"
    if r.code == 2:
        lines = r.stderr.strip().splitlines()
        assert lines and all(ln.startswith("error: ") for ln in lines), r.stderr
        if one_line:
            assert len(lines) == 1, r.stderr
        assert not r.out.exists() or (r.out / "manifest.json").exists()


def check_run_folder(r: Outcome, min_points: int = 1) -> dict | None:
    """A successful run's folder: result.json without NaN, the manifest, its outputs."""
    if r.code != 0:
        return None
    result = _strict_json((r.out / "result.json").read_text())
    manifest = _strict_json((r.out / "manifest.json").read_text())
    for name in manifest["outputs"]:
        assert (r.out / name).is_file(), name
    n = result.get("n_points")
    if n is not None:
        assert isinstance(n, int) and n >= min_points, n
    return result


def finite(values) -> bool:
    return all(math.isfinite(v) for v in np.ravel(values))


def pipeline(work: Path, name: str, steps: str, input_path: Path) -> Path:
    p = work / f"{name}.yaml"
    p.write_text(f"name: {name}\ninput: {input_path}\nsteps:\n{steps}")
    return p


TRACKER_STEPS = (
    f"  - op: read_tracker\n    device: {DEVICE}\n    units: cm\n    sample_rate_hz: 15\n"
    "  - op: filter_outliers\n    std_ratio: 3.0\n"
    "  - op: export_cloud\n    formats: [xyz]\n"
)
CLOUD_STEPS = (
    "  - op: read_cloud\n    units: m\n"
    "  - op: filter_outliers\n    nb_neighbors: 10\n"
    "  - op: export_cloud\n    formats: [ply]\n"
)


def fresh(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A new (work, input folder, run folder) per example (hypothesis reuses ``tmp_path``)."""
    import tempfile

    work = Path(tempfile.mkdtemp(dir=tmp_path))
    (work / "in").mkdir()
    (work / "runs").mkdir()
    return work, work / "in", work / "runs" / "run"
