"""Atomic outputs: single files via temporary file + rename, run folders via a staging folder.

A run folder is written as ``.NAME.partial-PID`` beside its final place and renamed
into place only when complete, so an interrupted run never leaves a folder that
looks finished. An existing folder is replaced only if pointshape made it (it
holds the marker file); anything else is refused, so nothing a user made is lost.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pointshape.errors import ConfigError

MARKER = ".pointshape-output"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs follow the umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def _is_within(child: Path, parent: Path) -> bool:
    try:
        child.relative_to(parent)
    except ValueError:
        return False
    return True


def path_inside(root: str | Path, relative: str) -> Path:
    """``root / relative``, refused unless it lies inside ``root``: the one check of every output.

    An absolute path, ``..`` that climbs out, a symbolic link that points out, an empty
    name or a NUL byte is a :class:`~pointshape.errors.ConfigError`. Every file a pipeline
    step writes passes here (through ``RunContext.output``).
    """
    root = Path(root)
    if not isinstance(relative, str) or not relative.strip() or "\0" in relative:
        raise ConfigError(f"output {relative!r} is not a file name")
    rel = Path(relative)
    base = root.resolve()
    target = (base / rel).resolve()
    if rel.is_absolute() or target == base or not _is_within(target, base):
        raise ConfigError(
            f"output {relative!r} lies outside the run folder {root}; "
            "output names must be plain file names"
        )
    return root / rel


def check_output_dir(final: str | Path, inputs: Sequence[str | Path] = ()) -> Path:
    """Refuse an output folder that would overwrite user data or write into an input's folder."""
    final = Path(final).resolve()
    for inp in inputs:
        inp = Path(inp).resolve()
        in_dir = inp if inp.is_dir() else inp.parent
        if _is_within(final, in_dir) or _is_within(in_dir, final):
            raise ConfigError(
                f"output folder {final} would write into the folder of input {inp}; "
                "choose another folder with --out (or pass --allow-input-folder)"
            )
    if final.exists():
        if not final.is_dir():
            raise ConfigError(f"output path {final} exists and is not a folder")
        if any(final.iterdir()) and not (final / MARKER).exists():
            raise ConfigError(
                f"output folder {final} exists and was not made by pointshape; "
                "refusing to replace it (choose another folder with --out)"
            )
    return final


@contextmanager
def staged_output_dir(final: str | Path, inputs: Sequence[str | Path] = ()) -> Iterator[Path]:
    """Yield a staging folder that becomes ``final`` only if the block succeeds."""
    final = check_output_dir(final, inputs)
    final.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-", dir=final.parent))
    os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes 0700
    (staging / MARKER).write_text("made by pointshape; this folder is replaced by the next run\n")
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    old = None
    if final.exists():
        old = final.parent / f".{final.name}.old-{os.getpid()}"
        os.replace(final, old)
    os.replace(staging, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
