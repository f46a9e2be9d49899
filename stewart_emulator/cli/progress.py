"""Progress for long CLI commands, suited to where it goes.

On a terminal (``stream.isatty()``) one live line is redrawn with a carriage return; anywhere
else (a log file, a pipe, CI) plain lines are written, at most one per ``every`` of progress, so a
log holds readable lines that other messages cannot splice.  Everything goes to ``stderr`` by
default, so that stdout keeps only a command's result (a path, a table).

Use::

    with Progress("characterize", total=6) as prog:
        for dof in dofs:
            ...
            prog.step(note=dof)          # "characterize: 1/6 heave (3 s)"

    prog = Progress("running", total=1.0)   # a fraction callback, as run_scenario wants
    run_scenario(..., progress=prog.fraction)
    prog.finish("recorded out/bag")

    print_next(["stewart-emulator analyse out/bag --dof heave --report out/report_heave"])
"""

from __future__ import annotations

import sys
import time
from typing import Callable, Iterable, TextIO


def is_live(stream: TextIO) -> bool:
    """True when ``stream`` is an interactive terminal (a live line may be redrawn there)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or a plain object
        return False


class Progress:
    """A progress report: live line on a terminal, plain lines otherwise.

    Parameters
    ----------
    label : str
        What is running ("characterize", "table5", "running").
    total : float, optional
        The amount of work (steps, or 1.0 for a fraction); None: unknown (counts only).
    stream : text stream, optional
        Where to write (default ``sys.stderr``, looked up when the object is made).
    live : bool, optional
        Force the live (carriage-return) or the plain form; default: ``is_live(stream)``.
    every : float
        Plain form only: write a line when progress has grown by at least this fraction of
        ``total`` since the last line (default 0.1) -- every step when steps are coarser.
    clock : callable, optional
        Monotonic clock in seconds (default ``time.monotonic``); a test passes its own.
    """

    def __init__(self, label: str, total: float | None = None, stream: TextIO | None = None,
                 live: bool | None = None, every: float = 0.1,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.label = label
        self.total = total
        self.stream = sys.stderr if stream is None else stream
        self.live = is_live(self.stream) if live is None else bool(live)
        self.every = float(every)
        self._clock = clock
        self._t0 = clock()
        self._done = 0.0
        self._last_plain = None  # progress at the last plain line
        self._width = 0  # length of the live line drawn (to blank it)
        self._open = False  # a live line is on screen without its newline

    # --- reporting ---------------------------------------------------------------------------

    def update(self, done: float, note: str = "") -> None:
        """Progress is ``done`` (in units of ``total``); ``note`` says what is being done."""
        self._done = float(done)
        if self.live:
            self._draw(self._text(note))
        elif self._plain_due():
            self._last_plain = self._done
            self._line(self._text(note))

    def step(self, n: float = 1.0, note: str = "") -> None:
        """``n`` more units done."""
        self.update(self._done + n, note)

    def fraction(self, frac: float) -> None:
        """Callback form: progress as a fraction in [0, 1] of ``total`` (or of 1)."""
        self.update(float(frac) * (self.total if self.total else 1.0))

    def message(self, text: str) -> None:
        """A line of its own (a result, a warning) that does not break the live line."""
        self._clear()
        self._line(text)

    def finish(self, note: str = "done") -> None:
        """The closing line: ``label: note (elapsed)``; ends a live line."""
        self._clear()
        self._line(f"{self.label}: {note} ({self._elapsed()})")

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.finish()
        else:
            self._clear()

    # --- helpers -----------------------------------------------------------------------------

    def _elapsed(self) -> str:
        s = self._clock() - self._t0
        return f"{s:.0f} s" if s >= 10 else f"{s:.1f} s"

    def _text(self, note: str) -> str:
        if self.total and self.total != 1.0:
            where = f"{self._done:g}/{self.total:g}"
        elif self.total:
            where = f"{100 * self._done / self.total:3.0f}%"
        else:
            where = f"{self._done:g}"
        return f"{self.label}: {where}{' ' + note if note else ''} ({self._elapsed()})"

    def _plain_due(self) -> bool:
        if self._last_plain is None or not self.total:
            return True
        grown = (self._done - self._last_plain) / self.total
        return grown >= self.every - 1e-12 or self._done >= self.total

    def _draw(self, text: str) -> None:
        pad = " " * max(0, self._width - len(text))
        self.stream.write("\r" + text + pad)
        self.stream.flush()
        self._width = len(text)
        self._open = True

    def _clear(self) -> None:
        if self._open:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
            self._open = False
            self._width = 0

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()


def print_next(commands: Iterable[str], stream: TextIO | None = None,
               why: str = "next") -> None:
    """Tell the user what to run next: ``next: <command>`` lines, on stderr by default."""
    out = sys.stderr if stream is None else stream
    for cmd in commands:
        out.write(f"{why}: {cmd}\n")
    out.flush()
