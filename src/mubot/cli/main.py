"""``mubot`` command line: one sub-command per job; bad input → one line on stderr, exit 2."""

from __future__ import annotations

import argparse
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


def _silence_stdout() -> None:
    """The reader of stdout went away (``mubot cpg | head -3``): send the rest to /dev/null, so
    that not even the interpreter's last flush complains."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real file descriptor (tests capture stdout)
        pass


def main(argv: Sequence[str] | None = None) -> int:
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
        return int(commands.COMMANDS[args.command][1](args) or 0)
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
        if exc.filename is None:  # not a file the user named: a real failure, shown in full
            raise
        sys.stderr.write(f"mubot {args.command}: error: {exc.filename}: {exc.strerror or exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"mubot {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
