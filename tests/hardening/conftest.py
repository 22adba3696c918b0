"""Helpers of the hardening tests (issue 10)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


def files_outside(root: Path) -> set[str]:
    """Every file and folder under ``root`` (to compare before and after a run)."""
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def cli_env(**extra: str) -> dict[str, str]:
    """Environment of a ``python -m pointshape`` child that imports this worktree."""
    env = dict(os.environ)
    old = env.get("PYTHONPATH")
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + old if old else "")
    env.update(extra)
    return env
