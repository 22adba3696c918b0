"""Atomic outputs: single files via temporary file + rename, run folders via a staging folder.

A run folder is written as ``.NAME.partial-PID-XXXX`` beside its final place and renamed
into place only when complete, so an interrupted run never leaves a folder that
looks finished. An existing folder is replaced only if pointshape made it (it
holds the marker file); anything else is refused, so nothing a user made is lost.

While a run writes ``NAME`` it holds a lock (``.NAME.lock``, ``flock``): a second run
into the same folder is refused at once with a message naming the first one's pid;
the kernel drops the lock when a process dies, even by SIGKILL. The staging folder
records its process id, so a later run into the same parent folder removes the
staging folders of runs that died (SIGKILL, power loss). SIGTERM is handled like
SIGINT: the staging folder is removed and the run stops (see :class:`Interrupted`).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pointshape.errors import ConfigError

MARKER = ".pointshape-output"
#: File in a staging folder holding the process id of the run that writes it.
PID_FILE = ".pointshape-pid"


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived: a run stops, its staging folder is removed.

    A ``BaseException`` (like ``KeyboardInterrupt``) so that no ``except Exception``
    swallows it, but not a ``KeyboardInterrupt``: click turns those into its own exit
    before the CLI can print its one line.
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


#: Signals that raised :class:`Interrupted` in this process since the outermost
#: :func:`interrupts_raise` began. An exception a signal handler raises can be swallowed:
#: an extension module that clears every error (Cython's start-up of ``numpy.random``
#: does, during imports) or a library's bare ``except``. The run then checks this list
#: where it must not go on (:func:`raise_if_interrupted`).
_pending: list[int] = []


def _raise_interrupted(signum: int, frame) -> None:
    _pending.append(signum)
    raise Interrupted(signum)


def raise_if_interrupted() -> None:
    """Raise :class:`Interrupted` again if a signal came and its first one was swallowed.

    Called between pipeline steps and before a staging folder becomes the run folder,
    so that a lost Ctrl-C never ends as a complete run.
    """
    if _pending:
        raise Interrupted(_pending[-1])


@contextmanager
def interrupts_raise(signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """While the block runs, SIGINT and SIGTERM raise :class:`Interrupted` (main thread only).

    A signal whose handler someone else set (not the default, nor the CLI's early one)
    is left alone; the old handlers come back after the block.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {}
    for sig in signals:
        old = signal.getsignal(sig)
        if old in (signal.SIG_DFL, signal.default_int_handler) or getattr(
            old, "pointshape_early", False
        ):
            saved[sig] = old
            signal.signal(sig, _raise_interrupted)
    hook = sys.unraisablehook
    if saved:  # no block around this one handles these signals: earlier ones are done with
        _pending.clear()
        sys.unraisablehook = _quiet_interrupted(hook)
    try:
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)
        sys.unraisablehook = hook


def _quiet_interrupted(hook):
    """``sys.unraisablehook`` that says nothing of an :class:`Interrupted`.

    A signal that lands in a weak-reference callback or a ``__del__`` (an import lock's
    callback did, in a loaded test run) raises there, where Python can only print
    "Exception ignored in ..." and go on; the run then stops at the next
    :func:`raise_if_interrupted` with its one line. Everything else goes to ``hook``.
    """

    def quiet(unraisable) -> None:
        if not isinstance(unraisable.exc_value, Interrupted):
            hook(unraisable)

    return quiet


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


_PID_IN_NAME = re.compile(r"\.(?:partial|old)-(\d+)(?:-|$)")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def clean_stale_staging(parent: str | Path) -> list[Path]:
    """Remove the staging (and half-replaced old) folders of dead runs in ``parent``.

    Only folders pointshape made (they hold :data:`MARKER`) whose recorded process is
    no longer alive are removed. Returns the folders removed.
    """
    removed = []
    parent = Path(parent)
    try:
        candidates = [p for p in parent.iterdir() if p.name.startswith(".") and p.is_dir()]
    except OSError:
        return removed
    for folder in candidates:
        if ".partial-" not in folder.name and ".old-" not in folder.name:
            continue
        if not (folder / MARKER).exists():
            continue
        try:
            pid = int((folder / PID_FILE).read_text().split()[0])
        except (OSError, ValueError, IndexError):
            # no pid file: the pid in the name (.NAME.partial-PID-XXXX, .NAME.old-PID)
            m = _PID_IN_NAME.search(folder.name)
            pid = int(m.group(1)) if m else -1
        if pid == os.getpid() or (pid > 0 and _pid_alive(pid)):
            continue
        shutil.rmtree(folder, ignore_errors=True)
        removed.append(folder)
    return removed


@contextmanager
def run_folder_lock(final: str | Path) -> Iterator[Path]:
    """Hold the lock of run folder ``final`` (``.NAME.lock`` beside it) for the block.

    Raises
    ------
    ConfigError
        If another process holds it: two runs never write one folder at once.
    """
    final = Path(final)
    lock_path = final.parent / f".{final.name}.lock"
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = ""
            try:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            except OSError:
                pass
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            raise ConfigError(
                f"output folder {final} is being written by another pointshape run"
                + (f" (process {holder})" if holder.isdigit() else "")
                + "; wait for it to finish or choose another folder with --out"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file between our open and lock: again
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield lock_path
    finally:
        try:
            lock_path.unlink()  # while still locked: a waiter re-checks the inode
        except FileNotFoundError:
            pass
        os.close(fd)


@contextmanager
def staged_output_dir(final: str | Path, inputs: Sequence[str | Path] = ()) -> Iterator[Path]:
    """Yield a staging folder that becomes ``final`` only if the block succeeds.

    The run folder is locked for the block (a second run into it is refused), stale
    staging folders of dead runs beside it are removed first, and SIGTERM (like SIGINT)
    removes the staging folder and stops the run.
    """
    final = check_output_dir(final, inputs)
    final.parent.mkdir(parents=True, exist_ok=True)
    # SIGTERM (kill, timeout, a batch scheduler) cleans up like Ctrl-C's KeyboardInterrupt
    with interrupts_raise((signal.SIGTERM,)), run_folder_lock(final):
        clean_stale_staging(final.parent)
        check_output_dir(final, inputs)  # again, now that no one else writes it
        staging = Path(
            tempfile.mkdtemp(prefix=f".{final.name}.partial-{os.getpid()}-", dir=final.parent)
        )
        old = final.parent / f".{final.name}.old-{os.getpid()}"
        try:
            os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes 0700
            (staging / PID_FILE).write_text(f"{os.getpid()}\n")
            (staging / MARKER).write_text(
                "made by pointshape; this folder is replaced by the next run\n"
            )
            yield staging
            raise_if_interrupted()
            if final.exists():
                os.replace(final, old)
            os.replace(staging, final)
        except BaseException:
            if old.exists() and not final.exists():
                os.replace(old, final)  # interrupted between the two renames: keep the old run
            shutil.rmtree(staging, ignore_errors=True)
            raise
        (final / PID_FILE).unlink(missing_ok=True)
        shutil.rmtree(old, ignore_errors=True)
