"""Analysis results and their pictures: compute with :func:`run_analysis`, draw with ``.plot*``.

Compute and plot are separate (python-control style):

* :func:`run_analysis` -> :class:`AnalysisResult` (describing function, fits, criterion check,
  model overlays, the data for a time-domain overlay); no drawing.
* ``AnalysisResult.plot_bode()``, ``.plot_nichols()``, ``.plot_time()`` return matplotlib
  figures; :func:`plot_bode` and :func:`plot_nichols` take several results at once.
* :func:`write_report` writes one self-contained ``index.html`` (tables, PNGs embedded and
  beside it) into a report directory; :func:`write_html` does the same for any set of figures
  and tables (characterize, table5).

Matplotlib runs on the Agg backend; nothing here opens a window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from stewart_emulator.analysis.criterion import Criterion, CriterionResult
from stewart_emulator.analysis.describing import (
    describing_function_to_json, domain_order, estimate_describing_function)
from stewart_emulator.analysis.fits import (
    fit_delay_given_fb, fit_fb_and_delay, fit_first_order_delay)
from stewart_emulator.analysis.page import pyplot  # noqa: F401  (re-exported)
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.dofs import position_unit


def __getattr__(name: str):
    """``plt`` and ``plot_nichols`` (:mod:`~stewart_emulator.analysis.criterion_plot`),
    re-exported as before, imported on first use."""
    if name == "plt":
        return pyplot()
    if name == "plot_nichols":
        from stewart_emulator.analysis.criterion_plot import plot_nichols

        return plot_nichols
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

DOMAIN_UNIT = {0: "", 1: "/s", 2: "/s²"}


@dataclass(frozen=True)
class Overlay:
    """A model response drawn over measured lines: ``label``, dense ``freq_hz``, ``response``."""

    label: str
    freq_hz: np.ndarray
    response: np.ndarray


@dataclass(frozen=True)
class AnalysisResult:
    """Everything ``analyse`` computes for one DOF (see :func:`run_analysis`)."""

    df: DescribingFunction
    fits: dict = field(default_factory=dict)
    criterion: CriterionResult | None = None
    overlays: tuple[Overlay, ...] = ()
    output: tuple[np.ndarray, np.ndarray] | None = None  # (t_s, x) in the output domain
    title: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def delay_fit(self):
        """The delay fit: fb held (``delay_given_fb``) or fb fitted (``delay_fitted_fb``)."""
        return delay_fit_of(self.fits)

    def to_json(self) -> dict:
        """The ``analyse --json`` document (INTERFACE.md), plus criterion and metadata."""
        d = describing_function_to_json(self.df)
        d["estimator"] = self.df.extra.get("estimator", "lines")
        if "estimator_choice" in self.df.extra:
            d["estimator_choice"] = self.df.extra["estimator_choice"]
        if d["estimator"] == "fir":
            from stewart_emulator.analysis.spectral import estimator_json
            d["estimate"] = estimator_json(self.df)
        d["fits"] = {k: v.to_dict() for k, v in self.fits.items()}
        if self.criterion is not None:
            d["criterion"] = self.criterion.to_dict()
        d.update({k: v for k, v in self.meta.items() if k not in d})
        return d

    def plot_bode(self, fig=None):
        """Bode plot with 95% interval bars and the fitted/model overlays."""
        return plot_bode([self.df], overlays=self.overlays, fig=fig, title=self.title)

    def plot_nichols(self, ax=None):
        """Nichols plot over the criterion regions (needs a criterion result)."""
        if self.criterion is None:
            raise ValueError("this result was computed without a criterion")
        from stewart_emulator.analysis.criterion_plot import plot_nichols

        return plot_nichols([self.criterion], ax=ax, title=self.title).figure

    def plot_time(self, fig=None, n_periods: int = 2):
        """Measured output against the input and the fitted model over whole periods."""
        return plot_time(self, fig=fig, n_periods=n_periods)


# --- compute ---------------------------------------------------------------------------------


def run_analysis(inp: tuple[np.ndarray, np.ndarray], out: tuple[np.ndarray, np.ndarray],
                 dof: str, input_domain: str, output_domain: str, *,
                 fb_hz: float | None = None, model=None, criterion: Criterion | None = None,
                 title: str = "", meta: dict | None = None, **df_kwargs: Any
                 ) -> AnalysisResult:
    """Describing function, the two standard fits, criterion check and overlays.

    ``fb_hz`` is held in the delay fit (key ``delay_given_fb``); without it fb comes from
    ``model``'s ``platform_filter`` in ``dof`` (a pure delay when it has none); with neither, fb
    is fitted beside the delay and the fit is keyed ``delay_fitted_fb`` (never
    ``delay_given_fb``, which promises a known fb).  :attr:`AnalysisResult.delay_fit` is
    whichever of the two is present.
    ``model`` (a :class:`~stewart_emulator.core.model.Model`) is also drawn as an overlay.
    Extra keyword arguments go to :func:`estimate_describing_function`.
    """
    df = _describing_function(inp, out, dof, input_domain, output_domain, **df_kwargs)
    fb = fb_hz if fb_hz is not None else _model_fb(model, dof)
    if fb is not None:
        fits = {"delay_given_fb": fit_delay_given_fb(df, fb)}
    else:
        fits = {"delay_fitted_fb": fit_fb_and_delay(df)}
    fits["first_order_delay"] = fit_first_order_delay(df)
    fdense = dense_freq(df.freq_hz)
    d = delay_fit_of(fits)
    overlays = [Overlay(f"fb {d.fb_hz:.3g} Hz, τ {1e3 * d.tau_s:.1f} ms", fdense,
                        d.response(fdense)),
                Overlay(f"1st order t_b {1e3 * fits['first_order_delay'].t_b_s:.1f} ms, "
                        f"τ {1e3 * fits['first_order_delay'].tau_s:.1f} ms", fdense,
                        fits["first_order_delay"].response(fdense))]
    if model is not None:
        overlays.append(Overlay(f"model {model.name}", fdense,
                                model.frequency_response(fdense, dof)))
    crit = criterion.check(df) if criterion is not None else None
    y = (np.asarray(out[0], float), np.asarray(out[1], float))
    return AnalysisResult(df, fits, crit, tuple(overlays), y,
                          title or f"{dof}: describing function", dict(meta or {}))


def _describing_function(inp, out, dof, input_domain, output_domain, estimator="auto",
                         **kw) -> DescribingFunction:
    """The multisine lines when the input supports them (``estimator="lines"`` insists),
    else (or with ``"fir"``) the any-input estimate of :mod:`stewart_emulator.analysis.
    spectral`; the choice and its reason
    (:func:`~stewart_emulator.analysis.estimator_choice.choose_estimator`) are in the
    result's ``extra["estimator_choice"]``."""
    from stewart_emulator.analysis.estimator_choice import choose_estimator
    from stewart_emulator.analysis.spectral import estimate_any

    t_in, u = np.asarray(inp[0], float), np.asarray(inp[1], float)
    nyq = 0.45 / max(float(np.median(np.diff(t_in))),
                     float(np.median(np.diff(np.asarray(out[0], float)))))
    choice = choose_estimator(t_in, u, input_domain, requested=estimator,
                              period_s=kw.get("period_s"),
                              skip_periods=kw.get("skip_periods", 0), max_freq_hz=nyq)
    if choice.estimator == "fir":
        df = estimate_any(inp, out, dof, input_domain, output_domain,
                          confidence=kw.get("confidence", 0.95))
    else:
        if "min_line_db" not in kw and kw.get("excitation") is None:
            kw["excitation"] = choice.excitation
        df = estimate_describing_function(inp, out, dof, input_domain, output_domain, **kw)
    df.extra["estimator_choice"] = choice.to_json()
    return df


DELAY_FIT_KEYS = ("delay_given_fb", "delay_fitted_fb")


def delay_fit_of(fits: dict):
    """The delay fit of a ``fits`` mapping: fb held (``delay_given_fb``) or fitted
    (``delay_fitted_fb``); None when neither is there.  Works on fit objects and JSON dicts."""
    for k in DELAY_FIT_KEYS:
        if k in fits:
            return fits[k]
    return None


def _model_fb(model, dof: str) -> float | None:
    if model is None:
        return None
    i = model.find("platform_filter", dof)
    return float(model.blocks[i].fb_hz) if i is not None else math.inf


def dense_freq(freq_hz: np.ndarray, n: int = 200) -> np.ndarray:
    """Log-spaced frequencies (Hz) spanning the lines with a margin."""
    lo, hi = float(np.min(freq_hz)), float(np.max(freq_hz))
    return np.logspace(math.log10(lo / 1.5), math.log10(hi * 1.5), n)


# --- plots -----------------------------------------------------------------------------------


def _domain_label(df: DescribingFunction) -> str:
    unit = position_unit(df.dof) + DOMAIN_UNIT.get(domain_order(df.domain), "")
    return f"{df.domain} ({unit} per {unit})"


def plot_bode(dfs: Sequence[DescribingFunction], overlays: Sequence[Overlay] = (), fig=None,
              title: str = "", labels: Sequence[str] | None = None):
    """Gain (dB) and phase (deg) against frequency (Hz) with 95% interval bars."""
    fig = fig or pyplot().figure(figsize=(8, 6.5))
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    for i, df in enumerate(dfs):
        lab = labels[i] if labels else f"measured {df.dof}"
        _bode_points(ax_g, ax_p, df, lab, f"C{i}")
    for j, ov in enumerate(overlays):
        ph = np.degrees(np.unwrap(np.angle(ov.response)))
        ph = _align_phase(ph, ov.freq_hz, dfs[0]) if dfs else ph
        style = dict(color=f"C{len(dfs) + j}", lw=1.3, ls=("-", "--", ":", "-.")[j % 4])
        ax_g.semilogx(ov.freq_hz, 20 * np.log10(np.abs(ov.response)), label=ov.label, **style)
        ax_p.semilogx(ov.freq_hz, ph, **style)
    ax_g.set_ylabel("gain (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    for ax in (ax_g, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    ax_g.legend(fontsize=8, loc="lower left")
    sub = _domain_label(dfs[0]) if dfs else ""
    fig.suptitle(f"{title or 'Describing function'}\n{sub}; bars: 95% intervals; hollow: "
                 "coherence < 0.5", fontsize=10, wrap=True)
    fig.tight_layout()
    return fig


def _bode_points(ax_g, ax_p, df: DescribingFunction, label: str, color: str) -> None:
    g_db = 20 * np.log10(np.maximum(df.gain, 1e-12))
    lo = 20 * np.log10(np.maximum(df.gain_ci95[:, 0], 1e-12))
    hi = 20 * np.log10(np.maximum(df.gain_ci95[:, 1], 1e-12))
    lo = np.maximum(lo, g_db - 40)
    ph = df.phase_deg
    good = df.coherence >= 0.5
    for mask, face in ((good, color), (~good, "none")):
        if not np.any(mask):
            continue
        ax_g.errorbar(df.freq_hz[mask], g_db[mask], yerr=[g_db[mask] - lo[mask],
                      hi[mask] - g_db[mask]], fmt="o", color=color, mfc=face, ms=5,
                      capsize=3, label=label if face == color else None)
        ax_p.errorbar(df.freq_hz[mask], ph[mask], yerr=[ph[mask] - df.phase_ci95_deg[mask, 0],
                      df.phase_ci95_deg[mask, 1] - ph[mask]], fmt="o", color=color, mfc=face,
                      ms=5, capsize=3)
    ax_g.set_xscale("log")


def _align_phase(ph: np.ndarray, f: np.ndarray, df: DescribingFunction) -> np.ndarray:
    """Shift an overlay's phase by whole turns to meet the measured lowest line."""
    ref = np.interp(df.freq_hz[0], f, ph)
    return ph - 360.0 * np.round((ref - df.phase_deg[0]) / 360.0)


def reconstruct(df: DescribingFunction, t_s: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """Periodic signal ``sum Re(c e^{j w (t - t0)})`` from line coefficients."""
    tau = np.asarray(t_s) - float(df.extra.get("t0_s", 0.0))
    w = 2 * np.pi * df.freq_hz
    return np.real(np.exp(1j * np.outer(tau, w)) @ coef)


def plot_time(res: AnalysisResult, fig=None, n_periods: int = 2):
    """Output samples against the input's lines and the delay fit's prediction."""
    df = res.df
    fig = fig or pyplot().figure(figsize=(9, 4))
    ax = fig.add_subplot(1, 1, 1)
    t0 = float(df.extra.get("t0_s", 0.0))
    t1 = t0 + n_periods * df.period_s
    u_coef = np.asarray(df.extra.get("u_coef"))
    n = domain_order(df.extra.get("output_domain", df.domain)) - domain_order(
        df.extra.get("input_domain", df.domain))
    u_out = u_coef * (2j * np.pi * df.freq_hz) ** n  # the input in the output's domain
    tt = np.linspace(t0, t1, 2000)
    unit = position_unit(df.dof) + DOMAIN_UNIT.get(domain_order(
        df.extra.get("output_domain", df.domain)), "")
    if res.output is not None:
        t, y = res.output
        m = (t >= t0) & (t <= t1)
        ax.plot(t[m] - t0, y[m] - np.mean(y[m]), ".", ms=1.5, color="0.3",
                label="measured output")
    ax.plot(tt - t0, reconstruct(df, tt, u_out), color="C0", lw=1, label="input (lines)")
    fit = delay_fit_of(res.fits)
    if fit is not None:
        ax.plot(tt - t0, reconstruct(df, tt, u_out * fit.response(df.freq_hz)), color="C1",
                lw=1, label=f"fit fb {fit.fb_hz:.3g} Hz, τ {1e3 * fit.tau_s:.1f} ms")
    ax.set_xlabel(f"time since the first whole period (s), period {df.period_s:g} s")
    ax.set_ylabel(f"{df.dof} {df.extra.get('output_domain', df.domain)} ({unit})")
    ax.set_title(f"{res.title}: time domain, {n_periods} periods", fontsize=10, wrap=True)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


# --- HTML ------------------------------------------------------------------------------------


from stewart_emulator.analysis.page import html_table, write_html  # noqa: E402  (moved there)


def lines_table(df: DescribingFunction) -> str:
    rows = [{"f (Hz)": float(f), "ω (rad/s)": float(2 * np.pi * f),
             "gain": float(df.gain[i]), "gain 95%": [float(x) for x in df.gain_ci95[i]],
             "phase (deg)": float(df.phase_deg[i]),
             "phase 95%": [float(x) for x in df.phase_ci95_deg[i]],
             "coherence": float(df.coherence[i])} for i, f in enumerate(df.freq_hz)]
    return html_table(rows, f"Describing function {df.dof}: {df.n_periods} periods of "
                            f"{df.period_s:g} s; noise ratio {df.noise_ratio:.3g}")


def headline(doc: dict) -> list[str]:
    """The delay fits and the criterion in words, from an ``analyse`` JSON document: what the
    terminal prints under the lines and what the report heads with."""
    d = delay_fit_of(doc["fits"])
    f = doc["fits"]["first_order_delay"]
    how = "held" if "delay_given_fb" in doc["fits"] else "fitted"
    out = [f"delay with fb {d['fb_hz']:.3g} Hz ({how}): tau {1e3 * d['tau_s']:.1f} ms "
           f"[{1e3 * d['ci95'][0]:.1f}, {1e3 * d['ci95'][1]:.1f}]",
           f"first order + delay: t_b {1e3 * f['t_b_s']:.2f} ms, tau {1e3 * f['tau_s']:.1f} ms"]
    if "criterion" in doc:
        c = doc["criterion"]
        out.append(f"{c['criterion']}: inside the best region up to "
                   f"{c['max_omega_inside_rad_s']:.3g} rad/s")
    return out


def write_report(res: AnalysisResult, out_dir: str | Path, notes: Sequence[str] = ()) -> Path:
    """One self-contained HTML page for an :class:`AnalysisResult`; ``notes`` (warnings of
    the command's) come first."""
    fits = [{"fit": k, **{kk: vv for kk, vv in v.to_dict().items()
                          if not isinstance(vv, dict)}} for k, v in res.fits.items()]
    tables = [lines_table(res.df)] + [html_table([f], "fit") for f in fits]
    figs = {"bode": res.plot_bode()}
    page_notes = [f"{k}: {v}" for k, v in res.meta.items() if k != "truncated"]
    choice = res.df.extra.get("estimator_choice")
    if choice:
        page_notes.insert(0, f"estimator {choice['estimator']} ({choice['requested']}): "
                             f"{choice['reason']}")
    cut = res.meta.get("truncated")
    if cut:  # a bag cut off mid-record: said first (io/truncation.py)
        page_notes.insert(0, f"Warning: {cut['text']}")
    if res.df.extra.get("estimator", "lines") == "lines":
        figs["time_domain"] = res.plot_time()  # a periodic input's lines over its periods
    else:
        from stewart_emulator.analysis.spectral import estimator_note
        page_notes.insert(0, estimator_note(res.df))
    if res.criterion is not None:
        figs["nichols"] = res.plot_nichols()
        c = res.criterion
        page_notes.append(f"criterion {c.criterion.name}: {c.criterion.source}")
    return write_html(out_dir, res.title, figs, tables, [*notes, *page_notes],
                      lead=headline(res.to_json()))
