"""The ``ane`` command line: one console script, one subcommand per job.

Subcommands are modules with an ``add_parser(subparsers)`` function that registers an
``argparse`` parser whose ``func`` default takes the parsed arguments and returns an exit status.
``curiosity``'s own commands are built in; other packages (``vqa``) add theirs through the
``ane.commands`` entry-point group, so ``curiosity`` never imports them. Command modules import
only ``argparse`` at module level, so ``ane --help`` stays fast; heavy imports (torch, mujoco)
happen inside the command.

A command fails in one of two ways: the user's error (:mod:`curiosity.errors`, raised where the
input is checked) is one line and exit status 2; anything else is a bug, reported in one line
that names a temporary file holding its traceback, and exit status 1. ``ane --debug COMMAND``
lets both raise.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import tempfile
import traceback
from collections.abc import Sequence
from importlib.metadata import entry_points

from curiosity.errors import CommandError
from curiosity.stopping import interrupts, signal_of

BUILTIN_COMMANDS: dict[str, str] = {
    "answer": "curiosity.commands.answer",
    "bench": "curiosity.commands.bench",
    "train": "curiosity.commands.train",
    "evaluate": "curiosity.commands.evaluate",
    "sweep": "curiosity.commands.sweep",
    "report": "curiosity.commands.report",
    "reference": "curiosity.commands.reference",
}

USER_ERRORS: tuple[type[Exception], ...] = (CommandError,)
"""What every command, built in or registered by another package, reports as the user's error
(one line, exit status 2): the family of :mod:`curiosity.errors` (a held lock,
:class:`curiosity.io.lock.LockedError`, among them)."""


def _command_modules() -> dict[str, str]:
    modules = dict(BUILTIN_COMMANDS)
    try:
        for ep in entry_points(group="ane.commands"):
            modules.setdefault(ep.name, ep.value)
    except Exception:  # noqa: BLE001 - broken metadata must not break the built-in commands
        logging.getLogger(__name__).debug("could not read ane.commands entry points")
    return modules


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="ane",
        description="Ask & Explore: the CLEVR-Robot world, grounded questions and curiosity.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for _name, module_name in sorted(_command_modules().items()):
        module = importlib.import_module(module_name)
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ane`` console script.

    A user's error (:class:`~curiosity.errors.CommandError`, raised where the input is checked)
    is one line and exit status 2; any other exception is a bug: one line naming the file that
    holds its traceback, and exit status 1. ``--debug`` raises both.

    Returns:
        The exit status: 0 on success, 1 when some input failed (the command says which) or on
        an internal error, 2 on bad usage or a user-facing error, 128 + the signal when
        interrupted (130: SIGINT, 143: SIGTERM).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL's import-time chatter
    sys.unraisablehook = _log_unraisable
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with interrupts():  # SIGTERM (a scheduler's stop) is handled as Ctrl-C is
            return int(args.func(args) or 0)
    except KeyboardInterrupt as error:
        signum = signal_of(error)
        name = "" if signum == signal.SIGINT else f" ({signal.Signals(signum).name})"
        print(f"ane {args.command}: interrupted{name}", file=sys.stderr)
        return 128 + signum
    except USER_ERRORS as error:
        if args.debug:
            raise
        print(f"ane {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except Exception as error:  # noqa: BLE001 - a bug: one line, the traceback in a file
        if args.debug:
            raise
        where = _write_traceback(args.command, argv, error)
        print(
            f"ane {args.command}: internal error: {type(error).__name__}: {_one_line(error)} "
            f"(traceback in {where}; --debug raises it)",
            file=sys.stderr,
        )
        return 1


def _write_traceback(command: str, argv: Sequence[str] | None, error: BaseException) -> str:
    """Write the command line and the error's traceback to a new temporary file; its path (or,
    where no file can be written, where else the traceback went)."""
    given = list(sys.argv[1:] if argv is None else argv)
    text = f"ane {' '.join(given)}\n" + "".join(traceback.format_exception(error))
    try:
        fd, path = tempfile.mkstemp(prefix=f"ane-{command}-", suffix=".traceback.txt")
        with os.fdopen(fd, "w") as f:
            f.write(text)
    except OSError as write_error:  # e.g. no writable temporary directory: to the log
        logging.getLogger("ane").error("no file for the traceback (%s):\n%s", write_error, text)
        return "the log above"
    return path


def _log_unraisable(unraisable: sys.UnraisableHookArgs) -> None:
    """Errors in finalisers (e.g. h5py flushing a file after a failed write) go to the debug
    log, not to the terminal as tracebacks; the command still reports the real error."""
    logging.getLogger("ane").debug(
        "ignored in %r: %s", unraisable.object, unraisable.exc_value, exc_info=False
    )


def _one_line(error: BaseException) -> str:
    text = str(error) or type(error).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
