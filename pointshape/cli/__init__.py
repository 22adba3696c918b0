"""Command-line interface: ``pointshape COMMAND ...``.

Each sibling module registers its commands on :data:`app` (or one of its groups)
when imported; :func:`main` imports them all, runs the app and turns a
:class:`~pointshape.errors.PointshapeError` into one message and exit status 2.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys
import traceback

import click
import typer

from pointshape.cli.app import app
from pointshape.errors import PointshapeError

# typer >= 0.16 vendors its own copy of click: catch usage errors of both copies.
_CLICK_ERRORS = (click.ClickException,) + tuple(
    c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException"
)


def _load_commands() -> None:
    for info in pkgutil.iter_modules(__path__):
        if info.name != "app":
            importlib.import_module(f"{__name__}.{info.name}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pointshape`` console script; returns the exit status."""
    _load_commands()
    try:
        status = app(args=argv, prog_name="pointshape", standalone_mode=False)
    except PointshapeError as exc:
        lines = str(exc).splitlines() or [type(exc).__name__]
        click.echo(f"error: {lines[0]}", err=True)
        for line in lines[1:]:
            click.echo(f"error: {line}", err=True)
        return 2
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except _CLICK_ERRORS as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        return 1
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        return 130
    except Exception as exc:  # noqa: BLE001 - the last line of defence
        if os.environ.get("POINTSHAPE_DEBUG"):
            traceback.print_exc()
        click.echo(
            f"internal error: {type(exc).__name__}: {exc} "
            "(set POINTSHAPE_DEBUG=1 for the traceback; please report it)",
            err=True,
        )
        return 1
    # Without standalone mode click returns the code of a `typer.Exit(code)` instead of raising.
    return status if isinstance(status, int) else 0


if __name__ == "__main__":
    sys.exit(main())
