"""What every `duet` command shares: the parser class, the help format, and the argument types.

The types check a value where argparse reads it, so a bad one is reported as one line naming the
option (`duet eval: error: argument --seed: must be a non-negative integer, got '-1'`) and the
command exits 2 before any work starts.
"""

from __future__ import annotations

import argparse
import errno
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path

from duet_envs.errors import DuetError, DuetImportError, DuetValueError


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, whose usage errors are one line on stderr (exit status 2, as argparse's)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see `{self.prog} --help`)\n")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the descriptions' line breaks and appends each option's default to its help.

    A flag (no value) or an option whose default is None gets no "(default: ...)": a flag is off
    unless given, and an option that defaults to None says in its own help what it does then."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("%(default)" in text or "default:" in text or action.nargs == 0 or action.required
                or action.default in (None, argparse.SUPPRESS) or not action.option_strings):
            return text
        return f"{text} (default: %(default)s)"


def report_errors(command: Callable[[], int | None]) -> int:
    """Run `command()` and return its exit status: a DuetError is printed as one line,
    `duet: error: MESSAGE`, and gives 2; argparse's exits (2 for a usage error, 0 for --help and
    --version) become return values; every other exception propagates with its traceback."""
    try:
        return int(command() or 0)
    except DuetError as err:
        print(f"duet: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    except SystemExit as stop:
        return stop.code if isinstance(stop.code, int) else 0 if stop.code is None else 1
    except BrokenPipeError:
        # The reader of our output went away (`duet demos info ... | head`): stop quietly, as
        # Unix tools do, with stdout pointed nowhere so that Python's exit flush cannot fail.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as err:
        # A full disk or quota, or a file system that turned read-only: the user's to fix, so one
        # line; writes are atomic, so what was written before is whole.
        if err.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EROFS):
            raise
        where = f"{err.filename}: " if err.filename else ""
        print(f"duet: error: {where}{err.strerror or err}; files written before are whole (writes are atomic)",
              file=sys.stderr)
        return 2


def standalone_main(register: Callable, name: str, argv: list[str] | None) -> int:
    """`duet NAME ARGV...` for a module's own `main(argv)`, without the other commands."""
    parser = ArgumentParser(prog="duet")
    register(parser.add_subparsers(dest="command", required=True))
    argv = list(sys.argv[1:] if argv is None else argv)

    def command():
        args = parser.parse_args([name, *argv])
        return args.func(args)

    return report_errors(command)


def add_parser(subparsers, name: str, help: str, **kwargs) -> ArgumentParser:
    """A subcommand's parser with the shared help format; its description is `help` unless given."""
    kwargs.setdefault("description", help[:1].upper() + help[1:] + ".")
    return subparsers.add_parser(name, help=help, formatter_class=HelpFormatter, **kwargs)


def _int(value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {value!r}") from None


def _float(value: str) -> float:
    try:
        return float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {value!r}") from None


def non_negative_int(value: str) -> int:
    n = _int(value)
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {value!r}")
    return n


def positive_int(value: str) -> int:
    n = _int(value)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value!r}")
    return n


def positive_odd_int(value: str) -> int:
    n = _int(value)
    if n < 1 or n % 2 == 0:
        raise argparse.ArgumentTypeError(f"must be a positive odd integer, got {value!r}")
    return n


def non_negative_float(value: str) -> float:
    x = _float(value)
    if not x >= 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative number, got {value!r}")
    return x


def positive_float(value: str) -> float:
    x = _float(value)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {value!r}")
    return x


def task_name(value: str) -> str:
    """A registered task's name (any spelling canonical_task_name accepts), returned as given."""
    from duet_envs.registration import canonical_task_name

    try:
        canonical_task_name(value)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return value


def depth_filters(value: str) -> tuple[str, ...]:
    """A comma-separated list of the paper's depth filters (spatial, temporal, hole_filling), or
    "none"."""
    from duet_envs.human.pipeline.depth import FILTERS

    if value.strip().lower() == "none":
        return ()
    names = tuple(n.strip() for n in value.split(",") if n.strip())
    unknown = [n for n in names if n not in FILTERS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"expected some of {','.join(FILTERS)} (comma-separated) or none, got {value!r}")
    return names


def task_or_all(value: str) -> str:
    return value if value == "all" else task_name(value)


def _check_writable(value: str, directory: bool) -> None:
    """Before any work: the output can be written. Its nearest existing ancestor (the output
    itself, for an existing directory) must be a directory where a file can be created, so that
    a read-only file system, a missing permission or a file in the path is an error now, not
    after hours of work."""
    import tempfile

    path = Path(value).expanduser().absolute()
    probe = path if directory and path.is_dir() else path.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise argparse.ArgumentTypeError(f"{value}: {probe} is a file, not a directory")
    try:
        tempfile.TemporaryFile(dir=probe).close()
    except OSError as err:
        raise argparse.ArgumentTypeError(f"{value}: cannot write under {probe} ({err.strerror or err})") from None


def output_dir(value: str) -> str:
    """A directory to write into: an existing directory, or a path that does not exist yet; in
    both cases writable (`_check_writable`)."""
    if Path(value).exists() and not Path(value).is_dir():
        raise argparse.ArgumentTypeError(f"{value} exists and is not a directory; give a directory "
                                         "(it is created if missing)")
    _check_writable(value, directory=True)
    return value


def output_file(value: str) -> str:
    """A file to write: anything but an existing directory (an existing file needs --overwrite,
    checked by `check_overwrite`), in a writable place (`_check_writable`)."""
    if Path(value).is_dir():
        raise argparse.ArgumentTypeError(f"{value} is a directory; give a file name")
    _check_writable(value, directory=False)
    return value


def new_dir(value: str) -> str:
    """A directory that the command creates: it must not exist yet."""
    if Path(value).exists():
        raise argparse.ArgumentTypeError(f"{value} exists; give a new directory")
    return value


def existing_file(value: str) -> str:
    if not Path(value).is_file():
        raise argparse.ArgumentTypeError(f"{value}: no such file")
    return value


def check_overwrite(path: str, overwrite: bool) -> None:
    """Refuse to replace an existing `path` unless --overwrite was given."""
    if Path(path).exists() and not overwrite:
        raise DuetValueError(f"{path} exists; pass --overwrite to replace it")


def require_module(module: str, extra: str, what: str) -> None:
    """Raise DuetImportError unless `module` can be imported (`what` needs the extra `extra`)."""
    if importlib.util.find_spec(module) is None:
        raise DuetImportError(f"{what} needs {module}: pip install 'duet-envs[{extra}]'")


def check_policy_name(name: str) -> None:
    """What can be told about a policy name before it is built: that a lerobot:PATH exists."""
    if name.startswith("lerobot:") and not Path(name[len("lerobot:"):]).exists():
        raise DuetValueError(f"policy {name!r}: no lerobot checkpoint at {name[len('lerobot:'):]!r}")
