"""Parent side of the render worker: start it, probe it, send it jobs, survive its crashes."""

from __future__ import annotations

import atexit
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from pointshape.errors import RenderError
from pointshape.render import _protocol

INSTALL_HINT = (
    "install mesa-vulkan-drivers (apt-get install mesa-vulkan-drivers libvulkan1 libegl1)"
)
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def unavailable(reason: str) -> RenderError:
    """The error raised when offscreen rendering cannot start."""
    return RenderError(f"offscreen rendering unavailable: {reason}; {INSTALL_HINT}")


def _stderr_tail(fh, max_chars: int = 400) -> str:
    try:
        fh.seek(0)
        text = fh.read().decode("utf-8", "replace")
    except (OSError, ValueError):
        return ""
    lines = [_ANSI.sub("", ln).strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln]
    # Filament's panic says "reason: ..."; Open3D's own messages carry "[Open3D ...]".
    key = [
        ln
        for ln in lines
        if ln.startswith(("reason:", "what():", "terminate called")) or "error" in ln.lower()
    ]
    tail = " | ".join((key or lines)[-3:])
    return tail[:max_chars]


class RenderWorker:
    """A child process that owns one Open3D ``OffscreenRenderer``.

    Starting it costs about 1-3 s (Python, Open3D and the renderer); then each render
    costs what the renderer takes. Use one worker for a batch of renders::

        with RenderWorker() as worker:
            render_scene("a.png", clouds=[...], worker=worker)
            render_scene("b.png", clouds=[...], worker=worker)

    The child renders a tiny probe scene on start; if it crashes (a missing Vulkan
    driver aborts the process), times out or returns a blank image, :meth:`start`
    raises :class:`~pointshape.errors.RenderError` and the caller lives on.

    Parameters
    ----------
    start_timeout : float
        Seconds to wait for the child to start and pass its probe.
    render_timeout : float
        Seconds to wait for one job (all cameras of one scene).
    """

    def __init__(self, start_timeout: float = 120.0, render_timeout: float = 600.0) -> None:
        self.start_timeout = start_timeout
        self.render_timeout = render_timeout
        self._proc: subprocess.Popen | None = None
        self._stderr = None
        self.info_: dict[str, Any] = {}

    # --- life cycle -----------------------------------------------------------------------

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> RenderWorker:
        """Start the child and wait for its probe; raise RenderError if it fails."""
        if self.alive:
            return self
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])  # so the child imports this pointshape
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self._stderr = tempfile.TemporaryFile()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "pointshape.render._worker"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=self._stderr,
                env=env,
                close_fds=True,
            )
        except OSError as exc:
            self._cleanup()
            raise unavailable(f"cannot start the render process ({exc})") from None
        try:
            kind, payload = self._reply(self.start_timeout, starting=True)
        except RenderError:
            self.close()
            raise
        except BaseException:  # interrupted while the child starts
            self.kill()
            raise
        if kind != "ready":
            tail = _stderr_tail(self._stderr)
            self.close()
            raise unavailable(f"{payload}" + (f" ({tail})" if tail else ""))
        self.info_ = dict(payload)
        return self

    #: Seconds :meth:`close` waits for an idle child to exit before it kills it.
    close_timeout = 2.0

    def close(self) -> None:
        """Ask the child to exit (and make sure it does, within :attr:`close_timeout`)."""
        proc = self._proc
        if proc is not None and proc.poll() is None:
            try:
                _protocol.send(proc.stdin, ("close", None))
                proc.stdin.close()
            except (OSError, ValueError):
                pass
            try:
                proc.wait(timeout=self.close_timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        self._cleanup()

    def kill(self) -> None:
        """Kill the child at once (an interrupted render: its state is unknown)."""
        proc = self._proc
        if proc is not None and proc.poll() is None:
            proc.kill()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:  # pragma: no cover - a zombie the kernel holds
                pass
        self._cleanup()

    def _cleanup(self) -> None:
        if self._proc is not None:
            for fh in (self._proc.stdin, self._proc.stdout):
                try:
                    if fh is not None:
                        fh.close()
                except OSError:
                    pass
        if self._stderr is not None:
            self._stderr.close()
        self._proc = None
        self._stderr = None

    def __enter__(self) -> RenderWorker:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    # --- messages -------------------------------------------------------------------------

    def _died(self, starting: bool) -> RenderError:
        proc = self._proc
        code = proc.wait(timeout=10) if proc is not None else None
        if code is not None and code < 0:
            try:
                how = f"was killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"was killed by signal {-code}"
        else:
            how = f"exited with status {code}"
        tail = _stderr_tail(self._stderr) if self._stderr is not None else ""
        what = f"the render process {how}" + (f" ({tail})" if tail else "")
        self._cleanup()
        if starting:
            return unavailable(what)
        return RenderError(f"offscreen rendering failed: {what}")

    def _read_exact(self, n: int, deadline: float, starting: bool) -> bytes:
        fd = self._proc.stdout.fileno()
        chunks, got = [], 0
        while got < n:
            remaining = deadline - time.monotonic()
            ready = select.select([fd], [], [], max(remaining, 0.0))[0] if remaining > 0 else []
            if not ready:
                self._proc.kill()
                self._cleanup()
                what = f"the render process did not answer within {self._timeout_used:.0f} s"
                raise (
                    unavailable(what)
                    if starting
                    else RenderError(f"offscreen rendering failed: {what}")
                )
            chunk = os.read(fd, min(n - got, 1 << 22))
            if not chunk:
                raise self._died(starting)
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def _reply(self, timeout: float, starting: bool = False) -> tuple[str, Any]:
        import pickle

        self._timeout_used = timeout
        deadline = time.monotonic() + timeout
        head = self._read_exact(_protocol.HEADER.size, deadline, starting)
        (n,) = _protocol.HEADER.unpack(head)
        return pickle.loads(self._read_exact(n, deadline, starting))

    def render(self, job: dict) -> list[tuple[Any, Any]]:
        """Render one job (see :mod:`pointshape.render._worker`); one (rgb, depth) per camera."""
        if not self.alive:
            self.start()
        try:
            _protocol.send(self._proc.stdin, ("render", job))
        except (BrokenPipeError, OSError, ValueError):
            raise self._died(starting=False) from None
        try:
            kind, payload = self._reply(self.render_timeout)
        except RenderError:
            raise
        except BaseException:  # Ctrl-C, SIGTERM: do not wait for a render nobody will read
            self.kill()
            raise
        if kind != "ok":
            raise RenderError(f"offscreen rendering failed: {payload}")
        return payload


# --- one shared worker per process, and the cached probe verdict -----------------------------

_lock = threading.RLock()
_shared: RenderWorker | None = None
_verdict: tuple[bool, str] | None = None


def shared_worker() -> RenderWorker:
    """The process-wide worker, started (and probed) on first use.

    Raises
    ------
    RenderError
        If rendering is unavailable (the verdict is cached: later calls fail at once).
    """
    global _shared, _verdict
    with _lock:
        if _verdict is not None and not _verdict[0]:
            raise unavailable(_verdict[1])
        if _shared is None or not _shared.alive:
            worker = RenderWorker()
            try:
                worker.start()
            except RenderError as exc:
                msg = str(exc)
                reason = msg.removeprefix("offscreen rendering unavailable: ")
                reason = reason.removesuffix(f"; {INSTALL_HINT}")
                _verdict = (False, reason)
                raise
            _shared = worker
            _verdict = (
                True,
                f"Open3D {worker.info_.get('open3d', '?')} offscreen renderer "
                f"in process {worker.info_.get('pid', '?')}",
            )
        return _shared


def probe() -> tuple[bool, str]:
    """Whether offscreen rendering works here, and why not (cached for the process).

    Starts the shared render worker, which renders a tiny scene; the worker stays up
    for the renders that follow.

    Returns
    -------
    ok : bool
    reason : str
        What was found (renderer version) or what went wrong.
    """
    with _lock:
        if _verdict is None:
            try:
                shared_worker()
            except RenderError:
                pass
        return _verdict


def reset() -> None:
    """Stop the shared worker and forget the probe verdict (after installing drivers, in tests)."""
    global _shared, _verdict
    with _lock:
        if _shared is not None:
            _shared.close()
        _shared = None
        _verdict = None


def run_jobs(jobs: list[dict], worker: RenderWorker | None = None) -> list[list[tuple[Any, Any]]]:
    """Render several jobs on ``worker`` (default: the shared one), in order."""
    with _lock:
        w = worker if worker is not None else shared_worker()
        try:
            return [w.render(job) for job in jobs]
        except RenderError:
            if worker is None and not w.alive:
                global _shared
                _shared = None  # a crashed shared worker is replaced on the next call
            raise


atexit.register(reset)
