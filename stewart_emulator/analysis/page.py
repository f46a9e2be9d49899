"""A report's page: self-contained HTML (tables, PNG figures embedded and beside it) and a
figure's PNG bytes.  Standard library only -- no numpy, no matplotlib -- so a process that
writes a page from figures drawn elsewhere (the campaign's) imports nothing heavy for it."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from typing import Any, Sequence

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


