"""The campaign's HTML report: each parameter against the recording's date with its 95 %
interval, the reference band, the recordings that left it (the first one marked with what the
diagnosis named there), the diagnosis events and every recording's row.

Compute is :func:`~stewart_emulator.analysis.campaign.trends`; this module only draws
(:func:`plot_trend`) and writes (:func:`write_campaign_report`, through
:func:`~stewart_emulator.analysis.report.write_html`).
"""

from __future__ import annotations

import functools
import hashlib
import html
import json
import math
from datetime import datetime, timezone
from pathlib import Path
from typing import Sequence

from stewart_emulator.analysis.campaign import (PARAMS, PROVENANCE_COLUMNS,
                                                REFERENCE_DEFINITION, RecordingResult, Trends,
                                                date_text)
from stewart_emulator.analysis.page import pyplot

#: Version of the drawing (part of the report's key: a change redraws an unchanged campaign).
REPORT_VERSION = 3
#: Beside ``index.html``: the key of what it was written from (:func:`report_key`).
KEY_FILE = "inputs.sha256"


def _html_table(rows: Sequence[dict], caption: str) -> str:
    from stewart_emulator.analysis.page import html_table

    return html_table(rows, caption)


def _x(results: Sequence[RecordingResult], trends: Trends) -> tuple[list, bool]:
    """x positions in date order: the dates when any recording has one (undated ones are
    None and not drawn: their rows say why), else the positions."""
    starts = [results[i].start_ns for i in trends.order]
    if any(s is not None for s in starts):
        return [None if s is None else datetime.fromtimestamp(s / 1e9, tz=timezone.utc)
                for s in starts], True
    return list(range(len(starts))), False


def plot_trend(results: Sequence[RecordingResult], trends: Trends, param: str):
    """One parameter against the date: points with 95 % bars, the reference band, departures
    in red, the first one annotated, failed recordings as grey ticks."""
    what, unit, scale = PARAMS[param]
    ref = trends.references[param]
    xs, dated = _x(results, trends)
    fig, ax = pyplot().subplots(figsize=(9, 3.6))
    ax.axhspan(scale * ref.lo, scale * ref.hi, color="tab:green", alpha=0.18,
               label=f"reference ({ref.n} recordings pooled)")
    ax.axhline(scale * ref.value, color="tab:green", lw=0.8)
    flags = trends.outside[param]
    for pos, i in enumerate(trends.order):
        r = results[i]
        e = r.estimates.get(param)
        if xs[pos] is None:
            continue
        if not r.ok:
            ax.axvline(xs[pos], color="0.6", lw=0.8, ls=":")
            continue
        if e is None or not e.finite:
            continue
        color = "tab:red" if flags[pos] else ("tab:green" if flags[pos] is None else
                                               "tab:blue")
        ax.errorbar([xs[pos]], [scale * e.value], yerr=[[scale * (e.value - e.lo)],
                                                        [scale * (e.hi - e.value)]],
                    fmt="o", color=color, ms=4, capsize=2)
    dep = trends.departures.get(param)
    if dep is not None and xs[dep.index] is not None:
        _annotate_departure(ax, xs[dep.index], scale * dep.value,
                            f"left: {dep.recording}\n{dep.verdict or 'no verdict'}")
    ax.set_ylabel(f"{param} ({unit})")
    ax.set_title(what, fontsize=10)
    ax.set_xlabel("recording start (UTC)" if dated else "recording (date unknown)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")  # clear of the points and of the label above
    fig.autofmt_xdate()
    fig.tight_layout()
    return fig


def _annotate_departure(ax, x, y: float, text: str) -> None:
    """The first departure's label, kept inside the axes: beside the point on the side
    towards the middle (left of a point in the right half, below a point in the upper half),
    so that neither the title above nor the figure's edge cuts it."""
    ax.autoscale_view()
    fx, fy = ax.transAxes.inverted().transform(ax.transData.transform(
        (ax.xaxis.convert_units(x), y)))
    right, upper = fx > 0.5, fy > 0.5
    ax.annotate(text, (x, y), textcoords="offset points",
                xytext=(-14 if right else 14, -14 if upper else 14),
                ha="right" if right else "left", va="top" if upper else "bottom",
                fontsize=8, color="tab:red", annotation_clip=False,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8},
                arrowprops={"arrowstyle": "->", "color": "tab:red"})


def _fmt(x: float, scale: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{scale * x:.4g}"


def flags_table(trends: Trends, results: Sequence[RecordingResult] = ()) -> str:
    rows = []
    for p, ref in trends.references.items():
        _, unit, scale = PARAMS[p]
        d = trends.departures.get(p)
        rows.append({
            "parameter": f"{p} ({unit})",
            "reference": f"{_fmt(ref.value, scale)} [{_fmt(ref.lo, scale)}, "
                         f"{_fmt(ref.hi, scale)}]",
            "pooled": f"{ref.n} (Birge ratio {ref.birge_ratio:.2f})",
            "first recording outside": "none" if d is None else (
                f"{d.recording} ({d.date_utc})" + _limited_mark(results, d.recording)),
            "its value [95 %]": "" if d is None else f"{_fmt(d.value, scale)} "
                                                    f"[{_fmt(d.lo, scale)}, {_fmt(d.hi, scale)}]",
            "the diagnosis there": "" if d is None else (d.verdict or "no verdict"),
            "statement": "" if d is None else d.statement})
    return _html_table(rows, "Parameters against their reference")


def events_table(trends: Trends) -> str:
    rows = [{"effect": e.effect, "first named in": f"{e.recording} ({e.date_utc})",
             "verdict": e.verdict, "statement": e.statement} for e in trends.events]
    return _html_table(rows or [{"effect": "none", "first named in": "", "verdict": "",
                                "statement": "no recording's diagnosis named an effect"}],
                      "What the diagnosis named, first time each")


def recordings_table(results: Sequence[RecordingResult], trends: Trends) -> str:
    rows = []
    for pos, i in enumerate(trends.order):
        r = results[i]
        row = {"recording": r.name, "date (UTC)": date_text(r.start_ns) or "unknown",
               "status": r.status if r.ok else f"error: {r.error}"}
        for p, (_, unit, scale) in PARAMS.items():
            if p not in trends.references:
                continue
            e = r.estimates.get(p)
            out = trends.outside[p][pos]
            row[f"{p} ({unit})"] = "" if e is None else (
                f"{_fmt(e.value, scale)} [{_fmt(e.lo, scale)}, {_fmt(e.hi, scale)}]"
                + (" OUT" if out else ""))
        row["verdict"] = r.verdict or ("none" if r.ok else "")
        row["motion limited"] = ("" if not r.ok else "no counters" if r.limited_ticks is None
                                 else r.limited_text() or "no")
        rows.append(row)
    return _html_table(rows, "Recordings in date order")


def provenance_table(results: Sequence[RecordingResult], trends: Trends) -> str:
    """Where each imported recording came from (:data:`PROVENANCE_COLUMNS`), in date order;
    '' when none was imported.  Paths and hashes break anywhere, so the table keeps to the
    page's width."""
    rows = [results[i] for i in trends.order if results[i].provenance]
    if not rows:
        return ""
    cols = ["recording", *PROVENANCE_COLUMNS]
    cell = "<td style=\"text-align:left;word-break:break-all\">{}</td>"
    head = "".join(f"<th style=\"overflow-wrap:anywhere\" "
                   f"title=\"{html.escape(PROVENANCE_COLUMNS.get(c, c))}\">"
                   f"{html.escape(c).replace('_', '_<wbr>')}</th>" for c in cols)
    body = "".join("<tr>" + "".join(cell.format(html.escape(str(
        r.name if c == "recording" else r.provenance.get(c, "")))) for c in cols) + "</tr>"
        for r in rows)
    return ("<table style=\"table-layout:fixed;width:100%\"><caption>Where the imported "
            "recordings came from (bag import's record in each bag's metadata)</caption>"
            f"<tr>{head}</tr>{body}</table>")


def limited_line(results: Sequence[RecordingResult]) -> str:
    """Which recordings the emulator's motion limits held back, in one line ('' if none): the
    same words as ``analyse``/``compare``/``diagnose`` say of one bag (``io/limiting.py``)."""
    hit = [r for r in results if r.ok and r.limited]
    if not hit:
        return ""
    known = sum(r.ok and r.limited_ticks is not None for r in results)
    return (f"limited: the emulator's motion limits held the motion back in {len(hit)} of "
            f"{known} recording(s) with its counters: "
            + "; ".join(f"{r.name} ({r.limited_text()})" for r in hit)
            + ": there the setpoint -> motion path is the limiter's, not the model's, and what "
              "is fitted to it describes the clipping too (record again inside the envelope)")


def _limited_mark(results: Sequence[RecordingResult], name: str) -> str:
    r = next((r for r in results if r.name == name), None)
    return " (its motion limited: see 'limited')" if r is not None and r.limited else ""


def summary_lines(results: Sequence[RecordingResult], trends: Trends) -> list[str]:
    """The findings in a few lines (for the terminal)."""
    out = []
    for p, ref in trends.references.items():
        _, unit, scale = PARAMS[p]
        d = trends.departures.get(p)
        head = (f"{p}: reference {_fmt(ref.value, scale)} {unit} [{_fmt(ref.lo, scale)}, "
                f"{_fmt(ref.hi, scale)}] from {ref.n} recording(s)")
        if d is None:
            out.append(f"{head}; no recording left it")
        else:
            out.append(f"{head}; first left by {d.recording} ({d.date_utc}): "
                       f"{_fmt(d.value, scale)} {unit}; the diagnosis named: "
                       f"{d.verdict or 'nothing'}" + _limited_mark(results, d.recording))
    for e in trends.events:
        out.append(f"diagnosis: {e.effect} first named by {e.recording} ({e.date_utc}): "
                   f"{e.verdict}")
    if line := limited_line(results):
        out.append(line)
    bad = [r for r in results if not r.ok]
    for r in bad:
        out.append(f"failed: {r.name}: {r.error}")
    return out


def report_key(results: Sequence[RecordingResult], trends: Trends, title: str) -> str:
    """SHA-256 of what the report shows: every row in date order (provenance included), the
    trends, the title and :data:`REPORT_VERSION`."""
    doc = [REPORT_VERSION, title, [results[i].to_json() for i in trends.order],
           trends.to_json(), {p: list(v) for p, v in trends.outside.items()}]
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def report_current(results: Sequence[RecordingResult], trends: Trends, out_dir: str | Path,
                   title: str) -> bool:
    """The report in ``out_dir`` was written from these rows, trends and title (its key file
    says so, and its page and figures are there)."""
    out = Path(out_dir)
    key_file = out / KEY_FILE
    return (out / "index.html").is_file() and key_file.is_file() \
        and key_file.read_text().strip() == report_key(results, trends, title) \
        and all((out / f"trend_{p}.png").is_file() for p in trends.references)


def trend_png(results: Sequence[RecordingResult], trends: Trends, param: str) -> bytes:
    """:func:`plot_trend` drawn into PNG bytes (the report's resolution), its figure closed:
    one figure of the report, which another process may draw (``write_campaign_report``'s
    ``figures``)."""
    from stewart_emulator.analysis.page import png_bytes

    fig = plot_trend(results, trends, param)
    try:
        return png_bytes(fig)
    finally:
        pyplot().close(fig)


def write_campaign_report(results: Sequence[RecordingResult], trends: Trends,
                          out_dir: str | Path, title: str = "campaign",
                          figures: dict[str, bytes] | None = None) -> Path:
    """``index.html`` (figures embedded and beside it) in ``out_dir``; nothing is drawn or
    written when the report there is current (:func:`report_current`: written from the same
    rows, trends and title, its key in ``out_dir/inputs.sha256``).  ``figures``: parameter ->
    its :func:`trend_png`, drawn already (elsewhere); the others are drawn here."""
    out = Path(out_dir)
    if report_current(results, trends, out, title):
        return out / "index.html"
    from stewart_emulator.analysis.page import forked_map, write_html

    figures = dict(figures or {})
    todo = [p for p in trends.references if p not in figures]
    figures.update(zip(todo, forked_map(functools.partial(trend_png, results, trends), todo)))
    figs = {f"trend_{p}": figures[p] for p in trends.references}
    notes = [f"{REFERENCE_DEFINITION} (K = {trends.k_reference}).",
             f"{sum(r.ok for r in results)} of {len(results)} recordings analysed; "
             "failed ones are dotted grey lines in the plots (when their date is known) and "
             "rows with their error."]
    if line := limited_line(results):
        notes.insert(0, line[0].upper() + line[1:])
    tables = [flags_table(trends, results), events_table(trends),
              recordings_table(results, trends)]
    key_file = out / KEY_FILE
    key_file.unlink(missing_ok=True)  # a page cut short by an error is never taken as current
    path = write_html(out, title, figs, tables + [provenance_table(results, trends)], notes)
    key_file.write_text(report_key(results, trends, title) + "\n")
    return path
