"""``mubot`` command line: one sub-command per job; bad input → one line on stderr, exit 2."""

from __future__ import annotations

import argparse
import errno
import os
import re
import sys
from collections.abc import Sequence

from ..errors import ConfigError, DivergenceError

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # what reads as a negative number, not an option: argparse's own pattern misses
        # exponents (``--reward -5e-05`` would be an unknown option -5e-05) and lists of numbers
        # (``mubot track --window -3,0``)
        num = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
        self._negative_number_matcher = re.compile(rf"^-{num}(,-?{num})*$")

    def error(self, message: str) -> None:  # one line, exit 2 (argparse prints usage too)
        self.exit(2, f"mubot: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from . import commands

    parser = _Parser(prog="mubot", description="Simulate and train the MUBot swimming robot.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for name, (register, _run) in commands.COMMANDS.items():
        register(sub.add_parser(name, help=commands.HELP[name], description=commands.HELP[name]))
    return parser


def _tolerant_streams() -> None:
    """Characters the terminal's encoding lacks (the ° of ``mubot robots`` under an ASCII locale)
    are escaped, not an exception."""
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")


def _silence_stdout(stream=None) -> None:
    """The reader of stdout went away (``mubot cpg | head -3``) or it cannot take more
    (``> /dev/full``): send the rest to /dev/null, so that not even the interpreter's last flush
    complains."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, (stream or sys.stdout).fileno())
    except (OSError, ValueError, AttributeError):  # no real file descriptor (tests capture stdout)
        pass


class _BestEffort:
    """stderr that cannot be written (``2>/dev/full``): progress and messages are lost, not the
    command (its exit status still says how it ended)."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except OSError:
            _silence_stdout(self._stream)
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError:
            _silence_stdout(self._stream)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


class _NamedStdout:
    """stdout whose write failures name it (``> /dev/full``: "stdout: No space left on device")."""

    def __init__(self, stream):
        self._stream = stream

    def _named(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, "stdout") from None

    def write(self, text: str) -> int:
        return self._named(self._stream.write, text)

    def flush(self) -> None:
        self._named(self._stream.flush)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


#: failures of where an output goes (a full disk, a read-only mount, a quota), not of mubot
_WHERE = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG, errno.EIO, errno.EACCES, errno.EPERM)


def _flush_stdout(command: str) -> int:
    """Flush stdout now, so that a stdout that cannot take it is one line and exit 2."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
    except OSError as exc:
        _silence_stdout()
        sys.stderr.write(f"mubot {command}: error: stdout: {exc.strerror or exc}\n")
        return 2
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command (``argv``: its arguments, default the process's) and return its exit status."""
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _NamedStdout(out), _BestEffort(err)
    try:
        return _main(argv)
    except OSError as exc:  # --help, --version to a stdout that cannot take them
        if exc.filename != "stdout":
            raise
        _silence_stdout(out)
        sys.stderr.write(f"mubot: error: stdout: {exc.strerror or exc}\n")
        return 2
    finally:
        sys.stdout, sys.stderr = out, err


def _main(argv: Sequence[str] | None) -> int:
    from . import commands

    _tolerant_streams()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2), already printed
        return int(exc.code or 0)
    if args.version:
        from ..version import __version__

        print(__version__)
        return 0
    if not args.command:
        parser.print_help()
        return 2
    try:
        status = int(commands.COMMANDS[args.command][1](args) or 0)
        return _flush_stdout(args.command) or status
    except ConfigError as exc:
        sys.stderr.write(f"mubot {args.command}: error: {exc}\n")
        return 2
    except DivergenceError as exc:
        sys.stderr.write(f"mubot {args.command}: {exc}\n")
        return 1
    except BrokenPipeError:
        _silence_stdout()
        return 0
    except OSError as exc:
        if exc.filename is None and exc.errno not in _WHERE:  # neither a file named nor a place: a real failure
            raise
        if exc.filename == "stdout":
            _silence_stdout()
        where = f"{exc.filename}: " if exc.filename is not None else "writing the output: "
        sys.stderr.write(f"mubot {args.command}: error: {where}{exc.strerror or exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"mubot {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
