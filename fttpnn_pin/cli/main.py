"""The ``fttpnn-pin`` command line: parses arguments and calls the library, nothing more.

Each subcommand lives in its own module, which provides ``configure_parser(parser)`` and
``run(args) -> int``. Exit codes: 0 success, 1 a check failed (e.g. ``validate`` found a
mismatch), 2 bad input, with one line on stderr and no traceback (``--debug``: a plugin
controller's own traceback before it, docs/your-controller.md), and 2 as well when the
machine runs out of memory, disk space or file descriptors (:mod:`fttpnn_pin.limits`);
130 after Ctrl-C, 143 after SIGTERM (:mod:`fttpnn_pin.cli.interrupt`).
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from .._version import __version__
from ..errors import FttpnnError
from ..limits import check_address_space, claim_blas_buffer, resource_error
from .interrupt import exit_on_interrupt

__all__ = ["command", "main"]

# name -> (module, one-line help); modules are imported only when their command runs,
# so `fttpnn-pin validate` does not pay for matplotlib or meshcat.
COMMANDS: dict[str, tuple[str, str]] = {
    "validate": ("fttpnn_pin.cli.validate", "check the analytic model (54)-(58) against a URDF"),
    "simulate": ("fttpnn_pin.cli.simulate", "run one controller on a scenario"),
    "compare": ("fttpnn_pin.cli.compare", "run every controller on one scenario, side by side"),
    "reproduce": (
        "fttpnn_pin.cli.reproduce",
        "regenerate the paper's Figures 3-11 and claims report",
    ),
    "replay": ("fttpnn_pin.cli.replay", "replay a saved run in meshcat, live or as one HTML file"),
    "scale": ("fttpnn_pin.cli.scale", "write a scenario for your arm: the paper's tuning scaled"),
    "study": ("fttpnn_pin.cli.study", "grids and Monte Carlo over scenario keys, local or Dask"),
    "export": ("fttpnn_pin.cli.export", "write a saved run's arrays as CSV or a MATLAB file"),
    "tune": ("fttpnn_pin.cli.tune", "tune a controller's keys with Optuna under constraints"),
}

_DEBUG = ("simulate", "compare")
"""Commands with ``--debug``: a plugin controller's traceback behind its one-line error."""
_JOBS = ("study", "reproduce", "tune")
"""Commands with ``--jobs``: fewer workers is a fix for too many open files."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser() -> tuple[_Parser, dict[str, _Parser]]:
    parser = _Parser(prog="fttpnn-pin", description="FTTP-NN workspace control on Pinocchio.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subparsers = {}
    for name, (_module, help_text) in COMMANDS.items():
        subparsers[name] = sub.add_parser(name, help=help_text, description=help_text)
    return parser, subparsers


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fttpnn-pin``; returns the process exit code.

    Ctrl-C at any moment (the heavy imports included: the package's root imports nothing
    heavy until used) prints one line and returns 130; a closed stdout pipe ends quietly.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    label = f"fttpnn-pin {command}" if command in COMMANDS else "fttpnn-pin"
    exit_on_interrupt(label)
    code = _main(argv, command, label)
    _end_past_plugin_threads(code)
    return code


def command() -> NoReturn:
    """The ``fttpnn-pin`` executable (and ``python -m fttpnn_pin``): :func:`main`, then
    the process's exit without the interpreter's teardown.

    The interpreter would spend 0.1-0.2 s after a study freeing every module and object one
    by one (Matplotlib's, Pinocchio's, the runs' records), which the operating system frees
    at once when the process ends (docs/controller.md, section 6). The exit keeps everything
    else the interpreter does: :func:`main` returns, non-daemon threads are waited for,
    every ``atexit`` handler registered during the command runs (Dask's, multiprocessing's,
    logging's, temporary folders'), then the standard streams are flushed and the process
    ends with main's code. A command that ends by an exception (a bug's traceback, a
    ``SystemExit`` from a signal handler) ends as Python ends it, teardown included.
    """
    ending: list[int] = []  # main's code, once it returned
    me = os.getpid()

    def leave() -> None:  # registered first, so it runs last of the handlers
        if ending and os.getpid() == me:  # not an exception's exit, nor a forked copy's
            _exit_now(ending[0])

    atexit.register(leave)
    ending.append(main())
    sys.exit(ending[0])


def _end_past_plugin_threads(code: int) -> None:
    """End the process now, with ``code``, if a plugin controller left non-daemon threads
    running (its output written and flushed; one warning line each): the interpreter's exit
    would wait for them forever."""
    plugins = sys.modules.get("fttpnn_pin.control.plugins")  # not imported: no plugin ran
    lines = plugins.plugin_threads() if plugins is not None else []
    if not lines:
        return
    for line in lines:
        print(f"warning: {line}", file=sys.stderr)
    _exit_now(code)


def _exit_now(code: int) -> NoReturn:
    """Flush the standard streams and end the process with ``code``, now."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing more to say
            stream.flush()
    os._exit(code)


def _main(argv: list[str], command: str | None, label: str) -> int:
    try:
        return _run(argv, command)
    except FttpnnError as exc:
        cause = exc.__cause__  # a plugin's own exception: its traceback is the user's to read
        hint = ""
        # by name: the command line imports no controller module to find its error class
        if cause is not None and command in _DEBUG and type(exc).__name__ == "PluginError":
            if "--debug" in argv:
                import traceback  # here: at the top it adds 4 ms before Ctrl-C is handled

                traceback.print_exception(cause, file=sys.stderr)
            else:
                hint = " (--debug shows its traceback)"
        print(f"{label}: error: {exc}{hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{label}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `fttpnn-pin validate | head`: the reader left, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except (MemoryError, OSError, ImportError) as exc:  # the machine's limits: one line
        error = resource_error(exc, "--html" if command == "replay" else "--out",
                               jobs=command in _JOBS)  # fmt: skip
        if error is None:  # any other: a bug's, its traceback is what there is to read
            raise
        print(f"{label}: error: {error}", file=sys.stderr)
        return 2


def _run(argv: list[str], command: str | None) -> int:
    parser, subparsers = _build_parser()
    if command in COMMANDS:
        check_address_space()  # before numpy loads (fttpnn_pin.limits)
        claim_blas_buffer()
        module = importlib.import_module(COMMANDS[command][0])
        module.configure_parser(subparsers[command], command)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors and --help: argparse has printed them
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return 2
    return int(module.run(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
