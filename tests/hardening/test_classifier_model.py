"""Issue 10, defect 5: a classifier model with bad values or oversized arrays is refused."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from pointshape.cli import main
from pointshape.errors import DataFormatError
from pointshape.primitives.classifier import ShapeClassifier, default_model_path

SHIPPED = default_model_path("paper")


def _arrays() -> dict[str, np.ndarray]:
    with np.load(SHIPPED, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _write(path, arrays) -> str:
    np.savez(path, **arrays)
    return str(path)


def _like(arrays, fn):
    out = dict(arrays)
    out["block0_likelihood"] = fn(arrays["block0_likelihood"].copy())
    return out


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda a: _like(a, lambda x: x * 0), "normalised|sum"),
        (lambda a: _like(a, lambda x: -x), "negative"),
        (lambda a: _like(a, lambda x: np.full_like(x, np.nan)), "finite"),
        (lambda a: _like(a, lambda x: x * 3.0), "normalised|sum"),
        (lambda a: {**a, "block0_edges0": a["block0_edges0"][::-1].copy()}, "increasing"),
        (lambda a: {**a, "block0_edges1": np.full_like(a["block0_edges1"], np.inf)}, "finite"),
        (lambda a: {**a, "block0_counts": -a["block0_counts"]}, "negative"),
    ],
    ids=["zero", "negative", "nan", "scaled", "reversed-edges", "inf-edges", "negative-counts"],
)
def test_bad_values_are_refused(tmp_path, mutate, match):
    path = _write(tmp_path / "bad.npz", mutate(_arrays()))
    with pytest.raises(DataFormatError, match=rf"bad.npz: .*({match})"):
        ShapeClassifier.load(path)


def test_shipped_models_load():
    for kind in ("paper", "extended"):
        clf = ShapeClassifier.load(default_model_path(kind))
        assert clf.predict(np.random.default_rng(0).normal(size=(200, 3))) in clf.classes_


def test_nan_model_through_the_cli_is_exit_2(tmp_path, capsys):
    """A NaN model printed 'sphere nan, ...' with exit 0, and --json an internal error."""
    path = _write(tmp_path / "nan.npz", _like(_arrays(), lambda x: np.full_like(x, np.nan)))
    pts = tmp_path / "pts.xyz"
    np.savetxt(pts, np.random.default_rng(0).normal(size=(300, 3)))
    code = main(["classify", str(pts), "--model", path, "--features", "paper", "--json"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "nan.npz" in err


def _npy_header_only(shape, dtype="<f8") -> bytes:
    """An .npy member whose header declares ``shape`` but holds no data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": shape}
    )
    return buf.getvalue()


def test_oversized_array_is_refused_from_its_header(tmp_path):
    """A small .npz may declare a 4 GB array: refuse it without reading (or allocating) it."""
    path = tmp_path / "big.npz"
    _write(path, _arrays())
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("huge.npy", _npy_header_only((1 << 29,)))  # 4 GiB of float64, unused
    ShapeClassifier.load(path)  # an array the model does not need is never read
    arrays = _arrays()
    del arrays["block0_counts"]
    _write(path, arrays)
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("block0_counts.npy", _npy_header_only((3, 1 << 14, 1 << 14)))
    with pytest.raises(
        DataFormatError, match=r"big.npz: block0_counts: .*expected \(3, 100, 100\)"
    ):
        ShapeClassifier.load(path)
    arrays = _arrays()
    del arrays["block0_edges0"]
    _write(path, arrays)
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("block0_edges0.npy", _npy_header_only((1 << 29,)))
    with pytest.raises(DataFormatError, match=r"big.npz: .*block0_edges0.*limit of 67,108,864"):
        ShapeClassifier.load(path)


def test_protocol_and_scalars_still_checked(tmp_path):
    arrays = _arrays()
    arrays["protocol"] = np.array(json.dumps({"size": [1]}))
    with pytest.raises(DataFormatError, match="protocol"):
        ShapeClassifier.load(_write(tmp_path / "p.npz", arrays))


def test_complex_arrays_are_refused(tmp_path):
    """Found by the fuzzer: complex block features were cast to int with a ComplexWarning."""
    arrays = _arrays()
    arrays["block0_features"] = arrays["block0_features"].astype(np.complex64)
    with pytest.raises(DataFormatError, match="block0_features: array of dtype complex64"):
        ShapeClassifier.load(_write(tmp_path / "c.npz", arrays))
