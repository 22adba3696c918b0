"""Fuzz the tracker readers through the CLI: Liberty ASCII, Liberty binary, CSV."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from pointshape.io.liberty import write_liberty_binary
from pointshape.io.tracker import read_tracker
from pointshape.io.tracker_csv import write_tracker_csv

from .conftest import (
    DATASETS,
    FUZZ,
    TRACKER_STEPS,
    apply_ops,
    apply_token_edits,
    check_run_folder,
    fresh,
    mutation_ops,
    pipeline,
    run_cli,
    token_edits,
)

_ASCII = b"\n".join((DATASETS / "wine_bottle/recording.txt").read_bytes().split(b"\n")[:400])
_REC = None


def _recording():
    global _REC
    if _REC is None:
        path = DATASETS / "wine_bottle/recording.txt"
        _REC = read_tracker(path, units="cm", sample_rate_hz=15)
    return _REC


def _seed(kind: str, tmp) -> bytes:
    if kind == "txt":
        return _ASCII
    path = tmp / f"seed.{kind}"
    if kind == "bin":
        write_liberty_binary(path, _recording(), units="cm", output_list=(2, 4, 1))
    else:
        write_tracker_csv(path, _recording(), units="cm")
    return path.read_bytes()


def _run(tmp_path, kind: str, data: bytes):
    work, inp, out = fresh(tmp_path)
    rec = inp / f"recording.{kind}"
    rec.write_bytes(data)
    pipe = pipeline(work, "trk", TRACKER_STEPS, rec)
    r = run_cli(["run", str(pipe), "--out", str(out)], work, out)
    result = check_run_folder(r)
    if result is not None:
        pts = np.loadtxt(out / "points.xyz", ndmin=2)
        assert pts.shape[1] == 3 and np.isfinite(pts).all()
        assert np.abs(pts).max() < 1e6
    return r


@FUZZ
@given(kind=st.sampled_from(["txt", "bin", "csv"]), ops=mutation_ops())
def test_tracker_bytes(tmp_path, kind, ops):
    seed = _seed(kind, tmp_path)
    _run(tmp_path, kind, apply_ops(seed, ops))


@FUZZ
@given(kind=st.sampled_from(["txt", "csv"]), edits=token_edits())
def test_tracker_tokens(tmp_path, kind, edits):
    seed = _seed(kind, tmp_path)
    _run(tmp_path, kind, apply_token_edits(seed, edits))


def test_unmutated_seeds_run(tmp_path):
    for kind in ("txt", "bin", "csv"):
        assert _run(tmp_path, kind, _seed(kind, tmp_path)).code == 0
