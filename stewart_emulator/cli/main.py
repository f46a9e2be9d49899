"""``stewart-emulator``: the user CLI.  Each subcommand is a module ``cli/<name>.py`` with
``COMMAND``, ``HELP``, ``configure(parser)`` and ``run(args) -> int``.

Exit codes: 0 success, 2 bad input (one line on stderr, never a traceback), 1 internal error.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import importlib.util
import sys
import traceback

from stewart_emulator import __version__
from stewart_emulator.errors import StewartError

#: Subcommand modules in help order (a module not present in this build is skipped).
COMMANDS = ("demo", "run", "analyse", "characterize", "compare", "diagnose", "compensate",
            "table5", "figures", "bag", "bench", "campaign", "omct", "fly", "cues", "cueing")


class _HelpFormatter(argparse.HelpFormatter):
    """Help formatter that never crashes on a stray ``%`` in a help text.

    argparse expands ``%(default)s``-style fields in every help string with the ``%`` operator, so
    an unescaped ``95%`` raises ``TypeError`` when the help is printed.  Texts are escaped where
    they are registered (:func:`escape_help`); this is the safety net for any that are not: the
    text is then shown as written.
    """

    def _expand_help(self, action: argparse.Action) -> str:
        try:
            return super()._expand_help(action)
        except (TypeError, ValueError, KeyError):
            return self._get_help_string(action) or ""


def escape_help(text: str) -> str:
    """``text`` with every ``%`` that does not start a ``%(name)`` field doubled, for argparse.

    Parameters
    ----------
    text : str
        A help text as written by a person ("describing functions with 95% intervals").

    Returns
    -------
    str
        The same text, safe for argparse's ``%`` expansion; ``%(prog)s`` and ``%%`` are kept.
    """
    out = []
    i = 0
    while i < len(text):
        if text[i] == "%":
            nxt = text[i + 1:i + 2]
            if nxt == "(":
                out.append("%")
            elif nxt == "%":
                out.append("%%")
                i += 1
            else:
                out.append("%%")
        else:
            out.append(text[i])
        i += 1
    return "".join(out)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The CLI's parser: every command's, or ``only`` that one's (its module alone imported)."""
    parser = _Parser(prog="stewart-emulator", description="Emulate the MPI Stewart platform on "
                     "a larger motion system; analyse and diagnose platform models.",
                     epilog="Run 'stewart-emulator COMMAND --help' for a command's options; "
                     "'stewart-emulator run' records the shipped default scenario.",
                     formatter_class=_HelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser,
                                title="commands")
    for name in COMMANDS:
        if only is not None and name != only:
            continue
        modname = f"stewart_emulator.cli.{name}"
        if importlib.util.find_spec(modname) is None:
            continue
        mod = importlib.import_module(modname)
        # help= is always %-expanded; description= only when it holds a %(prog) field
        p = sub.add_parser(mod.COMMAND, help=escape_help(mod.HELP),
                           description=escape_help(mod.HELP) if "%(" in mod.HELP else mod.HELP,
                           formatter_class=_HelpFormatter)
        mod.configure(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # a command imports its own module only: the others' imports are no part of its start
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:  # no command: the overview, on stdout, not an error
        parser.print_help()
        return 0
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


def entry() -> int:
    """The console script: :func:`main`, then the cyclic garbage collector frozen -- the
    process ends next, and its last collection would only walk every object left to free
    memory the exit frees anyway (0.15 s of a campaign's 0.17 s teardown, measured)."""
    rc = main()
    gc.freeze()
    return rc


if __name__ == "__main__":
    raise SystemExit(entry())
