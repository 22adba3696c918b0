"""Errors raised by pointshape.

One base class, :class:`PointshapeError`, and a few subclasses with structured
fields. The CLI turns any ``PointshapeError`` into one readable message and
exit status 2; anything else is an internal error (exit status 1).
"""

from __future__ import annotations

from pathlib import Path


class PointshapeError(Exception):
    """Base class of every error pointshape raises on bad input or config."""


class DataFormatError(PointshapeError, ValueError):
    """A file or array does not hold what was expected.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    path : path-like, optional
        The file concerned.
    line : int, optional
        1-based line number in ``path``.
    offset : int, optional
        Byte offset in ``path`` (binary formats).
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        offset: int | None = None,
    ) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        self.offset = offset
        super().__init__(self._format())

    def _format(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path
            if self.line is not None:
                where += f":{self.line}"
            elif self.offset is not None:
                where += f" (byte {self.offset})"
            where += ": "
        elif self.line is not None:
            where = f"line {self.line}: "
        return where + self.message


class ConfigError(PointshapeError, ValueError):
    """A pipeline or device configuration is invalid.

    ``problems`` holds one message per problem (each already names the file,
    line and key path), so that all of them can be reported at once.
    """

    def __init__(self, problems: list[str] | str) -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


class InputError(PointshapeError, ValueError):
    """Arrays handed to an algorithm are unusable (too few points, NaN, degenerate)."""


class RenderError(PointshapeError, RuntimeError):
    """Offscreen rendering is not available or failed."""
