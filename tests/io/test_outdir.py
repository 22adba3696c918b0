import json

import pytest

from pointshape.errors import ConfigError
from pointshape.io.outdir import MARKER, atomic_write_json, staged_output_dir


def test_atomic_json(tmp_path):
    p = atomic_write_json(tmp_path / "a" / "r.json", {"x": 1})
    assert json.loads(p.read_text()) == {"x": 1}
    assert [f.name for f in p.parent.iterdir()] == ["r.json"]


def test_staged_dir_appears_only_on_success(tmp_path):
    final = tmp_path / "run"
    with pytest.raises(RuntimeError):
        with staged_output_dir(final) as d:
            (d / "result.json").write_text("{}")
            raise RuntimeError("interrupted")
    assert not final.exists()
    assert list(tmp_path.iterdir()) == [], "partial folder left behind"
    with staged_output_dir(final) as d:
        (d / "result.json").write_text("{}")
    assert (final / "result.json").exists() and (final / MARKER).exists()


def test_replaces_own_output_but_refuses_user_folder(tmp_path):
    final = tmp_path / "run"
    with staged_output_dir(final) as d:
        (d / "old.txt").write_text("old")
    with staged_output_dir(final) as d:
        (d / "new.txt").write_text("new")
    assert (final / "new.txt").exists() and not (final / "old.txt").exists()
    user = tmp_path / "mine"
    user.mkdir()
    (user / "thesis.tex").write_text("precious")
    with pytest.raises(ConfigError, match="not made by pointshape"):
        with staged_output_dir(user):
            pass
    assert (user / "thesis.tex").read_text() == "precious"


def test_refuses_input_folder(tmp_path):
    inp = tmp_path / "data" / "rec.txt"
    inp.parent.mkdir()
    inp.write_text("x")
    with pytest.raises(ConfigError, match="folder of input"):
        with staged_output_dir(tmp_path / "data" / "out", [inp]):
            pass


def test_outputs_follow_umask(tmp_path):
    import os
    import stat

    old = os.umask(0o022)
    try:
        p = atomic_write_json(tmp_path / "r.json", {})
        with staged_output_dir(tmp_path / "run") as d:
            (d / "x").write_text("")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "run").stat().st_mode) == 0o755
