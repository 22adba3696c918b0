"""The scorer does not share the code it scores: pointshape.evaluation never imports
pointshape.fusion (DESIGN.md: scores against truth come from code that does not share the
code under test)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "pointshape" / "evaluation"


def test_no_module_of_the_package_imports_fusion():
    for path in PACKAGE.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith("pointshape.fusion"), path
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("pointshape.fusion") for a in node.names), path


def test_importing_and_scoring_loads_no_fusion_module():
    code = (
        "import sys; from pointshape.evaluation import load_truth, score_points;"
        "t = load_truth('datasets/objects/ball/truth.json'); score_points(t.samples, t);"
        "print([m for m in sys.modules if m.startswith('pointshape.fusion')])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=PACKAGE.parents[1],
    )
    assert out.stdout.strip() == "[]"
