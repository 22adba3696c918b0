"""Messages between the parent and the render worker: length-prefixed pickles."""

from __future__ import annotations

import pickle
import struct
from typing import Any, BinaryIO

#: Environment variable that makes the worker fail on purpose (tests): ``abort``, ``exit``,
#: ``blank``.
FAIL_ENV = "POINTSHAPE_RENDER_FAIL"
HEADER = struct.Struct("<Q")


def send(fh: BinaryIO, obj: Any) -> None:
    """Write one message (8-byte little-endian length, then the pickle)."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(HEADER.pack(len(data)))
    fh.write(data)
    fh.flush()


def recv(fh: BinaryIO) -> Any:
    """Read one message; ``None`` at end of input."""
    head = fh.read(HEADER.size)
    if len(head) < HEADER.size:
        return None
    (n,) = HEADER.unpack(head)
    data = fh.read(n)
    if len(data) < n:
        return None
    return pickle.loads(data)
