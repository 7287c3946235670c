"""The user-facing errors: what a user did wrong (a bad argument, a missing or malformed file), as
against a bug.

The `duet` command line prints a `DuetError`'s message as one line and exits 2; every other
exception keeps its traceback, so that a bug (in duet_envs, or in a user's policy) shows its file
and line. Each error class of the package that reports bad input subclasses `DuetError` beside
its standard base (`ValueError`, ...), so that Python callers' `except ValueError` still works.
"""

from __future__ import annotations

import numbers

from gymnasium.error import ResetNeeded


class DuetError(Exception):
    """A user-facing error: the CLI prints its message as one line and exits 2; everything else
    keeps its traceback."""


class DuetValueError(DuetError, ValueError):
    """A bad argument (an unknown name, a value out of range, an unimportable import string)."""


class DuetTypeError(DuetError, TypeError):
    """An object of the wrong kind where the user names one (a policy without `reset` and `__call__`)."""


class DuetImportError(DuetError, ImportError):
    """An optional dependency (one of the package's extras) that is not installed; the message
    says what to install."""


class DatasetError(DuetError, ValueError):
    """A dataset file that is missing, corrupt, of another format, or does not match."""


class DuetResetNeeded(DuetError, ResetNeeded):
    """A step where the API needs a reset first: before the first `reset`, or after the episode
    ended (terminated or truncated)."""


def is_whole_number(value) -> bool:
    """An int (Python's or numpy's) that is not a bool: what input checks accept as a count, a
    size or a seed (a bool is an int in Python, and True is no seed)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)  # numpy's bool_ is no Integral
