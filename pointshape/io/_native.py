"""Capture what native libraries print (libpng via OpenCV, Open3D) while they read a file.

libpng's default error handler writes ``libpng error: ...`` to file descriptor 2 and
Open3D writes coloured ``[Open3D WARNING]`` lines to descriptor 1; both bypass Python's
``sys.stderr``. A reader that turns the failure into one :class:`DataFormatError` wraps
the native call in :func:`native_output_captured` so that only that one line is shown.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_lock = threading.RLock()  # reentrant: a captured reader may call another


@contextmanager
def native_output_captured() -> Iterator[list[str]]:
    """Redirect descriptors 1 and 2 (and ``sys.stdout``/``sys.stderr``) for the block.

    Yields a list that holds, after the block, the captured lines (colour codes removed),
    for a caller that wants to put the library's reason into its own message.
    """
    lines: list[str] = []
    with _lock, tempfile.TemporaryFile() as sink:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        saved = [os.dup(1), os.dup(2)]
        py_sink = io.StringIO()  # Open3D's Python bindings log through sys.stdout
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(py_sink), contextlib.redirect_stderr(py_sink):
                yield lines
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            text = sink.read().decode("utf-8", "replace") + py_sink.getvalue()
            lines.extend(s for s in (_ANSI.sub("", ln).strip() for ln in text.splitlines()) if s)
