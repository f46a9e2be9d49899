"""The report's page (``analysis/page.py``): a figure's PNG drawn once, a page written from
figures drawn elsewhere without importing matplotlib or numpy, and figures drawn side by side
in forked children with the serial answer whatever a child does."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import threading
import time

from stewart_emulator.analysis.page import forked_map, png_bytes
from stewart_emulator.analysis.report import pyplot


def _figure():
    fig, ax = pyplot().subplots(figsize=(6, 3))
    ax.plot([0, 1, 2], [1, 3, 2], "o-", label="a line")
    ax.set_xlabel("x (s)")
    ax.set_ylabel("a long label (m/s²)")
    ax.legend(loc="best")
    fig.tight_layout()
    return fig


def _draws(fig) -> list:
    seen: list = []
    fig.canvas.mpl_connect("draw_event", lambda event: seen.append(event))
    return seen


def test_png_bytes_is_savefig_with_one_draw():
    """The same bytes as ``savefig``; after ``tight_layout`` savefig draws the figure twice
    (its placeholder layout engine), ``png_bytes`` once."""
    plt = pyplot()
    a, b = _figure(), _figure()
    seen_a, seen_b = _draws(a), _draws(b)
    buf = io.BytesIO()
    a.savefig(buf, format="png", dpi=110)
    assert len(seen_a) == 2  # matplotlib's behaviour this works around
    assert png_bytes(b, 110) == buf.getvalue()
    assert len(seen_b) == 1
    plt.close(a)
    plt.close(b)


def test_png_bytes_keeps_the_layout_under_a_users_autolayout_rc():
    """With ``figure.autolayout`` on in a user's rc as the figure is saved, dropping the
    placeholder must not install a tight layout engine that lays the figure out again (other
    bytes, more work)."""
    import matplotlib

    plt = pyplot()
    a = _figure()
    buf = io.BytesIO()
    a.savefig(buf, format="png", dpi=110)
    b = _figure()  # laid out by tight_layout: the placeholder engine
    seen = _draws(b)
    with matplotlib.rc_context({"figure.autolayout": True}):  # as png_bytes runs
        assert png_bytes(b, 110) == buf.getvalue()
    assert b.get_layout_engine() is None and len(seen) == 1
    plt.close(a)
    plt.close(b)


def test_a_page_from_drawn_figures_imports_nothing_heavy(tmp_path):
    code = ("import sys; from stewart_emulator.analysis.page import write_html; "
            f"p = write_html({str(tmp_path)!r}, 'a <title>', {{'trend_x': b'PNGDATA'}}, "
            "['<table></table>'], ['a note']); "
            "assert 'matplotlib' not in sys.modules and 'numpy' not in sys.modules, "
            "sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'matplotlib')); "
            "print(p)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    page = (tmp_path / "index.html").read_text()
    assert "a &lt;title&gt;" in page and "a note" in page
    assert (tmp_path / "trend_x.png").read_bytes() == b"PNGDATA"


def _figure_png(k: int) -> bytes:
    fig, ax = pyplot().subplots(figsize=(4, 2))
    ax.plot([0, 1, 2], [k, 3, 2 * k], "o-")
    ax.set_title(f"figure {k}")
    try:
        return png_bytes(fig)
    finally:
        pyplot().close(fig)


def test_forked_map_draws_in_children_the_serial_bytes():
    """Items after the first are drawn in children (their pids are not this process's),
    the figures byte for byte those drawn here one after another."""
    here = os.getpid()
    where = forked_map(lambda k: str(os.getpid()).encode(), range(3), children=2)
    assert where[0] == str(here).encode() and str(here).encode() not in where[1:]
    assert len(set(where)) == 3
    assert forked_map(_figure_png, [1, 2, 3]) == [_figure_png(k) for k in (1, 2, 3)]
    one = forked_map(lambda k: str(os.getpid()).encode(), range(4), children=1)
    assert one[0] == one[2] == one[3] == str(here).encode() != one[1]  # one child at most


def test_forked_map_does_here_what_a_child_could_not():
    """A child whose work raises, that is killed, or that never ends loses nothing: that
    item is done here (the stuck child killed); no fork to be had: all here; a thread
    running beside changes nothing."""
    here = os.getpid()

    def fails_in_a_child(k: int) -> bytes:
        if os.getpid() != here and k == 1:
            raise RuntimeError("only in the child")
        return f"{k}:{os.getpid()}".encode()

    def dies_in_a_child(k: int) -> bytes:
        if os.getpid() != here:
            os.kill(os.getpid(), signal.SIGKILL)
        return f"{k}".encode()

    def hangs_in_a_child(k: int) -> bytes:
        if os.getpid() != here:
            threading.Event().wait()
        return f"{k}".encode()

    def no_fork():
        raise OSError(11, "Resource temporarily unavailable")

    real_fork = os.fork
    os.fork = no_fork
    try:  # no process to be had: all here, no descriptor left open
        fds = len(os.listdir("/proc/self/fd"))
        assert forked_map(lambda k: str(os.getpid()).encode(), range(3)) == \
            [str(here).encode()] * 3
        assert len(os.listdir("/proc/self/fd")) == fds
    finally:
        os.fork = real_fork
    got = forked_map(fails_in_a_child, range(3))
    assert got[1] == f"1:{here}".encode() and got[2] != f"2:{here}".encode()
    assert forked_map(dies_in_a_child, range(3)) == [b"0", b"1", b"2"]
    stop = threading.Event()
    beside = threading.Thread(target=stop.wait)
    beside.start()
    try:
        t0 = time.monotonic()
        assert forked_map(hangs_in_a_child, range(3), wait_s=0.5) == [b"0", b"1", b"2"]
        assert time.monotonic() - t0 < 5.0
        where = forked_map(lambda k: str(os.getpid()).encode(), range(3))
        assert str(here).encode() not in where[1:]
    finally:
        stop.set()
        beside.join()
    assert _forks_of(here) == []  # the stuck child was killed and reaped


def _forks_of(pid: int) -> list[int]:
    """Children of ``pid`` that are forks of it (the same command line; a fork server or a
    subprocess another test left has its own)."""
    mine = open(f"/proc/{pid}/cmdline", "rb").read()
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            if int(stat[1]) == pid and open(f"/proc/{d}/cmdline", "rb").read() == mine:
                found.append(int(d))
        except OSError:
            continue
    return found
