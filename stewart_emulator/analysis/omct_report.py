"""Pictures and the HTML page of an OMCT (:mod:`stewart_emulator.analysis.omct`).

Per test: gain (dB) and phase (deg, unwrapped as :class:`~stewart_emulator.analysis.omct.OmctLine`
says) against omega (rad/s), the measured lines with their 95 %
intervals over the chain's predicted curve, and user-supplied boundaries when given; one
Nichols view of the direct tests over the criterion (``analysis/criterion.py``, drawn by
``analysis/report.py``'s :func:`~stewart_emulator.analysis.report.plot_nichols`).

Boundaries: a file the user supplies (none ship with the package), read by
:func:`stewart_emulator.analysis.omct.load_boundaries`; format and a worked example in
``docs/cueing.md``.  They decide with the acceptance (``OmctResult.verdict``).
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from stewart_emulator.analysis.criterion import Criterion, load_criterion
from stewart_emulator.analysis.omct import (  # noqa: F401  (load_boundaries: its old home)
    BOUND_KEYS, BoundCheck, check_bounds, load_boundaries)
from stewart_emulator.analysis.report import html_table, plot_nichols, plt
from stewart_emulator.analysis.types import DescribingFunction



def bounds_check(lines, bounds: Mapping | None) -> list[bool | None]:
    """Per line: inside the boundaries of its test (None where they do not cover it)."""
    checks = [check_bounds(ln, bounds) for ln in lines]
    return [None if c is None else c.inside for c in checks]


def plot_test(test, lines, chain, boundaries: Mapping | None = None, fig=None,
              legend: bool = True):
    """Bode view (omega in rad/s) of one test: measured lines, prediction, boundaries
    (``legend=False``: the page's grid says what is what once, :data:`GRID_KEY`)."""
    fig = fig or plt.figure(figsize=(8, 6))
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    w = np.array([ln.omega_rad_s for ln in lines])
    wd = np.logspace(math.log10(w.min() / 1.3), math.log10(w.max() * 1.3), 300)
    hp = chain.predict(test, wd)
    ph_pred = chain.phase_deg(test, wd)  # unwrapped as the lines' (OmctLine)
    ax_g.semilogx(wd, 20 * np.log10(np.abs(hp)), color="C1", lw=1.3, label="predicted chain")
    ax_p.semilogx(wd, ph_pred, color="C1", lw=1.3)
    g = np.array([ln.gain for ln in lines])
    g_db = 20 * np.log10(np.maximum(g, 1e-12))
    lo = np.array([ln.gain_ci95[0] for ln in lines])
    hi = np.array([ln.gain_ci95[1] for ln in lines])
    lo_db = np.maximum(20 * np.log10(np.maximum(lo, 1e-12)), g_db - 40)
    ph = np.array([ln.phase_deg for ln in lines])
    hw = np.array([ln.phase_half_width_deg for ln in lines])
    checked = np.array([ln.checked for ln in lines])
    for mask, face, lab in ((checked, "C0", "measured, checked (95 % bars)"),
                            (~checked, "none", "measured, not checked (predicted gain "
                                               "< -20 dB)")):
        if np.any(mask):
            ax_g.errorbar(w[mask], g_db[mask], yerr=[g_db[mask] - lo_db[mask],
                          20 * np.log10(hi[mask]) - g_db[mask]], fmt="o", color="C0",
                          mfc=face, ms=5, capsize=3, label=lab)
            ax_p.errorbar(w[mask], ph[mask], yerr=np.minimum(hw[mask], 90), fmt="o",
                          color="C0", mfc=face, ms=5, capsize=3)
    if boundaries and test.name in boundaries.get("tests", {}):
        b = boundaries["tests"][test.name]
        lab = f"boundaries: {boundaries['name']}"
        for ax, lo_k, hi_k in ((ax_g, "gain_lo_db", "gain_hi_db"),
                               (ax_p, "phase_lo_deg", "phase_hi_deg")):
            if lo_k in b and hi_k in b:
                ax.fill_between(b["omega_rad_s"], b[lo_k], b[hi_k], color="0.85", label=lab)
            else:  # one bound alone: a line
                for k in (lo_k, hi_k):
                    if k in b:
                        ax.semilogx(b["omega_rad_s"], b[k], color="0.5", ls="--", label=lab)
            lab = None
    ax_g.set_ylabel("gain (dB)", fontsize=8)
    ax_p.set_ylabel("phase (deg, unwrapped)", fontsize=8)
    ax_p.set_xlabel("ω (rad/s)", fontsize=8)
    for ax in (ax_g, ax_p):
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(labelsize=7)
    if legend:
        ax_g.legend(fontsize=6, loc="best")
    fig.suptitle(f"OMCT test {test.label}\n{test.ratio}", fontsize=8.5)
    fig.tight_layout()
    return fig


def direct_dfs(result) -> list[DescribingFunction]:
    """The direct tests as describing functions (for the criterion's Nichols view)."""
    out = []
    for t in (t for t in _tests() if t.kind == "direct" and t.name in result.lines):
        lines = result.lines[t.name]
        resp = np.array([ln.measured for ln in lines])
        ph = np.array([ln.phase_deg for ln in lines])
        hw = np.array([ln.phase_half_width_deg for ln in lines])
        out.append(DescribingFunction(
            dof=t.name, freq_hz=np.array([ln.omega_rad_s for ln in lines]) / (2 * np.pi),
            response=resp, per_period=resp[None, :],
            gain_ci95=np.array([ln.gain_ci95 for ln in lines]),
            phase_ci95_deg=np.stack([ph - hw, ph + hw], 1), coherence=np.ones(len(lines)),
            input_amplitude=np.array([ln.amplitude for ln in lines]), noise_ratio=0.0,
            domain="omct"))
    return out


def _tests():
    from stewart_emulator.analysis.omct import TESTS

    return TESTS


def plot_nichols_direct(result, criterion: Criterion | None = None, ax=None):
    crit = criterion or load_criterion()
    dfs = direct_dfs(result)
    if ax is None:
        ax = plt.figure(figsize=(10, 7)).add_subplot(1, 1, 1)
    checks = [crit.check(df) for df in dfs]
    return plot_nichols(checks, ax=ax, title="OMCT direct tests", labels=[
        df.dof for df in dfs]), checks


def test_table(test, lines, bounds: Mapping | None = None, level: float | None = None,
               criterion: str = "") -> str:
    """One test's lines; ``bounds``: that test's entry of the boundaries, if any; ``level``:
    the ``p`` a checked line agrees at (default: 5 % over the checked lines given), named
    by ``criterion`` in the caption."""
    from stewart_emulator.analysis.omct import FAMILY_ALPHA

    if level is None:
        level = FAMILY_ALPHA / max(sum(ln.checked for ln in lines), 1)
    checks = [check_bounds(ln, bounds) for ln in lines] if bounds else [None] * len(lines)
    rows = []
    for ln, c in zip(lines, checks):
        lo, hi = ln.gain_ci95
        row = {"ω (rad/s)": ln.omega_rad_s,
               f"drive amplitude ({test.amplitude_unit})": ln.amplitude,
               "gain (dB)": ln.gain_db,
               # an interval reaching zero gain has no lower bound in dB
               "gain 95 % interval (dB)": [20 * math.log10(lo) if lo > 0 else -math.inf,
                                           20 * math.log10(hi)],
               "phase (deg)": ln.phase_deg,
               "phase 95 % half-width (deg)": ln.phase_half_width_deg,
               "predicted gain (dB)": 20 * math.log10(max(abs(ln.predicted), 1e-300)),
               "predicted phase (deg)": ln.predicted_phase_deg,
               "Δ gain (dB)": ln.d_gain_db, "Δ phase (deg)": ln.d_phase_deg,
               "checked": "yes" if ln.checked else "no",
               "agrees": ("yes" if ln.agrees_at(level) else "NO") if ln.checked else "-"}
        if bounds:
            row["inside boundaries"] = "-" if c is None else ("yes" if c.inside else "NO")
            row["gain margin (dB)"] = _dash(c and c.gain_margin_db)
            row["phase margin (deg)"] = _dash(c and c.phase_margin_deg)
        rows.append(row)
    crit = criterion or (f"a checked line agrees at p = {100 * level:.2g} % (the "
                         "acceptance's criterion, docs/cueing.md)")
    return html_table(rows, f"Test {test.label} ({test.kind}). Gain: {test.ratio}, in dB; "
                            f"phases unwrapped. Checked: predicted gain at least -20 dB. "
                            f"Agrees: {crit}.")


def _dash(v):
    return "-" if v is None else v


#: The page's style: the per-test plots on a grid across the screen's width.
CSS = ("body{font-family:sans-serif;max-width:1500px;margin:1em auto;padding:0 1em;color:#222}"
       "table{border-collapse:collapse;margin:1em 0;font-size:85%}"
       "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
       "caption{font-weight:bold;text-align:left;padding:4px 0}img{max-width:100%}"
       ".note{color:#555;font-size:90%;margin:.3em 0}ul.note{margin:.3em 0 .6em 1.2em;padding:0}"
       ".verdict{font-size:110%;font-weight:bold;padding:.5em .8em;border-radius:4px}"
       ".pass{background:#e3f4e1;border:1px solid #6a6}.fail{background:#fbe3e1;"
       "border:1px solid #c55}"
       ".grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(240px,1fr));gap:6px}"
       "@media (min-width:1300px){.grid{grid-template-columns:repeat(5,1fr)}}"
       ".grid figure{margin:0}.nichols{max-width:900px}")
#: What the grid's plots show (their legend, once).
GRID_KEY = ("orange line: the chain's prediction; filled dots: measured, checked lines with "
            "95 % bars; open dots: measured lines not checked (predicted gain below -20 dB); "
            "grey: the boundaries when given.  Gain in dB of the ratio in each title; phase in "
            "deg, unwrapped.  Click a plot for its full size.")
#: One per-test plot's size on the grid (inches, at :data:`DPI`).
GRID_FIGSIZE, DPI = (3.8, 4.2), 110


def _png(fig) -> bytes:
    from stewart_emulator.analysis.page import png_bytes

    try:
        return png_bytes(fig, DPI)
    finally:
        plt.close(fig)


def _img(d: Path, name: str, fig, cls: str = "") -> str:
    import base64

    data = _png(fig)
    (d / f"{name}.png").write_bytes(data)
    c = f" class='{cls}'" if cls else ""
    return (f"<a href='{name}.png'><img{c} alt='{html.escape(name)}' "
            f"src='data:image/png;base64,{base64.b64encode(data).decode()}'></a>")


def write_report(result, out_dir: str | Path, boundaries: Mapping | None = None,
                 criterion_path: str | Path | None = None,
                 notes: Sequence[str] = ()) -> Path:
    """One self-contained HTML page (``OUT/index.html``, the plots also as PNG beside it):
    the verdict and the header (what ran, the criterion, the boundaries, the departures from
    ICAO 9625), each test's gain and phase plot on one grid, the Nichols view of the direct
    tests, then the tables (summary, each test's lines, the Nichols regions, the counters)."""
    from stewart_emulator.analysis.omct import TESTS

    if boundaries is not None:
        result = result.with_boundaries(boundaries)
    boundaries = result.boundaries
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    crit = load_criterion(criterion_path)

    head = [f"<p class='verdict {'pass' if result.ok else 'fail'}'>"
            f"{html.escape(result.verdict())}</p>"]
    n = [result.drive.describe()]
    n += [f"{k}: {v}" for k, v in result.meta.items() if k != "drive"] + list(notes)
    n.append(f"criterion {crit.name}{' (approximate boundaries)' if crit.approximation else ''}"
             f": {crit.source}")
    if boundaries:
        n.append(f"OMCT boundaries: {boundaries['name']} ({boundaries['source']})")
    else:
        n.append("no OMCT boundaries given (--boundaries FILE): none ship with the package")
    head += [f"<p class='note'>{html.escape(x)}</p>" for x in n]
    head.append("<p class='note'><b>Departures from ICAO 9625</b> that remain for this "
                f"drive ({'one at a time' if result.drive.one_at_a_time else 'grouped'}; "
                "docs/cueing.md):</p><ul class='note'>"
                + "".join(f"<li><b>{html.escape(t)}</b>: {html.escape(x)}</li>"
                          for t, x in result.drive.departure_items()) + "</ul>")

    grid = []
    for t in TESTS:
        if t.name not in result.lines:
            continue
        fig = plt.figure(figsize=GRID_FIGSIZE)
        result.plot_test(t.name, boundaries, fig, legend=False)
        name = f"test_{t.number}_{t.name.replace(' ', '').replace('>', '')}"
        grid.append(f"<figure>{_img(d, name, fig)}</figure>")
    ax, checks = result.plot_nichols(crit)
    body = head + ["<h2>Gain and phase per test</h2>",
                   f"<p class='note'>{html.escape(GRID_KEY)}</p>",
                   "<div class='grid'>" + "".join(grid) + "</div>",
                   "<h2>Nichols view of the direct tests</h2>",
                   _img(d, "nichols_direct_tests", ax.figure, "nichols"), "<h2>Tables</h2>"]

    summary = [{k: _dash(v) for k, v in row.items()} for row in result.summary()]
    cap = f"Summary. One criterion: {result.criterion()}."
    if boundaries:
        cap += (" Boundaries: a covered line is inside when its measured gain and phase lie "
                "within every bound at its frequency; a margin is positive inside (dB, deg).")
    body.append(html_table(summary, cap))
    for t in TESTS:
        if t.name in result.lines:
            body.append(test_table(t, result.lines[t.name],
                                   (boundaries or {}).get("tests", {}).get(t.name),
                                   result.line_level(), "by the summary's criterion"))
    body.append(html_table([{"test": c.dof, "criterion": crit.name,
                             "best region up to ω (rad/s)":
                             2 * math.pi * c.max_freq_inside_hz} for c in checks],
                           "Nichols view of the direct tests"))
    if result.counters:
        body.append(html_table([{"counter": k, "value (count; _s: seconds)": v}
                                for k, v in sorted(result.counters.items())],
                               "What the nodes counted during the run"))
    title = "Objective motion cueing test of the whole chain"
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
            f"</title><style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>"
            f"{''.join(body)}</body></html>")
    path = d / "index.html"
    path.write_text(page)
    return path
