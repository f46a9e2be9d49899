"""Pictures of a comparison: compute in :mod:`~stewart_emulator.analysis.compare`, draw here.

* :func:`plot_residuals` - measured over model (gain ratio and phase difference) per line with
  the 95 % interval band, one column per model (before/after side by side);
* :func:`plot_time_residuals` - measured and simulated output and their difference;
* :func:`write_compare_report` - ``index.html`` with both figures and the error table, through
  the shared report helpers (:func:`stewart_emulator.analysis.report.write_html`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from stewart_emulator.analysis.compare import CompareResult, ModelComparison  # noqa: E402
from stewart_emulator.analysis.report import html_table, write_html  # noqa: E402


def plot_residuals(res: CompareResult, fig=None):
    """Gain ratio and phase difference (measured over model) per line, one column per model;
    lines outside the measurement's uncertainty in red."""
    n = max(len(res.models), 1)
    fig = fig or plt.figure(figsize=(4.5 * n, 5.5))
    axes = fig.subplots(2, n, squeeze=False, sharex=True)
    for j, m in enumerate(res.models):
        _residual_column(axes[0, j], axes[1, j], m)
    axes[0, 0].set_ylabel("|measured / model|")
    axes[1, 0].set_ylabel("phase measured - model (deg)")
    fig.suptitle(f"{res.dof}: measured over model, 95 % bands (red: line outside its band)")
    fig.tight_layout()
    return fig


def _residual_column(ax_g, ax_p, m: ModelComparison) -> None:
    f = np.array([ln.freq_hz for ln in m.lines])
    g = np.array([ln.gain_ratio for ln in m.lines])
    gci = np.array([ln.gain_ratio_ci95 for ln in m.lines]).reshape(-1, 2)
    p = np.array([ln.phase_diff_deg for ln in m.lines])
    pci = np.array([ln.phase_ci95_deg for ln in m.lines]).reshape(-1, 2)
    out = np.array([ln.outside for ln in m.lines], dtype=bool)
    for ax, y, ci, ref in ((ax_g, g, gci, 1.0), (ax_p, p, pci, 0.0)):
        ax.axhline(ref, color="0.6", lw=0.8)
        ax.fill_between(f, ci[:, 0], ci[:, 1], color="C0", alpha=0.2, step=None)
        ax.semilogx(f, y, "o-", color="C0", ms=4)
        ax.plot(f[out], y[out], "o", color="C3", ms=6)
        ax.grid(True, which="both", alpha=0.3)
    ax_g.set_title(f"{m.model}: error {m.error:.4f}")
    ax_p.set_xlabel("frequency (Hz)")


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


def write_compare_report(res: CompareResult, out_dir: str | Path,
                         notes: Sequence[str] = ()) -> Path:
    """``index.html`` with the error table, residual and time figures (before/after)."""
    figs = {"residuals": plot_residuals(res), "time_residuals": plot_time_residuals(
        res, span_s=2 * res.df.period_s if res.df is not None and res.df.period_s else None)}
    return write_html(out_dir, f"compare {res.dof}", figs, [error_table(res)], notes)
