"""A report's page: self-contained HTML (tables, PNG figures embedded and beside it), a
figure's PNG bytes, figures drawn side by side (:func:`forked_map`).  Standard library only --
no numpy, no matplotlib -- so a process that writes a page from figures drawn elsewhere (the
campaign's) imports nothing heavy for it."""

from __future__ import annotations

import base64
import html
import io
import os
import select
import signal
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, imported on the first figure: work that
    draws nothing (a campaign's per-recording analysis, ``--json`` only, a report already up
    to date) does not pay its 0.3 s import.  Here, in a module that imports nothing of the
    analysis, so that the campaign's command can import it early without scipy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: Resolution of a report's figures (dots per inch).
PNG_DPI = 110


def png_bytes(fig, dpi: float = PNG_DPI) -> bytes:
    """``fig`` as PNG bytes at ``dpi``, the figure left open (without the placeholder below).

    A figure laid out by ``tight_layout()`` keeps a placeholder layout engine, for which
    ``savefig`` draws the whole figure once more before it renders (no pixel of it changes:
    the layout was done).  It is dropped first: the same bytes, in about two thirds of the
    time (a campaign's trend: 0.16-0.24 s -> 0.12 s to save)."""
    import matplotlib
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    buf = io.BytesIO()
    # laid out already: a user's rc asking for automatic layout must not lay it out again
    with matplotlib.rc_context({"figure.autolayout": False,
                                "figure.constrained_layout.use": False}):
        if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
            fig.set_layout_engine(None)
        fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def forked_map(fn: Callable[[Any], bytes], items: Sequence, children: int | None = None,
               wait_s: float | None = None) -> list[bytes]:
    """``[fn(item) for item in items]``, computed side by side: the items after the first
    each in a child forked from this process (at most ``children``, default one per CPU),
    the first and any beyond those here, meanwhile.  For figures: the children have
    everything imported already and need nothing sent but the item.

    ``fn`` returns bytes (a figure's PNG).  Where a child does not answer -- it fails, dies,
    or is still at it ``wait_s`` after this process did its own items (default 5 s plus ten
    times what they took: a child stuck on a lock another thread held at the fork is killed)
    -- that item is done here: the answer is always the serial one.  No ``os.fork`` (or
    macOS, where a forked process must not use most system frameworks): all here."""
    items = list(items)
    children = (os.cpu_count() or 1) if children is None else children
    if len(items) < 2 or children < 1 or not hasattr(os, "fork") or sys.platform == "darwin":
        return [fn(item) for item in items]
    forks = []
    for k in range(1, min(len(items), children + 1)):
        try:
            forks.append((k, *_fork_one(fn, items[k])))
        except OSError:  # no process to be had (a limit, memory): the rest are done here
            break
    forked = {k for k, _pid, _fd in forks}
    t0 = time.monotonic()
    out = {k: fn(item) for k, item in enumerate(items) if k not in forked}
    deadline = time.monotonic() + (5.0 + 10.0 * (time.monotonic() - t0) if wait_s is None
                                   else wait_s)
    for k, pid, fd in forks:
        out[k] = _collect(pid, fd, deadline)
    return [fn(item) if out[k] is None else out[k] for k, item in enumerate(items)]


def _fork_one(fn, item) -> tuple[int, int]:
    """A child that writes ``fn(item)`` to a pipe and exits at once (no cleanup of this
    process's state, no flush of its buffers: they are this process's); ``(pid, read end)``."""
    sys.stdout.flush()
    sys.stderr.flush()
    r, w = os.pipe()
    try:
        pid = os.fork()
    except OSError:
        os.close(r)
        os.close(w)
        raise
    if pid == 0:  # the child
        code = 1
        try:
            os.close(r)
            data = bytes(fn(item))
            with os.fdopen(w, "wb") as f:
                f.write(data)
            code = 0
        finally:
            os._exit(code)
    os.close(w)
    return pid, r


def _collect(pid: int, fd: int, deadline: float) -> bytes | None:
    """The child's bytes, or None when it failed, died or had not ended by ``deadline``
    (``time.monotonic()``; then it is killed)."""
    chunks = []
    with os.fdopen(fd, "rb", buffering=0) as f:
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([f], [], [], left)[0]:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return None
            chunk = f.read(1 << 16)
            if not chunk:
                break
            chunks.append(chunk)
    _, status = os.waitpid(pid, 0)
    if not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0 or not chunks:
        return None
    return b"".join(chunks)


def _png(fig) -> bytes:
    """A figure's PNG (closed after), or the bytes of one drawn already (at PNG_DPI, e.g. by
    another process)."""
    if isinstance(fig, (bytes, bytearray)):
        return bytes(fig)
    import matplotlib.pyplot as plt

    try:
        return png_bytes(fig)
    finally:
        plt.close(fig)


def html_table(rows: Sequence[dict], caption: str = "") -> str:
    """A plain HTML table from dicts sharing their keys (floats to 4 significant digits)."""
    if not rows:
        return ""
    keys = list(rows[0])

    def fmt(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    body = "".join("<tr>" + "".join(f"<td>{fmt(r.get(k, ''))}</td>" for k in keys) + "</tr>"
                   for r in rows)
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return f"<table>{cap}<tr>{head}</tr>{body}</table>"


_CSS = ("body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
        "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
        "caption{font-weight:bold;text-align:left;padding:4px 0}img{max-width:100%}"
        ".note{color:#555;font-size:90%}.lead{font-size:105%}")


def write_html(out_dir: str | Path, title: str, figures: dict[str, Any],
               tables: Sequence[str] = (), notes: Sequence[str] = (),
               lead: Sequence[str] = ()) -> Path:
    """Write ``index.html`` with the tables and figures (PNG files beside it and embedded;
    a figure is a matplotlib figure or its PNG bytes); ``lead``: the headline figures, in the
    terminal's words, above the notes."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    parts = [f"<h1>{html.escape(title)}</h1>"]
    parts += [f"<p class='lead'>{html.escape(n)}</p>" for n in lead]
    parts += [f"<p class='note'>{html.escape(n)}</p>" for n in notes]
    parts += list(tables)
    for name, fig in figures.items():
        data = _png(fig)
        (d / f"{name}.png").write_bytes(data)
        parts.append(f"<h2>{html.escape(name.replace('_', ' '))}</h2><img alt='{name}' "
                     f"src='data:image/png;base64,{base64.b64encode(data).decode()}'>")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
            f"</title><style>{_CSS}</style></head><body>{''.join(parts)}</body></html>")
    path = d / "index.html"
    path.write_text(page)
    return path


