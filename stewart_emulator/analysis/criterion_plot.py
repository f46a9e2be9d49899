"""The Nichols plot of criterion results over the criterion's regions.

Its own module, below both :mod:`~stewart_emulator.analysis.criterion` (whose
``CriterionResult.plot`` draws with it) and :mod:`~stewart_emulator.analysis.report` (which
re-exports it), so that neither imports the other back: it reads the results' attributes and
imports neither.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover - types only
    from stewart_emulator.analysis.criterion import CriterionResult


def plot_nichols(results: Sequence[CriterionResult], ax=None, title: str = "",
                 labels: Sequence[str] | None = None):
    """Gain (dB) against phase (deg) over the criterion's regions; points labelled in rad/s."""
    own = ax is None
    if own:
        ax = plt.figure(figsize=(7.5, 6)).add_subplot(1, 1, 1)
    crit = results[0].criterion
    shades = ("#b9e4b0", "#f6e3a1", "#f4c2c2")
    for i, reg in reversed(list(enumerate(crit.regions))):
        v = np.vstack([reg.vertices, reg.vertices[:1]])
        ax.fill(v[:, 0], v[:, 1], color=shades[min(i, 2)], alpha=0.8, label=reg.name, lw=0)
        ax.plot(v[:, 0], v[:, 1], color="0.4", lw=0.8)
    for k, r in enumerate(results):
        lab = labels[k] if labels else r.dof
        ax.plot(r.phase_deg, r.gain_db, "o-", color=f"C{k}", ms=4, lw=1, label=lab)
        if r.phase_box_deg is not None and r.gain_box_db is not None:
            xerr = np.abs(np.stack([r.phase_deg - r.phase_box_deg[:, 0],
                                    r.phase_box_deg[:, 1] - r.phase_deg]))
            g_lo = np.maximum(r.gain_box_db[:, 0], r.gain_db - 60.0)  # a 0 lower bound: -60 dB
            yerr = np.abs(np.stack([r.gain_db - g_lo, r.gain_box_db[:, 1] - r.gain_db]))
            ax.errorbar(r.phase_deg, r.gain_db, xerr=xerr, yerr=yerr, fmt="none",
                        ecolor=f"C{k}", elinewidth=0.8, capsize=2, alpha=0.8)
            unc = r.uncertain
            if np.any(unc):
                ax.plot(r.phase_deg[unc], r.gain_db[unc], "o", mfc="none", mec="k", ms=8,
                        label=f"{lab}: point inside, interval not (counted outside)")
    note = " (approximate boundaries)" if crit.approximation else ""
    # wrap: the explanation is wider than the figure; wrapped to the figure's width at draw
    # time (and laid out with it), never cut off at the edges
    ax.set_title((title + "\n" if title else "") + f"Nichols plot, {crit.name}{note}; "
                 "labels: ω (rad/s), where they do not cover one another; bars: 95 % "
                 "intervals (a line counts inside only with its whole interval)", fontsize=8,
                 wrap=True)
    ax.set_xlabel("phase (deg)")
    ax.set_ylabel("gain (dB)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if own:
        ax.figure.tight_layout()
    label_points(ax, results)
    return ax


#: Where a point's label may go, in turn: above right, below right, above left, below left
#: (offset in points, alignment).
_LABEL_SPOTS = ((3, 3, "left", "bottom"), (3, -3, "left", "top"),
                (-3, 3, "right", "bottom"), (-3, -3, "right", "top"))


def label_points(ax, results: Sequence["CriterionResult"], pad_px: float = 2.0) -> int:
    """Each point's ω (rad/s) beside it in its curve's colour, at the first of
    :data:`_LABEL_SPOTS` where it covers no label placed already -- none where it would
    cover one at each (the curves meet, and a curve's low lines crowd, near 0 dB): the
    first curve first, each from its lowest line up.  Placed on the axes as laid out now;
    how many were placed."""
    renderer = ax.figure.canvas.get_renderer()
    placed: list = []
    for k, r in enumerate(results):
        for f, x, y in zip(r.freq_hz, r.phase_deg, r.gain_db):
            if not (np.isfinite(x) and np.isfinite(y)):
                continue
            for dx, dy, ha, va in _LABEL_SPOTS:
                t = ax.annotate(f"{2 * np.pi * f:.3g}", (x, y), fontsize=6, xytext=(dx, dy),
                                textcoords="offset points", color=f"C{k}", ha=ha, va=va)
                e = t.get_window_extent(renderer).padded(pad_px)
                if not any(e.overlaps(q) for q in placed):
                    placed.append(e)
                    break
                t.remove()
    return len(placed)
