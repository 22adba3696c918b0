"""Issue 10, defects 3 and 4: YAML attacks are input errors, fast, with the file named."""

from __future__ import annotations

import time

import pytest

from pointshape.cli import main
from pointshape.errors import ConfigError
from pointshape.io.yamlio import load_yaml


def _bomb(levels: int) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, levels):
        refs = ",".join([f"*a{i - 1}"] * 9)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


def test_alias_bomb_is_refused_quickly(tmp_path):
    """Nine levels (479 bytes) took gigabytes and never ended: the walk expanded every alias."""
    p = tmp_path / "bomb.yaml"
    p.write_text(_bomb(9))
    assert p.stat().st_size < 600
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=r"bomb.yaml:\d+: .*alias"):
        load_yaml(p)
    assert time.perf_counter() - t0 < 30.0  # a hang guard: the unfixed walk never ended


def test_few_aliases_still_load(tmp_path):
    p = tmp_path / "ok.yaml"
    p.write_text("base: &b {x: 1, y: [1, 2]}\nother: *b\nthird: *b\n")
    data, lines = load_yaml(p)
    assert data["third"] == {"x": 1, "y": [1, 2]} and lines[("other",)] == 2


def test_alias_bomb_through_the_cli_is_exit_2(tmp_path, capsys):
    p = tmp_path / "bomb.yaml"
    p.write_text("name: x\nsteps: []\n" + _bomb(9))
    t0 = time.perf_counter()
    assert main(["run", str(p), "--out", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - t0 < 30.0  # a hang guard, as above
    assert "alias" in capsys.readouterr().err


@pytest.mark.parametrize("opener,closer", [("[", "]"), ("{a: ", "}"), ("- ", "")])
def test_deep_nesting_is_a_config_error(tmp_path, opener, closer):
    """1,000 levels raised RecursionError (exit 1)."""
    p = tmp_path / "deep.yaml"
    if opener == "- ":
        text = "".join("  " * i + "-\n" for i in range(1000)) + "  " * 1000 + "x\n"
    else:
        text = opener * 1000 + "1" + closer * 1000 + "\n"
    p.write_text(text)
    with pytest.raises(ConfigError, match=r"deep.yaml:\d+: .*nest"):
        load_yaml(p)


@pytest.mark.parametrize(
    "payload",
    [b"name: a\x00b\n", b"name: a\x07b\n", "name: x\nsteps: []\n".encode("utf-16-le")],
    ids=["nul", "bell", "utf16-no-bom"],
)
def test_unreadable_characters_are_config_errors(tmp_path, payload):
    """ReaderError escaped because the loader was built outside the try (exit 1)."""
    p = tmp_path / "bad.yaml"
    p.write_bytes(payload)
    with pytest.raises(ConfigError, match=r"bad.yaml(:\d+)?: .*(character|UTF-8)"):
        load_yaml(p)


def test_control_character_through_the_cli_is_exit_2(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_bytes(b"name: x\nsteps:\n  - op: read_tracker\x00\n")
    assert main(["run", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "bad.yaml" in err and "internal" not in err


def test_device_config_with_nul_is_a_config_error(tmp_path):
    from pointshape.io.tracker import load_device_config

    p = tmp_path / "dev.yaml"
    p.write_bytes(b"units: cm\x00\n")
    with pytest.raises(ConfigError, match="dev.yaml"):
        load_device_config(p)
