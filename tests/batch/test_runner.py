"""``pointshape batch``: contained failures, run folders as ``pointshape run`` writes them,
resume after a kill, a dying worker, an external Dask scheduler."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import textwrap
import time
from pathlib import Path

import pytest

from pointshape.batch import is_complete, run_batch, run_folder_name
from pointshape.batch.runner import SessionTask, run_session
from pointshape.errors import ConfigError
from pointshape.pipeline import load_pipeline
from pointshape.pipeline.runner import pipeline_config


def _rows(summary: dict) -> dict[str, dict]:
    return {r["run"]: r for r in summary["sessions"]}


def _without_seconds(summary: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in summary["sessions"]]


class TestMixedBatch:
    """Two good sessions and three broken ones, on 2 local workers."""

    def test_exit_status_2_and_each_error_listed(self, mixed_batch):
        proc = mixed_batch["proc"]
        assert proc.returncode == 2, proc.stderr
        for path in mixed_batch["bad"].values():
            assert f"error: {run_folder_name(path)}: " in proc.stdout

    def test_each_broken_input_has_its_one_line_error(self, mixed_batch):
        rows = _rows(mixed_batch["summary"])
        bad = {k: rows[run_folder_name(p)] for k, p in mixed_batch["bad"].items()}
        assert all(r["status"] == "error" and "\n" not in r["error"] for r in bad.values())
        assert str(mixed_batch["bad"]["empty"]) in bad["empty"]["error"]
        assert str(mixed_batch["bad"]["junk"]) in bad["junk"]["error"]
        assert "right.png" in bad["nostereo"]["error"]

    def test_good_sessions_complete_with_their_results(self, mixed_batch):
        rows = _rows(mixed_batch["summary"])
        config = pipeline_config(load_pipeline(mixed_batch["pipeline"]))
        for rec in mixed_batch["good"]:
            row = rows[run_folder_name(rec)]
            assert row["status"] == "ok" and row["points"] == 1800
            assert row["primitives"] and row["seconds"] > 0
            assert is_complete(mixed_batch["out"] / row["run"], config, rec, None)
        ball = rows[run_folder_name(mixed_batch["good"][1])]
        assert ball["object"] == "ball" and ball["truth_matches"][0]["type"] == "sphere"

    def test_nothing_half_written(self, mixed_batch):
        out = mixed_batch["out"]
        names = sorted(p.name for p in out.iterdir())
        assert not [n for n in names if n.startswith(".")]
        good = {run_folder_name(p) for p in mixed_batch["good"]}
        assert set(names) == good | {"summary.json", "summary.csv", "report.html"}

    def test_summary_csv_one_row_per_session(self, mixed_batch):
        lines = (mixed_batch["out"] / "summary.csv").read_text().splitlines()
        assert lines[0].startswith("run,input,status,error,seconds,points,outliers")
        assert len(lines) == 1 + 5

    def test_plain_progress_lines_when_not_a_terminal(self, mixed_batch):
        err = mixed_batch["proc"].stderr
        assert "batch: 5 sessions, 0 complete (skipped), 5 to run" in err
        assert re.search(r"^\[5/5\] ", err, re.M)

    def test_run_folder_is_what_pointshape_run_writes(self, bt, mixed_batch, tmp_path):
        """Each good run folder, moved aside, is rewritten by its manifest's own command."""
        for rec in mixed_batch["good"]:
            folder = mixed_batch["out"] / run_folder_name(rec)
            batch_copy = tmp_path / folder.name
            shutil.copytree(folder, batch_copy)
            manifest = json.loads((folder / "manifest.json").read_text())
            cmd = manifest["command"]
            assert cmd[1:3] == ["run", str(mixed_batch["pipeline"])]
            proc = bt.run_cli(*cmd[1:])
            assert proc.returncode == 0, proc.stderr
            _assert_same_run_folder(batch_copy, folder)

    def test_external_scheduler_gives_the_same_summary(self, bt, mixed_batch, tmp_path):
        out = tmp_path / "out_external"
        with bt.dask_cluster(n_workers=2) as address:
            proc = bt.run_cli(
                "batch",
                mixed_batch["pipeline"],
                mixed_batch["pattern"],
                "--out",
                out,
                "--scheduler",
                address,
            )
        assert proc.returncode == 2, proc.stderr
        external = json.loads((out / "summary.json").read_text())
        assert external["batch"]["n_workers"] == 2
        assert _without_seconds(external) == _without_seconds(mixed_batch["summary"])


def _without_timings(obj):
    """A JSON body without its timings (``seconds``, ``*_seconds``, ``started_utc``)."""
    if isinstance(obj, dict):
        return {
            k: _without_timings(v)
            for k, v in obj.items()
            if not (k == "started_utc" or k == "seconds" or k.endswith("_seconds"))
        }
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


def _assert_same_run_folder(a: Path, b: Path) -> None:
    files_a = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    files_b = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert files_a == files_b
    for rel in files_a:
        da, db = (a / rel).read_bytes(), (b / rel).read_bytes()
        if rel.suffix == ".json":
            assert _without_timings(json.loads(da)) == _without_timings(json.loads(db)), rel
        elif rel.name == "report.html":
            strip = re.compile(rb'<span class="timing">.*?</span>')
            assert strip.sub(b"", da) == strip.sub(b"", db)
        else:
            assert da == db, f"{rel} differs"


# ------------------------------------------------------------------ resume and crashes


@pytest.fixture(scope="module")
def six_sessions(bt, tmp_path_factory):
    root = tmp_path_factory.mktemp("six")
    objs = ["can", "ball", "mug", "tilted_can", "board", "ball_on_post"]
    recs = [bt.copy_object(o, root / "sessions" / f"t{i}_{o}") for i, o in enumerate(objs)]
    return {"root": root, "pipeline": bt.tactile_pipeline(root), "recordings": recs}


def _complete_runs(out: Path) -> dict[str, bytes]:
    return {
        p.parent.name: p.read_bytes()
        for p in out.glob("*/manifest.json")
        if not p.parent.name.startswith(".")
    }


def test_killed_batch_resumes_with_only_what_is_missing(bt, six_sessions):
    out = six_sessions["root"] / "out_killed"
    cmd = bt.pointshape_cmd(
        "batch",
        six_sessions["pipeline"],
        *six_sessions["recordings"],
        "--out",
        out,
        "--workers",
        "1",
    )
    proc = subprocess.Popen(
        cmd,
        env=bt.cli_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 180
    while len(_complete_runs(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the batch and its workers, mid-run
    proc.wait()
    before = _complete_runs(out)
    assert 2 <= len(before) < 6, "the batch was not killed midway"
    assert not (out / "summary.json").exists()

    res = subprocess.run(
        [*cmd, "--resume"], env=bt.cli_env(), capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr
    rows = _rows(json.loads((out / "summary.json").read_text()))
    skipped = {n for n, r in rows.items() if r["status"] == "skipped"}
    ran = {n for n, r in rows.items() if r["status"] == "ok"}
    assert skipped == set(before) and len(ran) == 6 - len(before)
    after = _complete_runs(out)
    assert all(after[n] == before[n] for n in before)  # not run again
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert all(rows[n]["points"] == 1800 for n in skipped)  # results read back


def test_resume_reruns_a_changed_input_or_config(six_sessions, tmp_path):
    recs = six_sessions["recordings"][:2]
    inputs = [shutil.copytree(r.parent, tmp_path / r.parent.name) / "recording.txt" for r in recs]
    out = tmp_path / "out"
    first = run_batch(six_sessions["pipeline"], [str(p) for p in inputs], out, workers=1)
    assert first.counts() == {"ok": 2}
    with open(inputs[0], "a") as fh:  # a changed recording: another checksum
        fh.write(inputs[0].read_text().splitlines()[-1] + "\n")
    second = run_batch(
        six_sessions["pipeline"], [str(p) for p in inputs], out, workers=1, resume=True
    )
    assert [r["status"] for r in second.rows] == ["ok", "skipped"]
    third = run_batch(
        six_sessions["pipeline"],
        [str(p) for p in inputs],
        out,
        workers=1,
        resume=True,
        overrides=["filter_outliers.std_ratio=2.5"],
    )
    assert [r["status"] for r in third.rows] == ["ok", "ok"]
    nothing = run_batch(
        six_sessions["pipeline"],
        [str(p) for p in inputs],
        out,
        resume=True,
        overrides=["filter_outliers.std_ratio=2.5"],
    )
    assert nothing.counts() == {"skipped": 2} and nothing.exit_status == 0


def test_dying_worker_takes_no_other_session(bt, six_sessions, tmp_path, monkeypatch):
    module = tmp_path / "crashing_sessions.py"
    module.write_text(
        textwrap.dedent(
            """
            import os
            from pointshape.batch.runner import run_session

            def run(task):
                if "t1_ball" in task.input:
                    os._exit(13)  # the worker process dies, as on a segfault or the OOM killer
                return run_session(task)
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), bt.cli_env()["PYTHONPATH"]]))
    import crashing_sessions

    recs = six_sessions["recordings"][:3]
    out = tmp_path / "out"
    res = run_batch(
        six_sessions["pipeline"],
        [str(r) for r in recs],
        out,
        workers=2,
        session_fn=crashing_sessions.run,
    )
    statuses = [r["status"] for r in res.rows]
    assert statuses == ["ok", "crashed", "ok"]
    assert "died" in res.rows[1]["error"] and res.exit_status == 1
    assert not (out / run_folder_name(recs[1])).exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


class TestRunSession:
    def test_bad_yaml_override_is_an_error_outcome(self, six_sessions, tmp_path):
        task = SessionTask(
            name="x",
            pipeline_yaml=six_sessions["pipeline"].read_text(),
            pipeline_path=str(six_sessions["pipeline"]),
            overrides=("filter_outliers.std_ratio=-1",),
            input=str(six_sessions["recordings"][0]),
            out_dir=str(tmp_path / "x"),
            units=None,
            argv=("pointshape",),
        )
        outcome = run_session(task)
        assert outcome["status"] == "error" and "std_ratio" in outcome["error"]
        assert not (tmp_path / "x").exists()

    def test_bad_pipeline_fails_before_anything_runs(self, six_sessions, tmp_path):
        with pytest.raises(ConfigError, match="no_such_step"):
            run_batch(
                six_sessions["pipeline"],
                [str(six_sessions["recordings"][0])],
                tmp_path / "out",
                overrides=["no_such_step.x=1"],
            )
        assert not (tmp_path / "out").exists()

    def test_workers_must_be_positive(self, six_sessions, tmp_path):
        with pytest.raises(ConfigError, match="--workers"):
            run_batch(
                six_sessions["pipeline"],
                [str(six_sessions["recordings"][0])],
                tmp_path / "out",
                workers=0,
            )


def test_batch_cli_bad_scheduler_is_exit_2(bt, six_sessions, tmp_path):
    proc = bt.run_cli(
        "batch",
        six_sessions["pipeline"],
        six_sessions["recordings"][0],
        "--out",
        tmp_path / "o",
        "--scheduler",
        f"tcp://127.0.0.1:{bt.free_port()}",
    )
    assert proc.returncode == 2 and "cannot connect" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_ctrl_c_leaves_nothing_half_written(bt, six_sessions, tmp_path):
    """SIGINT to the whole process group, as a terminal sends it: exit 130, no traceback."""
    out = tmp_path / "out"
    cmd = bt.pointshape_cmd(
        "batch", six_sessions["pipeline"], *six_sessions["recordings"], "--out", out,
        "--workers", "1",
    )  # fmt: skip
    proc = subprocess.Popen(
        cmd, env=bt.cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 180
    while not _complete_runs(out) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert 1 <= len(_complete_runs(out)) < 6
