"""The layering of the house (DESIGN.md, "Package layout"): imports only point down.

Two checks. A static one reads every ``import`` in the package (module level and inside
functions) and checks each against the rows. A dynamic one imports each package, all its
modules, alone in a fresh interpreter and lists the pointshape packages that came with it.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pointshape"

#: DESIGN.md's rows: a module imports from its own row or the rows below, never above.
#: Row 0 is the ground (single modules at the package root).
ROWS: dict[str, int] = {
    "errors": 0,
    "units": 0,
    "camera": 0,
    "frames": 0,
    "cloud": 0,
    "rig": 0,
    "limits": 0,
    "io": 1,
    "filtering": 2,
    "calibration": 2,
    "sources": 2,
    "segmentation": 2,
    "primitives": 2,
    "fusion": 2,
    "render": 3,
    "sim": 3,
    "evaluation": 3,  # scores against the simulator's truth; never imports fusion
    "pipeline": 4,
    "batch": 4,
    "cli": 5,
    "__main__": 5,
}
GROUND = {name for name, row in ROWS.items() if row == 0}


def _unit(module: str) -> str:
    """The room of a dotted module name: ``pointshape.io.tracker`` -> ``io``."""
    return module.split(".")[1]


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(path: Path) -> set[str]:
    """Every pointshape module a file imports, at module level or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith("pointshape."):
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("pointshape.")}
    return found


def _edges() -> dict[str, set[str]]:
    """Room -> rooms it imports from (its own left out)."""
    edges: dict[str, set[str]] = {}
    for module, path in _modules().items():
        if module == "pointshape":
            continue  # the lazy re-export table of the top-level package
        src = _unit(module)
        for target in _imports(path):
            dst = _unit(target)
            if dst != src:
                edges.setdefault(src, set()).add(dst)
    return edges


def test_every_room_has_a_row():
    rooms = {_unit(m) for m in _modules() if m != "pointshape"} - {"data"}
    assert rooms <= set(ROWS), f"rooms without a row in DESIGN.md: {sorted(rooms - set(ROWS))}"


def test_imports_only_point_down():
    upward = sorted(
        f"{src} (row {ROWS[src]}) imports {dst} (row {ROWS[dst]})"
        for src, dsts in _edges().items()
        for dst in dsts
        if ROWS[dst] > ROWS[src]
    )
    assert upward == []


def test_ground_imports_only_ground():
    edges = _edges()
    assert {g: sorted(edges.get(g, set()) - GROUND) for g in GROUND} == {g: [] for g in GROUND}


def test_no_import_cycle_between_rooms():
    edges = _edges()
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        for nxt in sorted(edges.get(node, ())):
            if nxt in stack:
                cycles.append(" -> ".join([*stack[stack.index(nxt) :], nxt]))
            elif len(stack) < len(ROWS):
                visit(nxt, [*stack, nxt])

    for start in sorted(edges):
        visit(start, [start])
    assert cycles == []


_PROBE = """
import importlib, json, pkgutil, sys
name = sys.argv[1]
mod = importlib.import_module(name)
if hasattr(mod, "__path__"):
    for info in pkgutil.walk_packages(mod.__path__, name + "."):
        importlib.import_module(info.name)
print(json.dumps(sorted({m.split(".")[1] for m in sys.modules
                         if m.startswith("pointshape.") and m != name})))
"""


def _pulled_in(module: str) -> set[str]:
    """The pointshape rooms a fresh interpreter holds after importing ``module`` whole."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, module],
        capture_output=True,
        text=True,
        check=True,
        cwd=PACKAGE.parent,
    )
    return set(json.loads(out.stdout.strip().splitlines()[-1])) - {_unit(module)}


@pytest.mark.parametrize("room", sorted(set(ROWS) - {"__main__"}))
def test_importing_a_room_alone_pulls_in_only_lower_rows(room):
    if not (PACKAGE / room).is_dir() and not (PACKAGE / f"{room}.py").is_file():
        pytest.skip(f"pointshape.{room} does not exist yet")
    pulled = _pulled_in(f"pointshape.{room}")
    above = sorted(r for r in pulled if ROWS.get(r, 99) > ROWS[room])
    assert above == [], f"pointshape.{room} pulls in {above}"
    if room in GROUND:
        assert pulled <= GROUND


@pytest.mark.parametrize("room", ["io", "calibration", "sim"])
def test_device_and_simulator_rooms_do_not_load_the_pipeline(room):
    """Loading a device YAML or a simulated object must not import the pipeline runner."""
    assert not _pulled_in(f"pointshape.{room}") & {"pipeline", "cli", "batch"}
