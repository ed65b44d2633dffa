"""The errors a user can act on: each says in one line which file, key or flag is wrong and what was expected.

`ptm` (the CLI) prints these as one line and exits with status 2; any other exception is a bug and keeps
its traceback. They also subclass the built-in type a caller would expect (a bad value is a ValueError,
a missing file a FileNotFoundError).
"""


class PtmError(Exception):
    """An error in what the user gave or has (input, files, state), not in the code."""


class InputError(PtmError, ValueError):
    """A value that cannot be used: a flag, a setting, a file's content."""


class MissingFile(PtmError, FileNotFoundError):
    """A file the run needs is not there."""
