"""Command-line interface: ``pointshape COMMAND ...``.

Each sibling module registers its commands on :data:`app` (or one of its groups)
when imported; :func:`main` imports them all, runs the app and turns a
:class:`~pointshape.errors.PointshapeError` into one message and exit status 2.
"""

from __future__ import annotations

import gc
import importlib
import os
import pkgutil
import signal
import sys
import threading
import traceback


def _early_exit(signum, frame) -> None:  # pragma: no cover - runs in a killed child
    """Before :func:`main` runs (imports): nothing to clean up, say so and leave."""
    os.write(2, b"interrupted\n" if signum == signal.SIGINT else b"terminated\n")
    os._exit(130 if signum == signal.SIGINT else 143)


_early_exit.pointshape_early = True  # type: ignore[attr-defined]


def _launched_as_cli() -> bool:
    arg0 = sys.argv[0] if sys.argv and sys.argv[0] else ""
    name = os.path.basename(arg0)
    return name == "pointshape" or (
        name == "__main__.py" and os.path.basename(os.path.dirname(arg0)) == "pointshape"
    )


# Ctrl-C while the CLI imports Typer, numpy, Open3D: one line and 130, from the first line
# of pointshape code on (main() takes over with handlers that clean up).
if _launched_as_cli() and threading.current_thread() is threading.main_thread():
    for _sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(_sig) in (signal.SIG_DFL, signal.default_int_handler):
            signal.signal(_sig, _early_exit)

import click  # noqa: E402 - after the early signal handlers
import typer  # noqa: E402

from pointshape.cli.app import app  # noqa: E402
from pointshape.errors import PointshapeError  # noqa: E402
from pointshape.io.outdir import Interrupted, interrupts_raise, raise_if_interrupted  # noqa: E402

# typer >= 0.16 vendors its own copy of click: catch usage errors of both copies.
_CLICK_ERRORS = (click.ClickException,) + tuple(
    c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException"
)


def _load_commands() -> None:
    for info in pkgutil.iter_modules(__path__):
        if info.name != "app":
            importlib.import_module(f"{__name__}.{info.name}")


_SIGNAL_EXIT = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}


def _interrupted(signum: int) -> int:
    code, word = _SIGNAL_EXIT.get(signum, (130, "interrupted"))
    click.echo(word, err=True)
    return code


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pointshape`` console script; returns the exit status.

    Ctrl-C (SIGINT) and SIGTERM print one line (``interrupted`` / ``terminated``) and
    return 130 / 143, whatever was running: imports, a step, a render (the render
    process is killed); a second signal while cleaning up exits at once.
    """
    with interrupts_raise():
        try:
            status = _main(argv)
            raise_if_interrupted()  # a signal swallowed after the last check still stops it
            return status
        except Interrupted as exc:
            _ignore_signals()  # a second Ctrl-C must not break the line or the cleanup
            signum = exc.signum
        code = _interrupted(signum)
        if argv is None:  # the console script: leave now
            _exit_now(code)
        gc.collect()
        return code


def _exit_now(code: int) -> None:
    """Exit at once, without the interpreter's teardown.

    An Open3D call cut short by a signal can leave tensors Open3D counts as leaked; its
    exit hook then prints a memory report and turns the exit status into 1. The staging
    folder is gone already; the idle render process is killed here.
    """
    client = sys.modules.get("pointshape.render._client")
    if client is not None:
        shared = getattr(client, "_shared", None)
        if shared is not None:
            shared.kill()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _ignore_signals() -> None:
    def hard_exit(signum, frame):
        os._exit(_SIGNAL_EXIT.get(signum, (130, ""))[0])

    for sig in _SIGNAL_EXIT:
        signal.signal(sig, hard_exit)


def _error_lines(exc: PointshapeError) -> list[str]:
    """One line per problem: a ConfigError's problems, else the whole message on one line.

    A message that embeds a multi-line value (a numpy array's repr) is folded, so that
    each printed line is one complete ``error:``.
    """
    problems = getattr(exc, "problems", None) or []
    if len(problems) <= 1:  # one problem: its structured fields (file, line, key) format it
        problems = [str(exc)]
    lines = [" ".join(str(p).split()) for p in problems]
    return [ln for ln in lines if ln] or [type(exc).__name__]


def _chained_interrupt(exc: BaseException) -> int | None:
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Interrupted):
            return exc.signum
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _main(argv: list[str] | None) -> int:
    try:
        _load_commands()
        raise_if_interrupted()  # a Ctrl-C during the imports that an extension module swallowed
        status = app(args=argv, prog_name="pointshape", standalone_mode=False)
    except Interrupted:
        raise
    except PointshapeError as exc:
        for line in _error_lines(exc):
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
        signum = _chained_interrupt(exc)
        if signum is not None:  # e.g. an extension module's import turned it into ImportError
            raise Interrupted(signum) from None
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
