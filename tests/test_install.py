"""Installation: one Open3D build, and the dependencies the package declares."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _fake_site(tmp_path: Path, builds: list[str]) -> Path:
    site = tmp_path / "site"
    (site / "open3d").mkdir(parents=True)
    (site / "open3d" / "__init__.py").write_text("")
    for dist in builds:
        (site / f"{dist}.dist-info").mkdir()
    return site


@pytest.mark.parametrize(
    ("builds", "status"),
    [
        (["open3d-0.20.0"], 0),
        (["open3d_cpu-0.20.0"], 0),
        (["open3d-0.20.0", "open3d_cpu-0.20.0"], 1),
    ],
)
def test_two_open3d_builds_are_reported(tmp_path, builds, status):
    site = _fake_site(tmp_path, builds)
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]);"
        "import warnings; warnings.simplefilter('always');"
        "import pointshape; sys.exit(pointshape.check_open3d_builds())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(site), str(ROOT)], capture_output=True, text=True
    )
    assert out.returncode == status
    if status:
        assert "both Open3D builds are installed" in out.stderr
        assert "RuntimeWarning" in out.stderr  # at import, too
        assert "pip uninstall -y open3d open3d-cpu" in out.stderr
    else:
        assert "both Open3D" not in out.stderr


def test_plain_install_gets_open3d_and_no_unused_runtime_dependency():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = [r.split(">")[0].split("<")[0].split("=")[0].strip() for r in project["dependencies"]]
    assert "open3d" in names  # `pip install pointshape` works on its first run
    assert "open3d-cpu" not in names
    assert "scikit-learn" not in names  # the package never imports it: tests do (dev)
    dev = " ".join(project["optional-dependencies"]["dev"])
    assert "scikit-learn" in dev
    assert not any("open3d" in " ".join(v) for v in project["optional-dependencies"].values())
    imports = subprocess.run(
        ["grep", "-rlE", r"^\s*(import sklearn|from sklearn)", str(ROOT / "pointshape")],
        capture_output=True,
        text=True,
    )
    assert imports.stdout == ""
