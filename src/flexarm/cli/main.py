"""The ``flexarm`` command: a thin layer over the library.

``main(argv) -> int``. Every user mistake (a bad arm file, a bad option, a request the model
cannot answer) prints ONE line ``flexarm: ...`` on stderr and returns 2; ``--help`` returns 0. A
bug in flexarm still shows its traceback. Each command lives in its own module of this folder
and registers itself; an error that names a library parameter is shown with the flag the user
typed (:mod:`flexarm.cli.flags`).
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib import import_module
from typing import Callable, Sequence

from flexarm import __version__
from flexarm.cli.flags import as_flag
from flexarm.cli.text import FORMATTER, Parser, UsageError
from flexarm.errors import FlexarmError, OptionError

__all__ = ["main", "run", "build_parser", "docs_pointer"]

COMMANDS = ("check", "beam", "simulate", "modes", "workspace", "superpose", "sweep", "reproduce",
            "codegen", "demo", "warmup", "docs")
"""The command modules (``flexarm.cli.NAME``), in the order of ``flexarm --help``; each has
``register(add, arm_args)`` and registers at least the command of its own name."""

_MAIN_EPILOG = """\
examples:
  flexarm examples                          list the bundled arms (the seed papers' arms)
  flexarm check damaren1998                 validate an arm and print its summary
  flexarm check my_arm.toml --json          the same as JSON
  flexarm beam bascetta_prototype --link 1  one link as a cantilever: frequencies, sag
  flexarm modes damaren1998 --theta 0,90deg  vibration modes of the whole arm
  flexarm simulate damaren1998 --trajectory cycloidal --to 90,90deg --duration 5 --t-end 10
                                            simulate a manoeuvre (see flexarm simulate --help)
  flexarm demo --out demo-output            the tour: summaries and plots of the Damaren arm
  flexarm docs arm-file                     print a documentation page (flexarm docs: the list)

An ARM is a TOML file (keys: flexarm docs arm-file) or the name of a bundled arm.
Errors print one line and exit with status 2.
"""


def docs_pointer(topics: Sequence[str]) -> str:
    """The line of a command's --help that names its documentation pages."""
    return "Documentation: " + "; ".join(f"flexarm docs {t}" for t in topics) + "\n"


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``flexarm`` argument parser: every module of COMMANDS adds its subcommands; given the
    name of one of them as ``command``, only that module (start-up: ``flexarm simulate`` does
    not import the other commands' modules)."""
    parser = Parser(prog="flexarm", formatter_class=FORMATTER,
                     description="Flexible-link planar robot arms: check arm files, analyse links, and more.",
                     epilog=_MAIN_EPILOG)
    parser.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    commands: list[str] = []

    def add(name: str, help_text: str, epilog: str, func: Callable,
            docs: Sequence[str] = ()) -> argparse.ArgumentParser:
        """A subcommand; its --help ends with the shipped pages ``docs`` (``flexarm docs TOPIC``)."""
        if docs:
            epilog = epilog.rstrip("\n") + "\n\n" + docs_pointer(docs)
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=epilog, formatter_class=FORMATTER)
        p.set_defaults(func=func)
        commands.append(name)
        return p

    def arm_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("arm", nargs="?", metavar="ARM",
                       help="arm file (TOML) or a bundled arm's name, e.g. damaren1998")
        p.add_argument("--example", metavar="NAME", help="use the bundled arm NAME (see 'flexarm examples')")

    for name in (command,) if command in COMMANDS else COMMANDS:
        import_module(f"flexarm.cli.{name}").register(add, arm_args)
    parser._flexarm_commands = commands  # type: ignore[attr-defined]
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``flexarm`` command; returns the exit status (0 ok, 2 user error)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv else None)
    try:
        args = parser.parse_args(argv)
        if getattr(args, "command", None) is None:
            raise UsageError("a command is required: " + ", ".join(parser._flexarm_commands)  # type: ignore[attr-defined]
                             + " (see 'flexarm --help')")
        return int(args.func(args) or 0)
    except FlexarmError as exc:
        if isinstance(exc, OptionError):
            exc = as_flag(exc)
        sys.stderr.write(f"flexarm: {exc.one_line()}\n")
        return exc.exit_status
    except SystemExit as exc:   # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    except BrokenPipeError:     # e.g. flexarm check x | head -1
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except KeyboardInterrupt:
        sys.stderr.write("flexarm: interrupted\n")
        return 130


def run() -> None:
    """The ``flexarm`` program (the console script): :func:`main` on the command line, then the
    process ends without tearing the interpreter down.

    Python's own shutdown frees every module and object one by one: after a warm ``flexarm
    simulate`` that is about 0.25 s of CPU (Numba's and LLVM's objects), a quarter of the whole
    process. The exit handlers still run and the output is flushed; with threads other than this
    one still running (their shutdown is Python's to order), it exits the ordinary way."""
    status = main()
    threading = sys.modules.get("threading")   # not imported: no thread was started through it
    if threading is not None and threading.active_count() > 1:
        sys.exit(status)
    import atexit

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed pipe or stream: nothing more to say
            pass
    os._exit(status)


if __name__ == "__main__":  # pragma: no cover
    run()
