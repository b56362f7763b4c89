"""The ``lenssim`` command: ``main(argv) -> int``, a thin layer over the Python API.

Each sub-command lives in ``lenssim/commands/<name>.py`` and exposes
``add_parser(subparsers)``, which registers its parser and sets ``func(args) -> int``.
Bad input raises :class:`lenssim.errors.UserError`; it is printed as one line and the
exit status is 2, with no traceback. An output the system refused (a full disk, a read-only
file system: :class:`lenssim.errors.OutputError`, or any other ``OSError``) is one line
``<path>: <reason>`` and exit status 1.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from lenssim import __version__
from lenssim.errors import UserError

#: Sub-command modules, in the order ``lenssim --help`` lists them.
COMMAND_MODULES = [
    "lenssim.commands.render",
    "lenssim.commands.doctor",
    "lenssim.commands.sensor",
    "lenssim.commands.batch",
    "lenssim.commands.calib",
    "lenssim.commands.dof",
    "lenssim.commands.dolly",
    "lenssim.commands.sequence",
    "lenssim.commands.lens",
    "lenssim.commands.schema",
]


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr, exit status 2:
    ``lenssim <command>: error: <what> (see lenssim <command> --help)``, like every other
    bad input (argparse's own two lines, usage then error, are reduced to the error).
    Sub-command parsers inherit the class (``add_subparsers`` uses the parent's type)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)  # `--sp 4` is an unknown flag, not --spp (or --spectral)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="lenssim",
        description="Physically based pinhole / thin-lens camera simulator (Mitsuba 3).",
    )
    parser.add_argument("--version", action="version", version=f"lenssim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return int(args.func(args) or 0)
    except UserError as err:
        print(f"lenssim: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("lenssim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `lenssim batch --dry-run ... | head`: the reader left; stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's final flush does not fail again
        return 141  # 128 + SIGPIPE, as a shell reports it
    except OSError as err:  # the system refused something no writer named (each writer names its path)
        where = f"{err.filename}: " if err.filename else ""
        print(f"lenssim: error: {where}{err.strerror or err}", file=sys.stderr)
        return 1


def _ignore_late_signals() -> None:
    """The command has finished (its files are whole, its status decided): a Ctrl-C or SIGTERM
    that arrives while the interpreter joins its threads and unloads Dr.Jit, Mitsuba and OpenEXR
    is ignored, so the process ends with the command's status, not killed with the signal's
    (−2, −15). Python restores the default action of the signals it handles when it finalises;
    an ignored signal stays ignored. SIGKILL still ends a process that would not exit."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)


def _leave_interrupted(code: int) -> None:
    """End an interrupted command (status 130) at once, without the interpreter's teardown. Its
    cleanup has run (every ``finally``: the writer aborted, temporary files removed, pools and
    clusters closed), but the interrupt may have left Dr.Jit or Mitsuba mid-call, and tearing
    them down then went wrong in about one interrupted batch in ten here (SIGINT and SIGTERM
    during the first frame): a fatal "the GIL is released" abort, or an exit by SIGINT (−2)
    instead of 130. Streams are flushed first."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def entry() -> None:
    code = main()
    _ignore_late_signals()
    if code == 130:
        _leave_interrupted(code)
    sys.exit(code)
