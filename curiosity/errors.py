"""The errors of a user, which the command line reports as one line (exit status 2).

Anything else that reaches ``ane`` is a bug: one line naming the file that holds its traceback
(exit status 1; :mod:`curiosity.cli`). So these are raised where the input is checked, with a
message that says what was wrong with it. Each is also the built-in error a library caller
expects (a ``ValueError`` for a bad value, a ``FileNotFoundError`` for a missing file, ...), so
code that catches those keeps working.
"""


class CommandError(Exception):
    """A user-facing failure of a command: bad input, a failed worker, a refused overwrite."""


class InputError(CommandError, ValueError):
    """A value given to a command fails a check: a flag, a config field, a file's content."""


class NoSuchFileError(CommandError, FileNotFoundError):
    """A file or directory that a command needs is not there (or is not what it must be)."""


class AlreadyExistsError(CommandError, FileExistsError):
    """An output that a command would replace exists, and replacing it was not asked for."""


class NotAFileError(CommandError, IsADirectoryError):
    """An output path names a directory where a file is written."""


class NoDirectoryError(CommandError, NotADirectoryError):
    """The directory of an output cannot be made (a file in the way, no permission)."""


class NoRoomError(CommandError, OSError):
    """The disk (or the process's file-size limit) cannot take a write."""
