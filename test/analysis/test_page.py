"""The report's page (``analysis/page.py``): a figure's PNG drawn once, and a page written from
figures drawn elsewhere without importing matplotlib or numpy."""

from __future__ import annotations

import io
import subprocess
import sys

from stewart_emulator.analysis.page import png_bytes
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
