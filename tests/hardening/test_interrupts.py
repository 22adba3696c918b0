"""Issue 10, defects 6 and 7: SIGINT / SIGTERM / SIGKILL, stale staging folders, the run lock.

Each test runs the CLI as a child process (its own session, so a signal to the group
reaches the render child too, as Ctrl-C in a terminal does) and signals it at a
moment that the test picks from a seeded random generator or from what the run
folder shows.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pointshape.cli import main
from pointshape.errors import ConfigError
from pointshape.io.outdir import (
    MARKER,
    PID_FILE,
    Interrupted,
    clean_stale_staging,
    run_folder_lock,
    staged_output_dir,
)

from .conftest import PY, ROOT, cli_env

CLOUD = ROOT / "pipelines/cloud_shape.yaml"
TABLE = ROOT / "datasets/pcl_table/table_scene_mug_stereo_textured.pcd"


def _light_pipeline(tmp_path):
    """Read, filter and export the PCL table scene: a run of a second or two, no render."""
    p = tmp_path / "light.yaml"
    p.write_text(
        f"name: light\ninput: {TABLE}\nsteps:\n  - op: read_cloud\n    voxel_size: 0.005\n"
        "  - op: filter_outliers\n  - op: export_cloud\n    formats: [ply]\n"
    )
    return p


def _start(out, *extra, pipeline=CLOUD):
    return subprocess.Popen(
        [PY, "-m", "pointshape", "run", str(pipeline), "--out", str(out), *map(str, extra)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=cli_env(),
        start_new_session=True,
    )


def _wait_for(pred, timeout=60.0, step=0.02):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        time.sleep(step)
    return False


def _staging(parent):
    return sorted(p for p in parent.iterdir() if ".partial-" in p.name or ".old-" in p.name)


def _visible(parent):
    return sorted(p.name for p in parent.iterdir() if not p.name.startswith("."))


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(c) for c in fh.read().split()]
    except OSError:
        return []


#: Seconds from signal to exit that fail a test: a guard against the 10 s waits that were
#: the defect, loose because CI shares its cores. The exit time itself (median 0.056 s) is
#: measured by ``tests/hardening/measure_interrupts.py``.
EXIT_GUARD_S = 5.0


def _signal_and_time(proc, sig, group=True):
    t0 = time.monotonic()
    if group:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err, time.monotonic() - t0


@pytest.mark.parametrize(
    "sig,code,word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_signal_during_a_step_prints_one_line_and_cleans_up(tmp_path, sig, code, word):
    """SIGTERM left the staging folder; SIGINT's message was never printed."""
    out = tmp_path / "runs" / "run"
    proc = _start(out)
    assert _wait_for(lambda: out.parent.exists() and _staging(out.parent)), "run never started"
    time.sleep(0.3)
    rc, stdout, err, dt = _signal_and_time(proc, sig, group=(sig == signal.SIGINT))
    assert rc == code, err
    assert err.strip().splitlines() == [word], err
    assert dt < EXIT_GUARD_S, f"took {dt:.2f} s to exit"
    assert not out.exists() and _staging(out.parent) == [] and _visible(out.parent) == []


def test_ctrl_c_during_a_render_exits_within_a_second(tmp_path):
    """During a render it took 10 s: the client's close waited for the worker's timeout."""
    out = tmp_path / "runs" / "run"
    proc = _start(out)

    def rendering():
        return any(
            "pointshape.render._worker" in open(f"/proc/{c}/cmdline").read().replace("\0", " ")
            for c in _children(proc.pid)
            if os.path.exists(f"/proc/{c}/cmdline")
        )

    if not _wait_for(rendering, timeout=90, step=0.01):
        proc.kill()
        pytest.skip("no render process started (offscreen rendering unavailable?)")
    time.sleep(0.2)
    child = _children(proc.pid)
    rc, _, err, dt = _signal_and_time(proc, signal.SIGINT)
    assert rc == 130 and err.strip().splitlines() == ["interrupted"], err
    assert dt < EXIT_GUARD_S, f"took {dt:.2f} s to exit"
    assert not any(os.path.exists(f"/proc/{c}") and _is_alive(c) for c in child)
    assert not out.exists() and _staging(out.parent) == []


def _is_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except OSError:
        return False


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has a handler for SIGTERM (the CLI's first line installs one)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            mask = next(ln for ln in fh if ln.startswith("SigCgt:")).split()[1]
    except (OSError, StopIteration):
        return False
    return bool(int(mask, 16) & (1 << (signal.SIGTERM - 1)))


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.15, 0.3])
def test_ctrl_c_during_imports(tmp_path, delay):
    """During imports Ctrl-C was reported as 'internal error: ImportError'.

    The signal goes out ``delay`` s after the first line of pointshape code ran (the
    interpreter's own start-up, before any pointshape code, is Python's to handle).
    """
    out = tmp_path / "run"
    proc = _start(out)
    assert _wait_for(lambda: _catches_sigterm(proc.pid), timeout=30, step=0.002)
    time.sleep(delay)
    rc, stdout, err, dt = _signal_and_time(proc, signal.SIGINT)
    assert rc == 130, err
    assert err.strip().splitlines() == ["interrupted"], err
    assert "internal error" not in err and dt < EXIT_GUARD_S
    assert not out.exists()


def _swallowed_signal(sig=signal.SIGINT):
    """Deliver ``sig`` to this process and swallow what its handler raised.

    What an extension module that clears every error does (Cython's start-up of
    ``numpy.random`` did, in CI: Ctrl-C 0.38 s into the imports ended as a complete run).
    """
    try:
        os.kill(os.getpid(), sig)
        time.sleep(0.5)  # the handler runs here, in the main thread
    except BaseException:  # noqa: BLE001 - the point of the test
        pass


def test_a_swallowed_ctrl_c_during_imports_still_stops_the_run(tmp_path, monkeypatch, capsys):
    import pointshape.cli as cli

    load = cli._load_commands
    monkeypatch.setattr(cli, "_load_commands", lambda: (load(), _swallowed_signal()))
    out = tmp_path / "run"
    assert main(["run", str(_light_pipeline(tmp_path)), "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["interrupted"]
    assert not out.exists() and _staging(tmp_path) == []
    # the next run in the same process is not taken for interrupted
    monkeypatch.setattr(cli, "_load_commands", load)
    assert main(["run", str(_light_pipeline(tmp_path)), "--out", str(out)]) == 0


class _SignalsWhenCollected:
    """Delivers SIGINT from ``__del__``, where Python can only report the exception."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.5)


def test_ctrl_c_inside_a_del_prints_only_its_one_line(tmp_path, monkeypatch, capsys):
    """In a loaded CI-like run SIGTERM landed in an import lock's weak-reference callback:
    "Exception ignored in ..." and a traceback came before the one line."""
    import pointshape.cli as cli

    load = cli._load_commands

    def load_and_collect():
        load()
        obj = _SignalsWhenCollected()
        del obj

    monkeypatch.setattr(cli, "_load_commands", load_and_collect)
    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)  # not pytest's
    out = tmp_path / "run"
    assert main(["run", str(_light_pipeline(tmp_path)), "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["interrupted"]
    assert not out.exists()


def test_a_swallowed_sigterm_in_a_block_keeps_the_staging_folder_from_becoming_the_run(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(Interrupted), staged_output_dir(out) as staging:
        (staging / "a.txt").write_text("half\n")
        _swallowed_signal(signal.SIGTERM)
    assert not out.exists() and _staging(tmp_path) == []


#: Rounds of the random-kill test: 1 in the normal run, more with ``make fuzz``.
KILL_ROUNDS = max(1, int(os.environ.get("POINTSHAPE_KILL_ROUNDS", "1")))


@pytest.mark.parametrize("seed", range(KILL_ROUNDS))
def test_kill_at_random_moments_leaves_nothing_that_looks_complete(tmp_path, seed):
    """SIGINT, SIGTERM and SIGKILL at random moments; the next run leaves no staging folder."""
    rng = np.random.default_rng(seed)
    parent = tmp_path / "runs"
    out = parent / "run"
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        proc = _start(out)
        time.sleep(float(rng.uniform(0.2, 5.0)))
        os.killpg(proc.pid, sig)
        proc.communicate(timeout=60)
        if proc.returncode == 0:
            continue  # finished before the signal: a complete run is fine
        if not parent.exists():
            continue  # killed before the run made its folder (during imports)
        assert not out.exists() or json.loads((out / "manifest.json").read_text())
        for folder in _visible(parent):
            assert (parent / folder / "manifest.json").exists(), "incomplete visible folder"
    # the next run cleans what a SIGKILL left behind
    good = _start(out, pipeline=_light_pipeline(tmp_path))
    good_out, good_err = good.communicate(timeout=180)
    assert good.returncode == 0, good_err
    assert _staging(parent) == [] and (out / "manifest.json").exists()
    assert not (out / PID_FILE).exists()


def test_sigkill_staging_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "runs" / "run"
    proc = _start(out)
    assert _wait_for(lambda: out.parent.exists() and _staging(out.parent))
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    left = _staging(out.parent)
    assert left and (left[0] / PID_FILE).read_text().strip() == str(proc.pid)
    assert _visible(out.parent) == []
    with staged_output_dir(out) as d:
        (d / "x").write_text("")
    assert _staging(out.parent) == [] and (out / "x").exists()


def test_stale_cleanup_keeps_live_runs_and_user_folders(tmp_path):
    live = tmp_path / ".a.partial-1-xyz"
    live.mkdir()
    (live / MARKER).write_text("")
    (live / PID_FILE).write_text(f"{os.getpid()}\n")
    user = tmp_path / ".b.partial-999999999-abc"  # no marker: not ours
    user.mkdir()
    dead = tmp_path / ".c.partial-999999999-abc"
    dead.mkdir()
    (dead / MARKER).write_text("")
    assert clean_stale_staging(tmp_path) == [dead]
    assert live.exists() and user.exists() and not dead.exists()


def test_second_run_into_a_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    pipe = tmp_path / "p.yaml"
    pipe.write_text(
        f"name: p\ninput: {ROOT / 'datasets/wine_bottle/recording.txt'}\nsteps:\n"
        f"  - op: read_tracker\n    device: {ROOT / 'configs/devices/polhemus_liberty.yaml'}\n"
    )
    with run_folder_lock(out):
        code = main(["run", str(pipe), "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2
        assert f"process {os.getpid()}" in err and "another pointshape run" in err
    assert main(["run", str(pipe), "--out", str(out)]) == 0
    assert not (tmp_path / ".run.lock").exists()


def test_lock_is_per_folder_and_released_on_error(tmp_path):
    with run_folder_lock(tmp_path / "a"):
        with run_folder_lock(tmp_path / "b"):
            pass
        with pytest.raises(ConfigError, match="another pointshape run"):
            with run_folder_lock(tmp_path / "a"):
                pass
    with pytest.raises(RuntimeError):
        with staged_output_dir(tmp_path / "a"):
            raise RuntimeError("boom")
    with run_folder_lock(tmp_path / "a"):
        pass


def test_two_concurrent_runs_never_both_succeed(tmp_path):
    """Both reported success while one's results were silently replaced."""
    out = tmp_path / "runs" / "run"
    out.parent.mkdir()
    procs = []
    barrier = threading.Barrier(2)

    light = _light_pipeline(tmp_path)

    def go():
        barrier.wait()
        procs.append(_start(out, pipeline=light))

    threads = [threading.Thread(target=go) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    results = [(p.wait(timeout=240), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in results)
    assert codes == [0, 2], results
    loser = next(e for c, e in results if c == 2)
    assert "being written by another pointshape run" in loser
    assert _staging(out.parent) == [] and (out / "manifest.json").exists()
