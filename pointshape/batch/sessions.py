"""Sessions of a batch: one per input file or folder, each with a stable run-folder name."""

from __future__ import annotations

import glob
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

from pointshape.errors import ConfigError

_GLOB_CHARS = re.compile(r"[*?\[]")
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class Session:
    """One input of a batch.

    Attributes
    ----------
    input : Path
        The input file or folder, resolved (it may not exist: that session fails alone).
    name : str
        Its run folder's name under the batch folder: readable (the input's folder and
        file name) and unique (a short hash of the resolved path), the same in every batch.
    """

    input: Path
    name: str


def run_folder_name(path: str | Path) -> str:
    """``can_recording.txt-1a2b3c4d``: the input's folder and name, and a hash of its path.

    The name depends on the input's resolved path only, so the same input has the same
    run folder whatever else is in the batch (what ``--resume`` relies on).
    """
    path = Path(path).resolve()
    parts = [p for p in (path.parent.name, path.name) if p]
    readable = _UNSAFE.sub("_", "_".join(parts)).strip("._") or "input"
    digest = hashlib.sha256(str(path).encode("utf-8")).hexdigest()[:8]
    return f"{readable[:80]}-{digest}"


def discover_sessions(inputs: list[str] | tuple[str, ...]) -> list[Session]:
    """Sessions from files, folders and glob patterns (``data/*/recording.txt``, ``**``).

    A pattern must match something; a plain path that does not exist is kept (its
    session reports the missing file while the others run). The same input named twice
    is one session. Order: as given, each pattern's matches sorted.

    Raises
    ------
    ConfigError
        No inputs, or a glob pattern that matches nothing.
    """
    if not inputs:
        raise ConfigError("batch: expected at least one INPUT (file, folder or glob pattern)")
    found: list[Path] = []
    for item in inputs:
        text = str(item)
        if _GLOB_CHARS.search(text) and not Path(text).exists():
            matches = sorted(glob.glob(text, recursive=True))
            if not matches:
                raise ConfigError(f"batch: INPUT pattern {text!r} matches no file or folder")
            found.extend(Path(m) for m in matches)
        else:
            found.append(Path(text))
    sessions: dict[Path, Session] = {}
    for path in found:
        resolved = path.expanduser().resolve()
        if resolved not in sessions:
            sessions[resolved] = Session(input=resolved, name=run_folder_name(resolved))
    return list(sessions.values())
