"""The ``urbangng`` command line: one subcommand per entry of :data:`urbangng.analyses.registry.ANALYSES`.

Each planning use's options are built from its registry entry, so the flag is
the parameter's name with dashes (``--target-coverage``), with the older
spellings as aliases (``--coverage``). Every error a user can cause ends as one
line, ``urbangng: error: <message>``, and exit status 2, with no traceback.
Ctrl-C (SIGINT), SIGTERM and SIGHUP end it with status 128 + the signal's
number, after the writers have removed their temporary files.

The parser is built in :mod:`urbangng.faces.arguments`, each command runs in
:mod:`urbangng.faces.commands`; this module is the process around them: logging,
warnings, signals and exit statuses.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import logging
import os
import signal
import sys
import traceback
import warnings
from collections.abc import Sequence
from typing import Any

from urbangng._errors import UrbanGNGError
from urbangng.analyses.registry import ANALYSES
from urbangng.faces import commands
from urbangng.faces.arguments import EXIT_USAGE, build_parser


def _command(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv``, found without parsing (the first word that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    from urbangng._errors import UrbanGNGWarning
    from urbangng._support.signals import Terminated, signals_as_exceptions

    argv = list(sys.argv[1:] if argv is None else argv)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("urbangng: %(message)s"))
    logger = logging.getLogger("urbangng")
    level = logger.level
    arrived: list[int] = []
    unraisable = sys.unraisablehook

    sys.unraisablehook = _quiet_signals(unraisable)
    _escape_unprintable()
    verbose, quieted = False, {}
    try:
        # From the first import on, SIGTERM and SIGHUP clean up as Ctrl-C does.
        with signals_as_exceptions(arrived), warnings.catch_warnings():
            parser = build_parser({_command(argv)} & set(ANALYSES))  # only the chosen analysis's options
            args = parser.parse_args(argv)
            if args.command is None:
                parser.print_help()
                return EXIT_USAGE
            logger.addHandler(handler)
            verbose = getattr(args, "verbose", False)
            quieted = _set_levels(logger, verbose=verbose, quiet=args.quiet)
            # urbangng's warnings are logged too, and the log shows them as one line each, even with -q. A
            # library's own warning (shapely's, pandas') is no line for a planner: it goes to the debugging log.
            warnings.simplefilter("ignore", UrbanGNGWarning)
            warnings.showwarning = _library_warning
            status = commands.listened(getattr(commands, f"{args.command}_command", commands.analysis_command), args)
        if arrived:  # a signal that a library's callback swallowed: the work is done, the process still ends
            sys.stderr.write(f"urbangng: {_signal_text(arrived[-1])} after the outputs were written in full\n")
            return 128 + arrived[-1]
        return status
    except UrbanGNGError as exc:
        sys.stderr.write(f"urbangng: error: {exc}\n")
        if verbose and exc.__cause__ is not None:
            traceback.print_exception(exc.__cause__, file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("urbangng: interrupted; no output was left half-written\n")
        return 130
    except Terminated as exc:
        sys.stderr.write(f"urbangng: {exc}; no output was left half-written\n")
        return int(exc.code)
    except BrokenPipeError:
        # The reader went away (e.g. `urbangng datasets | head -1`): stop quietly.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception:
        if not arrived:
            raise
        # The signal landed inside a library's module initialisation, which reports it as its own error
        # ("ImportError: initialization failed"): it is still the signal, and the writers have cleaned up.
        sys.stderr.write(f"urbangng: {_signal_text(arrived[-1])}; no output was left half-written\n")
        return 128 + arrived[-1]
    finally:
        logger.removeHandler(handler)  # main() may run again in one process, or inside a caller's
        logger.setLevel(level)
        for name, old in quieted.items():
            logging.getLogger(name).setLevel(old)
        sys.unraisablehook = unraisable
        if arrived:  # the process is about to end: quiet only its last collections, after every atexit hook
            atexit.register(setattr, sys, "unraisablehook", _after_signal)


def _quiet_signals(unraisable: Any) -> Any:
    """An unraisable hook that passes on all but the signals a C callback swallowed."""
    from urbangng._support.signals import Terminated

    def quiet_signals(info: Any) -> None:
        # A signal raised inside a C callback (numba's compiler cache) cannot stop it: Python prints it as
        # "Exception ignored" and goes on. It is recorded in ``arrived``; the rest of the run ends as it should.
        if not isinstance(info.exc_value, (KeyboardInterrupt, Terminated)):
            unraisable(info)

    return quiet_signals


def _after_signal(info: Any) -> None:
    """An unraisable hook for the last collections after a signal: silent.

    An object a signal left half-built in a library (an LLVM value numba was
    making) can fail again when the interpreter collects it on the way out:
    the signal has been reported, this is its echo.
    """


def _escape_unprintable() -> None:
    """A name a strict terminal cannot show is escaped, never a traceback."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError, io.UnsupportedOperation):
            stream.reconfigure(errors="backslashreplace")


def _set_levels(logger: logging.Logger, *, verbose: bool, quiet: bool) -> dict[str, int]:
    """Set the log level from -v and -q, and quiet Dask's own loggers without -v; returns their old levels."""
    logger.setLevel(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)
    if verbose:
        return {}
    # Dask's own log lines (a task's traceback, a worker's notice) only with -v.
    quieted = {name: logging.getLogger(name).level for name in ("distributed", "bokeh", "tornado")}
    for name in quieted:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    return quieted


def _library_warning(message: Any, category: type[Warning], filename: str, lineno: int, file: Any = None,
                     line: Any = None) -> None:
    """A library's warning, into urbangng's debugging log (shown with -v) instead of onto the terminal."""
    logging.getLogger("urbangng").debug("%s: %s (%s:%s)", category.__name__, message, filename, lineno)


def _signal_text(signum: int) -> str:
    name = signal.Signals(signum).name
    return "interrupted" if name == "SIGINT" else f"terminated by {name}"


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
