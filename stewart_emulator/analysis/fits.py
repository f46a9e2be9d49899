"""Parametric fits to measured describing functions, weighted by the line uncertainties.

Public API (stable; compare/diagnose build on it)
-------------------------------------------------
``fit_model_params(df, model_fn, p0, bounds=None, *, names=None, use=None,
phase_only=False, confidence=0.95) -> ParamFit``
    General weighted complex least squares.  ``model_fn(freq_hz, *params) -> complex (m,)``.
    The residual per line is ``log(H_meas / H_model)`` split into log-gain and phase (wrapped,
    so delays never need unwrapping), each divided by its standard error (:func:`line_sigmas`).
    ``p0`` may be one start ``(k,)`` or several ``(n, k)`` (best taken).

``fit_delay_given_fb(df, fb_hz, ...) -> DelayFit``
    The paper's Table 5 procedure: ``H = 1 / (1 + s / (2 pi fb))^2 e^{-tau s}`` with ``fb``
    held, ``tau`` fitted to the phase.

``fit_fb_and_delay(df) -> DelayFit``
    Both ``fb`` and ``tau`` fitted (gain and phase), when no break frequency is known.

``fit_first_order_delay(df) -> FirstOrderDelayFit``
    The paper's Table 4 procedure: ``H = 1 / (t_b s + 1) e^{-tau s}`` (gain and phase).

``line_sigmas(df) -> (sigma_log_gain, sigma_phase_rad)``
    Per-line standard errors used as weights.

Every result is a frozen dataclass with 95% intervals, ``response(freq_hz)`` for overlays and
``to_dict()`` for JSON.  Intervals come from the covariance of the weighted fit, inflated by
the reduced chi-square when the model misfits (``max(1, chi2_red)``), with Student t
quantiles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core import lsq
from stewart_emulator.core.quantiles import norm_ppf
from stewart_emulator.errors import AnalysisError

#: Relative standard error below which no line is trusted (noise-free simulations).
SIGMA_FLOOR = 1e-6

ModelFn = Callable[..., np.ndarray]


# --- model responses -------------------------------------------------------------------------


def platform_filter_response(freq_hz: np.ndarray, fb_hz: float) -> np.ndarray:
    """``1 / (1 + s / (2 pi fb))^2`` at ``s = j 2 pi f`` (paper Eq. 1)."""
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    return 1.0 / (1.0 + s / (2 * np.pi * fb_hz)) ** 2


def reduced_model_response(freq_hz: np.ndarray, fb_hz: float, tau_s: float) -> np.ndarray:
    """Paper Eq. 9: platform filter times ``e^{-tau s}``."""
    f = np.asarray(freq_hz, dtype=float)
    return platform_filter_response(f, fb_hz) * np.exp(-2j * np.pi * f * tau_s)


def first_order_delay_response(freq_hz: np.ndarray, t_b_s: float, tau_s: float) -> np.ndarray:
    """``1 / (t_b s + 1) e^{-tau s}`` (paper Table 4 model)."""
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    return np.exp(-s * tau_s) / (t_b_s * s + 1.0)


# --- weights ---------------------------------------------------------------------------------


def line_sigmas(df: DescribingFunction) -> tuple[np.ndarray, np.ndarray]:
    """Standard errors of log-gain (-) and phase (rad) per line.

    The larger of the period-to-period estimate (``gain_se``, ``phase_se_deg``) and the one
    implied by the output noise floor (``response_se_floor``), so that a lucky small scatter
    over few periods never gives a line an excessive weight.  Falls back to the 95% intervals
    when the standard errors are absent; floored at :data:`SIGMA_FLOOR`.
    """
    gain = np.maximum(df.gain, 1e-300)
    if df.gain_se is not None and df.phase_se_deg is not None:
        sg = np.asarray(df.gain_se) / gain
        sp = np.radians(np.asarray(df.phase_se_deg))
    else:
        q = float(norm_ppf(0.975))
        sg = (df.gain_ci95[:, 1] - df.gain_ci95[:, 0]) / (2 * q) / gain
        sp = np.radians(df.phase_ci95_deg[:, 1] - df.phase_ci95_deg[:, 0]) / (2 * q)
    if df.response_se_floor is not None:
        fl = np.asarray(df.response_se_floor) / gain / math.sqrt(2.0)
        sg, sp = np.maximum(sg, fl), np.maximum(sp, fl)
    sg = np.where(np.isfinite(sg), sg, 1e6)
    sp = np.where(np.isfinite(sp), sp, 1e6)
    return np.maximum(sg, SIGMA_FLOOR), np.maximum(sp, SIGMA_FLOOR)


# --- general fitter --------------------------------------------------------------------------


@dataclass(frozen=True)
class ParamFit:
    """Result of :func:`fit_model_params`.

    Attributes
    ----------
    names : parameter names.
    values : (k,) estimates.
    ci95 : (k, 2) intervals at ``confidence``.
    cov : (k, k) covariance (inflated by ``max(1, chi2_red)``).
    chi2_red : weighted residual sum of squares over its degrees of freedom.
    dof : residual degrees of freedom.
    rms_gain_db, rms_phase_deg : unweighted residual RMS over the lines used.
    success : optimiser converged.
    """

    names: tuple[str, ...]
    values: np.ndarray
    ci95: np.ndarray
    cov: np.ndarray
    chi2_red: float
    dof: int
    rms_gain_db: float
    rms_phase_deg: float
    success: bool
    model_fn: ModelFn = field(repr=False, compare=False, default=None)  # type: ignore[assignment]
    confidence: float = 0.95

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        """The fitted model's complex response at ``freq_hz``."""
        return self.model_fn(np.asarray(freq_hz, dtype=float), *self.values)

    def __getitem__(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def ci(self, name: str) -> tuple[float, float]:
        i = self.names.index(name)
        return float(self.ci95[i, 0]), float(self.ci95[i, 1])

    def to_dict(self) -> dict:
        d = {n: float(v) for n, v in zip(self.names, self.values)}
        d["ci95"] = {n: [float(a), float(b)] for n, (a, b) in zip(self.names, self.ci95)}
        d.update(chi2_red=float(self.chi2_red), rms_gain_db=float(self.rms_gain_db),
                 rms_phase_deg=float(self.rms_phase_deg))
        return d


def _residual_fn(df: DescribingFunction, model_fn: ModelFn, use: np.ndarray,
                 phase_only: bool) -> Callable[[np.ndarray], np.ndarray]:
    f, h = df.freq_hz[use], df.response[use]
    sg, sp = (s[use] for s in line_sigmas(df))
    h = np.where(np.isfinite(h) & (np.abs(h) > 0), h, 1e-300)

    def residual(p: np.ndarray) -> np.ndarray:
        hm = np.asarray(model_fn(f, *p), dtype=complex)
        hm = np.where(np.isfinite(hm) & (np.abs(hm) > 0), hm, 1e-300)
        r = np.log(h / hm)
        out = r.imag / sp if phase_only else np.concatenate([r.real / sg, r.imag / sp])
        return np.nan_to_num(out, nan=1e6, posinf=1e6, neginf=-1e6)

    return residual


def fit_model_params(
    df: DescribingFunction, model_fn: ModelFn, p0: Sequence[float] | np.ndarray,
    bounds: tuple[Sequence[float], Sequence[float]] | None = None, *,
    names: Sequence[str] | None = None, use: np.ndarray | None = None,
    phase_only: bool = False, confidence: float = 0.95,
) -> ParamFit:
    """Weighted least squares of ``model_fn`` to a describing function.

    Parameters
    ----------
    df : the measurement.
    model_fn : ``model_fn(freq_hz, *params) -> complex array`` (output over input).
    p0 : start ``(k,)`` or several starts ``(n, k)``; the best converged fit is kept.
    bounds : ``(lower, upper)`` sequences of length k (default unbounded).
    names : parameter names (default ``p0``, ``p1``, ...).
    use : boolean mask (m,) of the lines to fit (default all).
    phase_only : fit the phase alone (e.g. a delay with the rest of the model fixed).
    confidence : interval level.

    Raises
    ------
    AnalysisError : fewer residuals than parameters.
    """
    starts = np.atleast_2d(np.asarray(p0, dtype=float))
    k = starts.shape[1]
    names = tuple(names) if names is not None else tuple(f"p{i}" for i in range(k))
    use = np.ones(df.freq_hz.shape, bool) if use is None else np.asarray(use, bool)
    n_res = int(use.sum()) * (1 if phase_only else 2)
    if n_res <= k:
        raise AnalysisError(f"{n_res} residuals cannot determine {k} parameters")
    lo, hi = (np.full(k, -np.inf), np.full(k, np.inf)) if bounds is None else (
        np.asarray(bounds[0], float), np.asarray(bounds[1], float))
    residual = _residual_fn(df, model_fn, use, phase_only)
    best = lsq.fit(residual, starts, lo, hi, x_scale="jac")
    if best is None:
        raise AnalysisError("no start point of the fit could be evaluated")
    return _param_fit(df, model_fn, best, names, use, confidence)


def _param_fit(df, model_fn, r: lsq.LsqResult, names, use, confidence) -> ParamFit:
    dof, chi2_red, cov = r.dof, r.reduced_chi2, r.covariance()
    half = r.half_widths(confidence, student=True)
    x = r.z
    hm = np.asarray(model_fn(df.freq_hz[use], *x), dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = np.log(df.response[use] / hm)
    lr = np.where(np.isfinite(lr), lr, 0.0)
    return ParamFit(
        names=names, values=x.copy(), ci95=np.stack([x - half, x + half], axis=1),
        cov=cov, chi2_red=chi2_red, dof=dof,
        rms_gain_db=float(np.sqrt(np.mean((20 / math.log(10) * lr.real) ** 2))),
        rms_phase_deg=float(np.sqrt(np.mean(np.degrees(lr.imag) ** 2))),
        success=bool(r.success), model_fn=model_fn, confidence=confidence)


# --- delay with fb known (Table 5) -----------------------------------------------------------


@dataclass(frozen=True)
class DelayFit:
    """``H = platform_filter(fb) e^{-tau s}`` fitted to a describing function.

    Attributes
    ----------
    fb_hz : break frequency (held, or fitted when ``fb_ci95`` is set).
    tau_s : delay (s).
    ci95 : (lo, hi) interval of ``tau_s`` (s).
    tau_se_s : standard error of ``tau_s`` (s).
    chi2_red, rms_phase_deg : fit quality.
    n_lines : lines used.
    fb_ci95 : interval of ``fb_hz`` when fitted, else None.
    """

    fb_hz: float
    tau_s: float
    ci95: tuple[float, float]
    tau_se_s: float
    chi2_red: float
    rms_phase_deg: float
    n_lines: int
    fb_ci95: tuple[float, float] | None = None

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        return reduced_model_response(freq_hz, self.fb_hz, self.tau_s)

    def to_dict(self) -> dict:
        d = {"fb_hz": self.fb_hz, "tau_s": self.tau_s, "ci95": list(self.ci95),
             "tau_se_s": self.tau_se_s, "chi2_red": self.chi2_red,
             "rms_phase_deg": self.rms_phase_deg, "n_lines": self.n_lines}
        if self.fb_ci95 is not None:
            d["fb_ci95"] = list(self.fb_ci95)
        return d


def _delay_grid_start(df: DescribingFunction, base: np.ndarray, sp: np.ndarray,
                      tau_max_s: float) -> float:
    """Delay (s) minimising the weighted wrapped phase error on a 0.5 ms grid."""
    grid = np.arange(-0.05, tau_max_s, 5e-4)
    w = 1.0 / sp ** 2
    ph = np.angle(df.response / base)[None, :] + 2 * np.pi * df.freq_hz[None, :] * grid[:, None]
    cost = np.sum(w[None, :] * (1.0 - np.cos(ph)), axis=1)
    return float(grid[np.argmin(cost)])


def fit_delay_given_fb(df: DescribingFunction, fb_hz: float, *, tau_max_s: float = 0.5,
                       use: np.ndarray | None = None, confidence: float = 0.95) -> DelayFit:
    """Delay of ``platform_filter(fb_hz) e^{-tau s}`` fitted to the phase, fb held.

    Parameters
    ----------
    df : measurement.
    fb_hz : break frequency (Hz) held fixed; ``inf`` for a pure delay.
    tau_max_s : upper end of the delay search (s).
    use : mask of the lines to fit.

    Raises
    ------
    AnalysisError : fewer than two lines.
    """
    use = np.ones(df.freq_hz.shape, bool) if use is None else np.asarray(use, bool)
    if use.sum() < 2:
        raise AnalysisError("a delay fit needs at least two lines")
    sub = _subset(df, use)
    fb = float(fb_hz)
    base = np.ones(sub.freq_hz.shape, complex) if math.isinf(fb) else platform_filter_response(
        sub.freq_hz, fb)
    sp = line_sigmas(sub)[1]
    tau0 = _delay_grid_start(sub, base, sp, tau_max_s)
    fn = (lambda f, tau: np.exp(-2j * np.pi * f * tau)) if math.isinf(fb) else (
        lambda f, tau: reduced_model_response(f, fb, tau))
    r = fit_model_params(sub, fn, [tau0], ([-1.0], [10.0]), names=("tau_s",), phase_only=True,
                         confidence=confidence)
    lo, hi = r.ci("tau_s")
    return DelayFit(fb_hz=fb, tau_s=r["tau_s"], ci95=(lo, hi),
                    tau_se_s=float(np.sqrt(r.cov[0, 0])), chi2_red=r.chi2_red,
                    rms_phase_deg=r.rms_phase_deg, n_lines=int(use.sum()))


def fit_fb_and_delay(df: DescribingFunction, *, use: np.ndarray | None = None,
                     confidence: float = 0.95) -> DelayFit:
    """Break frequency and delay of the paper's Eq. 9 model, both fitted (gain and phase)."""
    sp = line_sigmas(df)[1]
    starts = []
    for fb in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0):
        tau0 = _delay_grid_start(df, platform_filter_response(df.freq_hz, fb), sp, 0.5)
        starts.append([math.log(fb), tau0])
    r = fit_model_params(df, lambda f, lfb, tau: reduced_model_response(f, math.exp(lfb), tau),
                         np.array(starts), ([math.log(0.05), -1.0], [math.log(1000.0), 10.0]),
                         names=("log_fb", "tau_s"), use=use, confidence=confidence)
    lo, hi = r.ci("tau_s")
    flo, fhi = r.ci("log_fb")
    return DelayFit(fb_hz=math.exp(r["log_fb"]), tau_s=r["tau_s"], ci95=(lo, hi),
                    tau_se_s=float(np.sqrt(r.cov[1, 1])), chi2_red=r.chi2_red,
                    rms_phase_deg=r.rms_phase_deg, n_lines=int(df.freq_hz.shape[0]),
                    fb_ci95=(math.exp(min(flo, 700.0)), math.exp(min(fhi, 700.0))))


# --- first order + delay (Table 4) -----------------------------------------------------------


@dataclass(frozen=True)
class FirstOrderDelayFit:
    """``H = 1 / (t_b s + 1) e^{-tau s}`` fitted to gain and phase.

    Attributes
    ----------
    t_b_s, tau_s : time constant and delay (s).
    t_b_ci95, tau_ci95 : intervals (s).
    chi2_red, rms_gain_db, rms_phase_deg : fit quality.
    n_lines : lines used.
    """

    t_b_s: float
    tau_s: float
    t_b_ci95: tuple[float, float]
    tau_ci95: tuple[float, float]
    chi2_red: float
    rms_gain_db: float
    rms_phase_deg: float
    n_lines: int
    gain: float = 1.0
    gain_ci95: tuple[float, float] = (1.0, 1.0)

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        return self.gain * first_order_delay_response(freq_hz, self.t_b_s, self.tau_s)

    def to_dict(self) -> dict:
        return {"t_b_s": self.t_b_s, "tau_s": self.tau_s, "t_b_ci95": list(self.t_b_ci95),
                "tau_ci95": list(self.tau_ci95), "gain": self.gain,
                "gain_ci95": list(self.gain_ci95), "chi2_red": self.chi2_red,
                "rms_gain_db": self.rms_gain_db, "rms_phase_deg": self.rms_phase_deg,
                "n_lines": self.n_lines}


def fit_first_order_delay(df: DescribingFunction, *, use: np.ndarray | None = None,
                          confidence: float = 0.95, with_gain: bool = False
                          ) -> FirstOrderDelayFit:
    """The paper's Table 4 fit: first-order lag ``t_b`` plus delay ``tau``, both >= 0.

    ``with_gain`` also fits a static gain ``K`` (``K e^{-tau s} / (t_b s + 1)``): a response
    whose gain sits a fraction of a percent above one over the band (the full model's PD loop
    does) would otherwise be read as a smaller ``t_b``; with ``t_b`` below a millisecond that
    is the whole estimate.
    """
    sp = line_sigmas(df)[1]
    starts = []
    for t_b in (0.0, 0.003, 0.01, 0.03, 0.1, 0.3):
        base = 1.0 / (2j * np.pi * df.freq_hz * t_b + 1.0)
        start = [t_b, max(_delay_grid_start(df, base, sp, 0.5), 0.0)]
        starts.append(start + [1.0] if with_gain else start)
    if with_gain:
        r = fit_model_params(
            df, lambda f, t_b, tau, k: k * first_order_delay_response(f, t_b, tau),
            np.array(starts), ([0.0, 0.0, 0.0], [10.0, 10.0, 10.0]),
            names=("t_b_s", "tau_s", "gain"), use=use, confidence=confidence)
    else:
        r = fit_model_params(df, first_order_delay_response, np.array(starts),
                             ([0.0, 0.0], [10.0, 10.0]), names=("t_b_s", "tau_s"), use=use,
                             confidence=confidence)
    n = int(df.freq_hz.shape[0] if use is None else np.sum(use))
    tb_lo, tb_hi = r.ci("t_b_s")
    gain = (r["gain"], r.ci("gain")) if with_gain else (1.0, (1.0, 1.0))
    return FirstOrderDelayFit(
        t_b_s=r["t_b_s"], tau_s=r["tau_s"], t_b_ci95=(max(tb_lo, 0.0), tb_hi),
        tau_ci95=r.ci("tau_s"), chi2_red=r.chi2_red, rms_gain_db=r.rms_gain_db,
        rms_phase_deg=r.rms_phase_deg, n_lines=n, gain=gain[0], gain_ci95=gain[1])


def _subset(df: DescribingFunction, use: np.ndarray) -> DescribingFunction:
    """The describing function restricted to the lines in ``use``."""
    from dataclasses import replace

    def pick(a):
        return None if a is None else np.asarray(a)[use]

    return replace(df, freq_hz=df.freq_hz[use], response=df.response[use],
                   per_period=df.per_period[:, use], gain_ci95=df.gain_ci95[use],
                   phase_ci95_deg=df.phase_ci95_deg[use], coherence=df.coherence[use],
                   input_amplitude=df.input_amplitude[use], gain_se=pick(df.gain_se),
                   phase_se_deg=pick(df.phase_se_deg),
                   response_se_floor=pick(df.response_se_floor))


subset_lines = _subset
