"""Pictures of a comparison: compute in :mod:`~stewart_emulator.analysis.compare`, draw here.

* :func:`plot_residuals` - measured over model (gain ratio and phase difference) per line with
  the 95 % interval band, one column per model (before/after side by side);
* :func:`plot_time_residuals` - measured and simulated output and their difference;
* :func:`write_compare_report` - ``index.html`` with both figures and the error table, through
  the shared report helpers (:func:`stewart_emulator.analysis.report.write_html`);
* :func:`write_diagnosis_report` - the same figures for ``diagnose``, titled as a diagnosis, with
  the verdict and candidates as paragraphs and a table whose marks have a legend.

The band and the "outside" flag are one definition (:func:`stewart_emulator.analysis.compare.
_line_residuals`): per line, a circle of radius ``q sigma`` about the measured value in the
complex plane; a line is outside when the model's value is outside that circle.  In the ratio
plane (measured over model) the circle has radius ``band`` about the ratio and the model is the
point 1, so the figures draw per line (no interpolation between lines): the gain-ratio and
phase intervals as error bars (the circle's projections), and the exact test, the distance
``|ratio - 1| / band``, against 1 -- a line is red exactly when that distance exceeds 1.  A red
line may sit inside both bars only when it misses the circle diagonally (a corner of the box).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker as mticker  # noqa: E402
import numpy as np  # noqa: E402

from stewart_emulator.analysis.compare import CompareResult, ModelComparison  # noqa: E402
from stewart_emulator.analysis.report import html_table, write_html  # noqa: E402


def plot_residuals(res: CompareResult, fig=None):
    """Gain ratio, phase difference (measured over model) and the distance to the band per line,
    one column per model; lines outside their band in red (see the module docstring)."""
    n = max(len(res.models), 1)
    fig = fig or plt.figure(figsize=(4.5 * n, 7.5))
    axes = fig.subplots(3, n, squeeze=False, sharex=True)
    for j, m in enumerate(res.models):
        _residual_column(axes[0, j], axes[1, j], axes[2, j], m)
    axes[0, 0].set_ylabel("|measured / model|")
    axes[1, 0].set_ylabel("phase measured - model (deg)")
    axes[2, 0].set_ylabel("|ratio - 1| / band")
    axes[0, 0].legend(loc="best", fontsize=7)
    fig.suptitle(f"{res.dof}: measured over model per line, 95 % band of each line\n"
                 "(bars: the band's gain and phase extent; red: model outside the line's band, "
                 "i.e. distance > 1 in the bottom row)", fontsize=9, wrap=True)
    fig.tight_layout()
    return fig


def band_distance(ln) -> float:
    """``|ratio - 1| / band`` of a :class:`~stewart_emulator.analysis.compare.LineResidual`:
    above 1 exactly when the line is ``outside`` (the band radius is the gain interval's upper
    half-width, ``g + band``)."""
    band = ln.gain_ratio_ci95[1] - ln.gain_ratio
    ratio = ln.gain_ratio * np.exp(1j * np.radians(ln.phase_diff_deg))
    return float(abs(ratio - 1.0) / band) if band > 0 else float("inf")


def _residual_column(ax_g, ax_p, ax_d, m: ModelComparison) -> None:
    f = np.array([ln.freq_hz for ln in m.lines])
    g = np.array([ln.gain_ratio for ln in m.lines])
    gci = np.array([ln.gain_ratio_ci95 for ln in m.lines]).reshape(-1, 2)
    p = np.array([ln.phase_diff_deg for ln in m.lines])
    pci = np.array([ln.phase_ci95_deg for ln in m.lines]).reshape(-1, 2)
    out = np.array([ln.outside for ln in m.lines], dtype=bool)
    dist = np.array([band_distance(ln) for ln in m.lines])
    for ax, y, ci, ref in ((ax_g, g, gci, 1.0), (ax_p, p, pci, 0.0)):
        ax.axhline(ref, color="0.6", lw=0.8, label="model")
        err = np.abs(np.stack([y - ci[:, 0], ci[:, 1] - y]))
        ax.errorbar(f[~out], y[~out], yerr=err[:, ~out], fmt="o", color="C0", ms=4,
                    capsize=3, lw=1, label="line, model inside its band")
        if np.any(out):
            ax.errorbar(f[out], y[out], yerr=err[:, out], fmt="o", color="C3", ms=5,
                        capsize=3, lw=1, label="line, model outside its band")
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
    ax_d.axhline(1.0, color="0.3", lw=0.8, ls="--")
    ax_d.semilogx(f[~out], dist[~out], "o", color="C0", ms=4)
    ax_d.semilogx(f[out], dist[out], "o", color="C3", ms=5)
    ax_d.set_yscale("log")
    ax_d.grid(True, which="both", alpha=0.3)
    ax_g.set_title(f"{m.model}: error {m.error:.4f}, {int(out.sum())} outside")
    ax_d.set_xlabel("frequency (Hz)")
    for ax in (ax_g, ax_p, ax_d):  # decade labels only: minor ones overlap on a short span
        ax.xaxis.set_major_formatter(mticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(mticker.NullFormatter())


def plot_time_residuals(res: CompareResult, fig=None, span_s: float | None = None):
    """Measured and simulated driven-DOF output, and the residual, for each model."""
    n = max(len(res.models), 1)
    fig = fig or plt.figure(figsize=(4.5 * n, 4.5))
    axes = fig.subplots(2, n, squeeze=False, sharex=True)
    for j, m in enumerate(res.models):
        sel = slice(None)
        if span_s is not None and m.t_s.size:
            sel = m.t_s <= m.t_s[0] + span_s
        axes[0, j].plot(m.t_s[sel], m.measured[sel], lw=0.8, label="measured")
        axes[0, j].plot(m.t_s[sel], m.simulated[sel], lw=0.8, label="model")
        axes[1, j].plot(m.t_s[sel], (m.measured - m.simulated)[sel], lw=0.8, color="C3")
        axes[0, j].set_title(f"{m.model}: RMS residual {m.time_rms_residual:.3g}")
        axes[1, j].set_xlabel("time (s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_ylabel("output")
    axes[1, 0].set_ylabel("measured - model")
    fig.tight_layout()
    return fig


def error_table(res: CompareResult) -> str:
    rows = [{"model": m.model, "error": m.error, "reduced chi2": m.reduced_chi2,
             "lines outside": len(m.outside_hz), "time RMS residual": m.time_rms_residual}
            for m in res.models]
    return html_table(rows, f"{res.dof}: error per model (docs/diagnosis.md)")


def _figures(res: CompareResult) -> dict:
    return {"residuals": plot_residuals(res), "time_residuals": plot_time_residuals(
        res, span_s=2 * res.df.period_s if res.df is not None and res.df.period_s else None)}


def write_compare_report(res: CompareResult, out_dir: str | Path,
                         notes: Sequence[str] = (), title: str | None = None) -> Path:
    """``index.html`` with the error table, residual and time figures (before/after)."""
    return write_html(out_dir, title or f"compare {res.dof}", _figures(res),
                      [error_table(res)], list(notes) + [BAND_NOTE])


#: What the residual figure's marks mean (printed under every comparison report).
BAND_NOTE = ("Residual figure: each line is drawn on its own (no band is interpolated between "
             "lines). Bars: the gain-ratio and phase extent of the line's 95 % band, a circle "
             "of radius q sigma about the measured value; red: the model's value lies outside "
             "that circle (bottom row: distance / radius above 1, the test that counts a line "
             "as outside).")

#: Marks in the candidate table of a diagnosis.
MARK_LEGEND = {"*": "significant: better than the baseline beyond the measurement's "
                    "uncertainty (the verdict is chosen among these)",
               "!": "implausible or at a parameter bound (not chosen)",
               "": "not significant"}


def _mark(c) -> str:
    if c.significant:
        return "*"
    return "!" if (not getattr(c, "plausible", True) or getattr(c, "at_bound", ())) else ""


def candidates_table(diagnosis, limit: int = 8) -> str:
    """The candidates, best first, with a mark column and its legend."""
    rows = []
    for c in diagnosis.candidates[:limit]:
        cj = c.to_json()
        rows.append({"mark": _mark(c), "action": cj["action"], "effect": cj["effect"],
                     "params": ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                         for k, v in cj["params"].items()),
                     "error": cj["error"], "BIC": cj["bic"], "evidence": cj["evidence"]})
    legend = "; ".join(f"{k or '(blank)'}: {v}" for k, v in MARK_LEGEND.items())
    return html_table(rows, f"candidates, best first. Marks: {legend}")


def diagnosis_paragraphs(diagnosis) -> list[str]:
    """The diagnosis in sentences: baseline, verdict, the statement (one paragraph each)."""
    v = diagnosis.verdict
    paras = [f"Baseline: error {diagnosis.baseline_error:.4f} (reduced chi-square "
             f"{diagnosis.baseline_reduced_chi2:.3g})."]
    if v is None:
        paras.append("Verdict: none. " + ("The model explains the measurement within its "
                                          "uncertainty." if diagnosis.explained else
                                          "No single effect of the library explains it."))
    else:
        nxt = getattr(diagnosis, "next", None)
        paras.append(f"Verdict: {v.candidate.action} {v.candidate.effect}"
                     + (f", then {nxt.candidate.action} {nxt.candidate.effect}" if nxt else "")
                     + ".")
    paras.append(diagnosis.statement())
    return paras


def write_diagnosis_report(res: CompareResult, diagnosis, out_dir: str | Path,
                           notes: Sequence[str] = ()) -> Path:
    """``index.html`` of a ``diagnose`` run: titled as a diagnosis, the verdict in paragraphs,
    the candidate table with its mark legend, the before/after error table and figures."""
    v = diagnosis.verdict
    head = "no effect missing" if v is None else f"{v.candidate.action} {v.candidate.effect}"
    title = f"diagnosis {res.dof}: {head}"
    return write_html(out_dir, title, _figures(res),
                      [candidates_table(diagnosis), error_table(res)],
                      diagnosis_paragraphs(diagnosis) + list(notes) + [BAND_NOTE])
