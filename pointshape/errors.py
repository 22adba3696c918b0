"""Errors raised by pointshape.

One base class, :class:`PointshapeError`, and a few subclasses. Every error carries its
facts as fields (kornia's ``ShapeError(actual_shape=, expected_shape=)`` is the model):

- ``message``: what is wrong, in words;
- ``path``, ``line``, ``offset``: where (the file, its 1-based line, a byte offset);
- ``key``: the parameter, column or config key concerned;
- ``expected``, ``actual``: what was expected and what was found.

The one line a person reads is made from the fields by :meth:`PointshapeError.format`
(``str(exc)`` calls it), at the edge: the CLI prints it and exits with status 2; anything
else is an internal error (exit status 1). Code that knows more context adds it with
:meth:`PointshapeError.add_context` instead of rewriting the message string, and code that
shows a message next to its file name asks for it without the file
(``exc.format(path=False)``).

The constructors keep their positional message: ``InputError("...")``,
``DataFormatError("...", path=p, line=3)`` and ``ConfigError("...")`` /
``ConfigError([...])`` all still work.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Self

__all__ = [
    "ConfigError",
    "DataFormatError",
    "InputError",
    "PointshapeError",
    "RenderError",
    "format_error",
]

_FIELDS = ("path", "line", "offset", "key", "expected", "actual")


class PointshapeError(Exception):
    """Base class of every error pointshape raises on bad input or config.

    Parameters
    ----------
    message : str
        What is wrong (and, in words, what was expected).
    path : path-like, optional
        The file concerned.
    line : int, optional
        1-based line number in ``path``.
    offset : int, optional
        Byte offset in ``path`` (binary formats).
    key : str, optional
        The parameter, column or config key concerned.
    expected, actual : optional
        What was expected and what was found (shapes, values, types); shown as
        ``(expected X, got Y)`` after the message.
    """

    def __init__(
        self,
        message: str = "",
        *,
        path: str | Path | None = None,
        line: int | None = None,
        offset: int | None = None,
        key: str | None = None,
        expected: Any = None,
        actual: Any = None,
    ) -> None:
        self.message = str(message)
        self.path = None if path is None else str(path)
        self.line = line
        self.offset = offset
        self.key = key
        self.expected = expected
        self.actual = actual
        super().__init__(self.message)

    # --- the one line ----------------------------------------------------------------------

    def where(self, path: bool = True) -> str:
        """``"file:line"``, ``"file (byte n)"``, ``"file"``, ``"line n"`` or ``""``."""
        if path and self.path is not None:
            if self.line is not None:
                return f"{self.path}:{self.line}"
            if self.offset is not None:
                return f"{self.path} (byte {self.offset})"
            return self.path
        if self.line is not None:
            return f"line {self.line}"
        if self.offset is not None:
            return f"byte {self.offset}"
        return ""

    def describe(self) -> str:
        """The message with its key and expected/actual values, without the location."""
        text = self.message
        if self.key is not None:
            text = f"{self.key}: {text}" if text else self.key
        if self.expected is not None and self.actual is not None:
            text += f" (expected {self.expected}, got {self.actual})"
        elif self.expected is not None:
            text += f" (expected {self.expected})"
        return text

    def format(self, path: bool = True) -> str:
        """The one line: ``where: key: message (expected X, got Y)``.

        ``path=False`` leaves the file name out (for output that already names the file).
        """
        where = self.where(path)
        text = self.describe()
        return f"{where}: {text}" if where else text

    def __str__(self) -> str:
        return self.format()

    # --- context -------------------------------------------------------------------------

    def add_context(
        self,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        key: str | None = None,
    ) -> Self:
        """Fill in the location or key where they are not known yet; returns ``self`` (so
        ``raise exc.add_context(path=p)`` re-raises the same error with more facts)."""
        if self.path is None and path is not None:
            self.path = str(path)
            if self.line is None:
                self.line = line
        elif self.line is None and line is not None and (path is None or str(path) == self.path):
            self.line = line
        if self.key is None and key is not None:
            self.key = key
        self.args = (self.format(),)
        return self

    @classmethod
    def from_error(cls, exc: PointshapeError, **context: Any) -> Self:
        """The facts (fields) of another pointshape error as an error of this class, with
        ``context`` (``path=``, ``line=``, ``key=``) added where it was missing: a change of
        kind (an array problem found while reading a file is a file problem) without
        rewriting the message."""
        fields = exc.fields()
        message = fields.pop("message")
        for k, v in context.items():
            if v is not None:
                fields.setdefault(k, v)
        return cls(message, **fields)

    def fields(self) -> dict[str, Any]:
        """The structured fields (``message`` and those of :data:`_FIELDS` that are set)."""
        out: dict[str, Any] = {"message": self.message}
        out.update({k: getattr(self, k) for k in _FIELDS if getattr(self, k) is not None})
        return out

    def __reduce__(self):
        # keep the fields across pickling (process pools, Dask workers)
        return (_rebuild, (type(self), self._pickle_fields()))

    def _pickle_fields(self) -> dict[str, Any]:
        return self.fields()


def _rebuild(cls: type[PointshapeError], fields: dict[str, Any]) -> PointshapeError:
    fields = dict(fields)
    message = fields.pop("message", "")
    if cls is ConfigError or issubclass(cls, ConfigError):
        return cls(fields.pop("problems", message), **fields)
    return cls(message, **fields)


def format_error(exc: BaseException, path: bool = True) -> str:
    """The one line of an error: :meth:`PointshapeError.format`, else ``str(exc)``."""
    if isinstance(exc, PointshapeError):
        return exc.format(path)
    return str(exc)


class DataFormatError(PointshapeError, ValueError):
    """A file or array does not hold what was expected (see :class:`PointshapeError` for the
    fields)."""


class ConfigError(PointshapeError, ValueError):
    """A pipeline or device configuration is invalid.

    ``problems`` holds one message per problem (each already names the file, line and key
    path), so that all of them can be reported at once; with one problem the structured
    fields (``path``, ``line``, ``key``, ``expected``, ``actual``) may be given too.
    """

    def __init__(self, problems: list[str] | str, **fields: Any) -> None:
        self.problems = [problems] if isinstance(problems, str) else [str(p) for p in problems]
        super().__init__("\n".join(self.problems), **fields)

    def _pickle_fields(self) -> dict[str, Any]:
        out = self.fields()
        out.pop("message")
        out["problems"] = list(self.problems)
        return out


class InputError(PointshapeError, ValueError):
    """Arrays handed to an algorithm are unusable (too few points, NaN, degenerate)."""


class RenderError(PointshapeError, RuntimeError):
    """Offscreen rendering is not available or failed."""
