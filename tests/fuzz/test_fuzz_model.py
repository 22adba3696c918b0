"""Fuzz the classifier model loader through ``pointshape classify --model``."""

from __future__ import annotations

import io
import json

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from pointshape.primitives.classifier import default_model_path

from .conftest import FUZZ, apply_ops, fresh, mutation_ops, run_cli

_MODEL = default_model_path("paper").read_bytes()
with np.load(io.BytesIO(_MODEL), allow_pickle=False) as _z:
    _ARRAYS = {k: _z[k] for k in _z.files}


def _points(work):
    p = work / "in" / "pts.xyz"
    np.savetxt(p, np.random.default_rng(0).normal(size=(300, 3)) * [0.1, 0.1, 0.01])
    return p


def _run(tmp_path, model: bytes):
    work, inp, out = fresh(tmp_path)
    m = inp / "model.npz"
    m.write_bytes(model)
    argv = ["classify", str(_points(work)), "--model", str(m), "--features", "paper", "--json"]
    r = run_cli(argv, work, out, one_line=False)
    lines = r.stdout.strip().splitlines()
    if r.code == 0:
        row = json.loads(lines[-1])
        post = list(row["posterior"].values())
        assert all(np.isfinite(post)) and abs(sum(post) - 1) < 1e-5, row  # 6 decimals each
    return r


_CHANGES = st.sampled_from(
    ["nan", "negative", "zero", "scale", "reverse", "shape", "dtype", "delete", "string", "huge"]
)


def _change(a: np.ndarray, how: str, rng) -> np.ndarray | None:
    if how == "delete":
        return None
    if how == "string":
        return np.array("x" * int(rng.integers(1, 50)))
    if how == "shape":
        return rng.normal(size=tuple(int(v) for v in rng.integers(1, 5, size=rng.integers(0, 4))))
    if how == "dtype":
        return (
            a.astype(rng.choice(["<i1", "<u8", "<f4", "<c8", "?"])) if a.dtype.kind in "iuf" else a
        )
    if how == "huge":
        return np.array(10**18) if a.ndim == 0 else a
    if a.dtype.kind not in "iuf":
        return a
    b = a.astype(np.float64)
    if how == "nan":
        b.flat[int(rng.integers(b.size))] = np.nan
    elif how == "negative":
        b = -b
    elif how == "zero":
        b = b * 0
    elif how == "scale":
        b = b * float(rng.uniform(0.1, 10))
    elif how == "reverse":
        b = b[::-1].copy() if b.ndim else b
    return b.astype(a.dtype) if a.dtype.kind in "iu" and np.isfinite(b).all() else b


@FUZZ
@given(key=st.sampled_from(sorted(_ARRAYS)), how=_CHANGES, seed=st.integers(0, 2**16))
def test_model_arrays(tmp_path, key, how, seed):
    arrays = dict(_ARRAYS)
    new = _change(arrays[key], how, np.random.default_rng(seed))
    if new is None:
        del arrays[key]
    else:
        arrays[key] = new
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    _run(tmp_path, buf.getvalue())


@FUZZ
@given(ops=mutation_ops(), keep_zip_header=st.booleans())
def test_model_bytes(tmp_path, ops, keep_zip_header):
    buf = io.BytesIO()
    np.savez(buf, **_ARRAYS)  # stored, not compressed: mutations reach the arrays
    _run(tmp_path, apply_ops(buf.getvalue(), ops, 64 if keep_zip_header else 0))


def test_unmutated_model_runs(tmp_path):
    assert _run(tmp_path, _MODEL).code == 0
