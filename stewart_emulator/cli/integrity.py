"""What every command that reads a bag says about a bag whose file ends early.

A bag cut off mid-record (a recorder killed mid-write, a copy that stopped, a full disk) is
read to its last whole message (:mod:`stewart_emulator.io.truncation`); the command then
prints one line on stderr -- which file, how much was read, how much is missing if that can
be known, and that ``bag recover`` writes a whole copy -- and carries the same account in its
JSON (``"truncated"``) and its report.  ``--strict`` refuses such a bag: exit 2, that line as
the error.
"""

from __future__ import annotations

import argparse
import sys

STRICT_HELP = ("refuse a bag whose file ends before its recording did (cut off mid-record, "
               "no footer): exit 2; by default it is read to its last whole message with a "
               "warning")


def add_strict_option(p: argparse.ArgumentParser) -> None:
    """``--strict``."""
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)


def announce(truncation, strict: bool = False) -> None:
    """Refuse a cut bag (``strict``: :class:`~stewart_emulator.io.truncation.
    TruncatedBagError`) or print its one-line warning on stderr; nothing for a whole bag."""
    from stewart_emulator.io.truncation import check_strict

    if truncation is None:
        return
    check_strict(truncation, strict)
    print(f"warning: {truncation.text()}", file=sys.stderr)


def truncation_json(truncation) -> dict | None:
    """``Truncation.to_json()``, or None for a whole bag."""
    return None if truncation is None else truncation.to_json()
