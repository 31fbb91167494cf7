"""Errors that the command line reports as one line (exit status 2) instead of a traceback."""


class CommandError(Exception):
    """A user-facing failure of a command: bad input, a failed worker, a refused overwrite."""
