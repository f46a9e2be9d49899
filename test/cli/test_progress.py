"""The CLI progress helper: a live line on a terminal, plain lines in a log."""

from __future__ import annotations

import io

from stewart_emulator.cli.progress import Progress, is_live, print_next


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_when_not_a_terminal():
    buf, clock = io.StringIO(), _Clock()
    assert not is_live(buf)
    p = Progress("characterize", total=4, stream=buf, clock=clock)
    for i, dof in enumerate(("surge", "sway", "heave", "roll")):
        clock.t = 3.0 * (i + 1)
        p.step(note=dof)
    p.finish("4 DOF")
    text = buf.getvalue()
    assert "\r" not in text  # a log gets whole lines only
    lines = text.splitlines()
    assert lines[0] == "characterize: 1/4 surge (3.0 s)"
    assert lines[-1] == "characterize: 4 DOF (12 s)"
    assert len(lines) == 5


def test_plain_lines_are_thinned_for_fine_fractions():
    buf = io.StringIO()
    p = Progress("running", total=1.0, stream=buf, every=0.1, clock=_Clock())
    for k in range(1001):
        p.fraction(k / 1000)
    lines = buf.getvalue().splitlines()
    assert 10 <= len(lines) <= 12  # every 10 %, not a thousand lines
    assert lines[-1].startswith("running: 100%")


def test_live_line_on_a_terminal_and_messages_do_not_splice_it():
    buf = _Tty()
    p = Progress("table5", total=2, stream=buf, clock=_Clock())
    assert p.live
    p.step(note="SRS, tau 0 ms")
    p.message("a node says hello")
    p.step(note="SRS, tau 35 ms")
    p.finish("done")
    text = buf.getvalue()
    assert text.startswith("\rtable5: 1/2 SRS, tau 0 ms")
    # the message is on a line of its own: the live line was blanked before it
    assert "\r" + " " * len("table5: 1/2 SRS, tau 0 ms (0.0 s)") + "\ra node says hello\n" in text
    assert text.endswith("table5: done (0.0 s)\n")


def test_print_next():
    buf = io.StringIO()
    print_next(["stewart-emulator analyse out/bag --dof heave"], stream=buf)
    assert buf.getvalue() == "next: stewart-emulator analyse out/bag --dof heave\n"
