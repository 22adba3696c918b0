"""Structured errors: fields, the one line made from them, context added without rewriting."""

from __future__ import annotations

import pickle

import pytest

from pointshape.errors import (
    ConfigError,
    DataFormatError,
    InputError,
    PointshapeError,
    RenderError,
    format_error,
)


def test_old_constructor_calls_format_as_before():
    assert str(InputError("too few points")) == "too few points"
    assert str(DataFormatError("bad row", path="a.csv", line=3)) == "a.csv:3: bad row"
    assert (
        str(DataFormatError("bad record", path="a.bin", offset=64)) == "a.bin (byte 64): bad record"
    )
    assert str(DataFormatError("no header", line=1)) == "line 1: no header"
    assert str(ConfigError("one")) == "one"
    assert str(ConfigError(["one", "two"])).splitlines() == ["one", "two"]
    assert ConfigError(["one", "two"]).problems == ["one", "two"]
    for cls in (ConfigError, DataFormatError, InputError, RenderError):
        assert issubclass(cls, PointshapeError)


def test_fields_make_the_line():
    exc = InputError("wrong shape", key="points", expected="(n, 3)", actual="(4, 2)")
    assert exc.format() == "points: wrong shape (expected (n, 3), got (4, 2))"
    assert exc.fields() == {
        "message": "wrong shape",
        "key": "points",
        "expected": "(n, 3)",
        "actual": "(4, 2)",
    }
    exc = DataFormatError("not a number", path="p.csv", line=7, key="camera_z")
    assert exc.format() == "p.csv:7: camera_z: not a number"
    assert exc.format(path=False) == "line 7: camera_z: not a number"
    assert format_error(exc) == str(exc) and format_error(KeyError("k")) == "'k'"


def test_add_context_fills_what_is_missing_only():
    exc = InputError("no marker found")
    assert exc.add_context(path="pos.csv", line=4) is exc
    assert str(exc) == "pos.csv:4: no marker found" and exc.path == "pos.csv"
    exc.add_context(path="other.csv", line=9, key="left")
    assert (exc.path, exc.line, exc.key) == ("pos.csv", 4, "left")
    with pytest.raises(InputError, match=r"^pos\.csv:4: left: no marker found$"):
        raise exc


def test_from_error_changes_the_kind_not_the_facts():
    exc = DataFormatError.from_error(InputError("collinear", key="tracker"), path="p.csv")
    assert isinstance(exc, DataFormatError)
    assert (exc.message, exc.key, exc.path) == ("collinear", "tracker", "p.csv")
    cfg = ConfigError.from_error(InputError("T is zero"), path="rig.yaml")
    assert str(cfg) == "rig.yaml: T is zero" and cfg.problems == ["T is zero"]


@pytest.mark.parametrize(
    "exc",
    [
        DataFormatError("bad", path="f.txt", line=2, key="x", expected=1, actual=2),
        ConfigError(["a", "b"]),
        ConfigError("c", path="p.yaml", line=3),
        InputError("plain"),
    ],
)
def test_errors_keep_their_fields_across_pickling(exc):
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and str(back) == str(exc) and back.fields() == exc.fields()
