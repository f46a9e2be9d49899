"""``stewart-emulator``: the user CLI.  Each subcommand is a module ``cli/<name>.py`` with
``COMMAND``, ``HELP``, ``configure(parser)`` and ``run(args) -> int``.

Exit codes: 0 success, 2 bad input (one line on stderr, never a traceback), 1 internal error.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
import traceback

from stewart_emulator import __version__
from stewart_emulator.errors import StewartError

#: Subcommand modules in help order (a module not present in this build is skipped).
COMMANDS = ("demo", "run", "analyse", "characterize", "compare", "diagnose", "table5",
            "figures", "bench")


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="stewart-emulator", description="Emulate the MPI Stewart platform on "
                     "a larger motion system; analyse and diagnose platform models.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        modname = f"stewart_emulator.cli.{name}"
        if importlib.util.find_spec(modname) is None:
            continue
        mod = importlib.import_module(modname)
        p = sub.add_parser(mod.COMMAND, help=mod.HELP, description=mod.HELP)
        mod.configure(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except StewartError as exc:
        print(f"stewart-emulator {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output or input path the user gave: unwritable, missing dir
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"stewart-emulator {args.command}: error: cannot access{where}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception:  # an internal error: say so plainly, with the traceback for a report
        traceback.print_exc()
        print(f"stewart-emulator {args.command}: internal error (a bug: please report the "
              "traceback above)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
