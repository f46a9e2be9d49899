"""Describing functions of periodic (multisine) test signals, with honest uncertainty.

Public API (stable; other analysis modules build on it)
-------------------------------------------------------
``estimate_describing_function(inp, out, dof, input_domain="position",
output_domain="position", *, domain=None, excitation=None, period_s=None, skip_periods=0,
min_line_db=20.0, confidence=0.95) -> DescribingFunction``
    Output over input at the excited lines.  ``inp`` and ``out`` are ``(t_s, x)`` pairs (or
    single-column :class:`~stewart_emulator.core.series.TimeSeries`) with their *own* stamps
    and rates; jitter is fine.  Nothing about the test signal needs to be known.

``find_excitation(t_s, x, *, period_s=None, ...) -> Excitation``
    Period (from the input spectrum), excited lines (bins well above the input's noise floor)
    and the whole periods of the steady part (fade-in/out skipped).

``find_period(t_s, x) -> float``
    The input's period (s) from its spectral lines, refined by the phase drift across periods.

``line_coefficients(t_s, x, freq_hz, t0_s, period_s, n_periods) -> (p, m) complex``
    Least-squares sinusoid fit per whole period (any stamps): ``x ~ Re(c e^{j w (t - t_p)})``.

Domain helpers (what the CLI and the analyser node use)
    ``dof_signal(series, dof) -> (t_s, x, domain)`` picks the right conversion from the field
    names: pose (position), IMU (translations: specific force rotated to the neutral frame less
    gravity = acceleration; rotations: body rates turned into Euler-angle rates = velocity),
    twist (velocity), accel (acceleration).  ``imu_linear_accel_m_s2``,
    ``imu_euler_rates_rad_s`` do the IMU conversions explicitly.
    ``domain_order(domain)`` -> 0, 1, 2; ``to_domain(c, freq_hz, src, dst)`` converts complex
    line amplitudes analytically by ``(j w)^n``.

``describing_function_from_response(dof, freq_hz, response) -> DescribingFunction``
    An exact DF from a known response (model predictions, criterion checks).

``describing_function_to_json(df) -> dict``
    The ``lines`` / ``noise_ratio`` part of ``analyse --json`` (INTERFACE.md).

Method
------
1. Period: peaks of the input spectrum (Hann window, weighted to the acceleration domain, where
   the test signals are flat), their common fundamental, refined from the phase drift of the
   strongest line over the record.
2. Steady part: a moving variance over one period is constant wherever the input is periodic;
   the longest run within ``steady_tol`` of its maximum holds the whole periods used.
3. Lines: harmonics of the period whose input power (mean over the periods) is
   ``min_line_db`` above the input's local noise floor (lower quartile of the neighbouring
   harmonics).
4. Per period and per signal, a least-squares fit of DC, a trend and the lines at the signal's
   own stamps; ``H = mean(Y) / mean(U)`` converted to one derivative domain per line.
5. Uncertainty: one line covariance (:func:`line_variance`, the same that ``compare`` and
   ``diagnose`` use): the spread of the output's line values over the periods, in the
   output's own domain (where its noise is white), pooled over nearby lines; circular, half
   of it along ``H`` (gain) and half across (phase); Student t with the pooled degrees of
   freedom gives the 95% intervals (``docs/statistics.md`` shows their coverage).  With one
   period only, the output noise at the neighbouring non-excited harmonics gives them
   instead.  Low SNR gives wide intervals (phase up to +-180 deg).
6. Noise: output power at non-excited harmonics up to three times the highest line (in the
   acceleration domain) over the total gives the AGARD-AR-144 noise ratio; per line, the
   neighbouring non-excited power gives the coherence ``S / (S + N)``.

Where it lives: steps 1-3 (period, steady part, lines; ``find_excitation``, ``find_period``,
``line_coefficients``) in :mod:`~stewart_emulator.analysis.excitation`; the domains and the
DOF of a recorded series (``dof_signal``, ``to_domain``, ...) in
:mod:`~stewart_emulator.analysis.domains`; steps 4-6 here.  Every name of the API above can
be imported from this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stewart_emulator.analysis.domains import (  # noqa: F401  (re-exported: the public API)
    DOMAINS, dof_signal, domain_order, imu_euler_rates_rad_s, imu_linear_accel_m_s2,
    most_excited_dof, to_domain)
from stewart_emulator.analysis.excitation import (  # noqa: F401  (re-exported)
    BAND_FACTOR, Excitation, _as_pair, _harmonic_spectrum, covered_periods, find_excitation,
    design_variance_factor, find_period, line_coefficients)
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.dofs import dof_index
from stewart_emulator.core.quantiles import chi2_ppf, norm_ppf, t_ppf
from stewart_emulator.errors import AnalysisError

#: Highest harmonic of the top line included in the noise-ratio band.
NOISE_BAND_HARMONICS = 3
#: Non-excited neighbours per side used for a line's noise floor.
FLOOR_NEIGHBOURS = 4


# --- line estimates --------------------------------------------------------------------------


def _quantile(confidence: float, dof: float) -> float:
    return float(t_ppf(0.5 + confidence / 2, dof)) if math.isfinite(dof) else float(
        norm_ppf(0.5 + confidence / 2))


@dataclass(frozen=True)
class _Noise:
    """Output noise seen at the non-excited harmonics."""

    floor: np.ndarray        # (m,) per-period noise power at each line (output domain)
    floor_dof: float
    noise_ratio: float
    nonexcited_power: float  # acceleration domain
    spectrum_freq_hz: np.ndarray
    spectrum_power: np.ndarray  # acceleration domain, mean over periods
    excited: np.ndarray


def _output_noise(t: np.ndarray, y: np.ndarray, t0: float, period: float, n_per: int,
                  harmonics: np.ndarray, out_domain: str) -> _Noise:
    spec = _harmonic_spectrum(t, y, t0, period, n_per)
    kmax = min(spec.shape[1] - 1, NOISE_BAND_HARMONICS * int(harmonics.max()))
    pw = np.mean(np.abs(spec[:, : kmax + 1]) ** 2, axis=0)
    k_all = np.arange(kmax + 1)
    excited = np.isin(k_all, harmonics)
    idle = np.flatnonzero(~excited & (k_all >= 1))
    floor = np.array([_neighbour_floor(pw, idle, k) for k in harmonics])
    acc_w = (2 * np.pi * k_all / period) ** (2 * (2 - domain_order(out_domain)))
    pacc = pw * acc_w
    p_ex, p_idle = float(pacc[excited].sum()), float(pacc[idle].sum())
    total = p_ex + p_idle
    return _Noise(floor=floor, floor_dof=2.0 * min(2 * FLOOR_NEIGHBOURS, max(idle.size, 1))
                  * n_per, noise_ratio=p_idle / total if total > 0 else 1.0,
                  nonexcited_power=p_idle, spectrum_freq_hz=k_all / period,
                  spectrum_power=pacc, excited=excited)


def _neighbour_floor(pw: np.ndarray, idle: np.ndarray, k: int) -> float:
    """Mean power of the nearest non-excited harmonics around ``k``."""
    if idle.size == 0:
        return 0.0
    near = idle[np.argsort(np.abs(idle - k), kind="stable")[: 2 * FLOOR_NEIGHBOURS]]
    return float(np.mean(pw[near]))


def estimate_describing_function(
    inp: Any, out: Any, dof: str, input_domain: str = "position",
    output_domain: str = "position", *, domain: str | None = None,
    excitation: Excitation | None = None, period_s: float | None = None,
    skip_periods: int = 0, min_line_db: float = 20.0, confidence: float = 0.95,
    drop_transient: bool = True,
) -> DescribingFunction:
    """Describing function of ``out`` over ``inp`` at the lines excited in ``inp``.

    Parameters
    ----------
    inp, out : ``(t_s, x)`` pairs (s, and m / rad / their derivatives) or one-column
        TimeSeries; each with its own stamps and rate.  Both must share a clock.
    dof : DOF name (recorded in the result).
    input_domain, output_domain : derivative domain of ``inp`` and ``out``
        ("position", "velocity", "acceleration").
    domain : domain label of the ratio (default ``output_domain``); the ratio of one LTI
        system is the same in every domain once both sides are converted, which is done per
        line analytically by ``(j w)^n``.
    excitation : reuse a previous :func:`find_excitation` (e.g. the same input, other DOFs).
    period_s, skip_periods, min_line_db : passed to :func:`find_excitation`.
    confidence : level of the intervals (0.95).
    drop_transient : drop the first period when its response differs from the later ones by
        more than the output noise allows (chi-square test at 99.9%; the system's transient
        after the fade-in; needs three periods or more).

    Returns
    -------
    DescribingFunction : with 95% intervals, coherence, standard errors and the noise ratio.
        ``extra`` holds ``harmonic``, ``t0_s``, ``line_db``, ``u_coef`` / ``y_coef`` (mean
        complex line amplitudes of input and output in their own domains, phase referred to
        the start of each period) and the
        acceleration-domain output ``spectrum_freq_hz`` / ``spectrum_power`` /
        ``spectrum_excited`` (for distortion analyses).

    Raises
    ------
    AnalysisError : non-periodic input, no lines, the output covers no whole period, ...
    """
    dof_index(dof)
    t_in, u = _as_pair(inp, "input")
    t_out, y = _as_pair(out, "output")
    nyq = 0.45 / max(float(np.median(np.diff(t_in))), float(np.median(np.diff(t_out))))
    exc = excitation or find_excitation(t_in, u, input_domain, period_s=period_s,
                                        min_line_db=min_line_db, skip_periods=skip_periods,
                                        max_freq_hz=nyq)
    exc = _keep_below(exc, nyq)
    t0, n_per = covered_periods(t_out, exc)
    f = exc.freq_hz
    cu = line_coefficients(t_in, u, f, t0, exc.period_s, n_per)
    cy = line_coefficients(t_out, y, f, t0, exc.period_s, n_per)
    ok = np.all(np.isfinite(cu), axis=1) & np.all(np.isfinite(cy), axis=1)
    if not np.any(ok):
        raise AnalysisError("too few samples per period to fit the lines")
    cu, cy = cu[ok], cy[ok]
    first = np.flatnonzero(ok)[0]
    t0, n_per = t0 + first * exc.period_s, cu.shape[0]
    if drop_transient and n_per >= 3:
        later = _output_noise(t_out, y, t0 + exc.period_s, exc.period_s, n_per - 1,
                              exc.harmonic, output_domain)  # noise without period 0
        if _leading_transient(cu, cy, later.floor):
            cu, cy, t0, n_per = cu[1:], cy[1:], t0 + exc.period_s, n_per - 1
    noise = _output_noise(t_out, y, t0, exc.period_s, n_per, exc.harmonic, output_domain)
    return _assemble(dof, f, cu, cy, noise, exc, t0, input_domain, output_domain,
                     domain or output_domain, confidence)


def _leading_transient(cu: np.ndarray, cy: np.ndarray, floor: np.ndarray) -> bool:
    """True when period 0 is an outlier against periods 1.. (a start-up transient).

    The output's deviation in period 0 from the mean of the later periods, over its noise
    (the output noise floor per period, ``floor``), summed over the lines, is chi-square with
    ``2 m`` degrees of freedom for a steady system; a start-up transient exceeds its 99.9%
    point.  Needs three periods or more.
    """
    p, m = cy.shape
    if p < 3:
        return False
    y = cy / cu * np.abs(cu[1:]).mean(axis=0)  # output per unit of the mean input
    ref = y[1:].mean(axis=0)
    var = np.maximum(floor, 1e-18 * np.abs(ref) ** 2 + 1e-300) * (1.0 + 1.0 / (p - 1))
    stat = float(np.sum(2.0 * np.abs(y[0] - ref) ** 2 / var))
    return stat > float(chi2_ppf(0.999, 2 * m))


def _keep_below(exc: Excitation, max_freq_hz: float) -> Excitation:
    keep = exc.freq_hz <= max_freq_hz
    if not np.any(keep):
        raise AnalysisError("every excited line lies above the slower signal's Nyquist limit")
    return Excitation(exc.period_s, exc.harmonic[keep], exc.t0_s, exc.n_periods,
                      exc.line_db[keep])


def _assemble(dof, f, cu, cy, noise, exc, t0, in_dom, out_dom, dom, confidence):
    conv = (2j * np.pi * f) ** (domain_order(in_dom) - domain_order(out_dom))
    u_mean, y_mean = cu.mean(axis=0), cy.mean(axis=0)
    h = y_mean / u_mean * conv
    h_p = cy / cu * conv[None, :]
    p = h_p.shape[0]
    rel_floor = noise.floor / np.maximum(np.abs(u_mean) ** 2, 1e-300) * np.abs(conv) ** 2
    se_r, se_t, dof_t = _standard_errors(h, h_p, rel_floor, noise.floor_dof, cy, f, u_mean,
                                         conv, exc.period_s)
    q = _quantile(confidence, dof_t)
    gain = np.abs(h)
    gain_ci = np.stack([np.maximum(gain - q * se_r, 0.0), gain + q * se_r], axis=1)
    half = np.where(q * se_t < gain, np.degrees(np.arcsin(np.minimum(q * se_t / np.maximum(
        gain, 1e-300), 1.0))), 180.0)
    phase = np.degrees(np.unwrap(np.angle(h)))
    s_pow = np.maximum(np.abs(y_mean) ** 2 - noise.floor / p, 0.0)
    coherence = s_pow / np.maximum(s_pow + noise.floor, 1e-300)
    amp_pos = np.abs(u_mean) / (2 * np.pi * f) ** domain_order(in_dom)
    extra = {"harmonic": exc.harmonic.copy(), "t0_s": t0, "line_db": exc.line_db.copy(),
             "ci_method": "t over periods" if p >= 2 else "noise floor",
             "spectrum_freq_hz": noise.spectrum_freq_hz,
             "spectrum_power": noise.spectrum_power, "spectrum_excited": noise.excited,
             "input_domain": in_dom, "output_domain": out_dom,
             "u_coef": u_mean, "y_coef": y_mean}
    return DescribingFunction(
        dof=dof, freq_hz=f, response=h, per_period=h_p, gain_ci95=gain_ci,
        phase_ci95_deg=np.stack([phase - half, phase + half], axis=1), coherence=coherence,
        input_amplitude=amp_pos, noise_ratio=noise.noise_ratio, domain=dom,
        period_s=exc.period_s, extra=extra, gain_se=se_r,
        phase_se_deg=np.degrees(se_t / np.maximum(gain, 1e-300)), ci_dof=dof_t,
        nonexcited_power=noise.nonexcited_power, response_se_floor=np.sqrt(rel_floor / p),
        confidence=confidence)


def _standard_errors(h, h_p, rel_floor, floor_dof, cy, freq_hz, u_mean, conv, period_s):
    """Standard errors of ``h`` along (gain) and across (phase, times |h|) itself, and their
    degrees of freedom.

    With two periods or more: the one line covariance of the measurement
    (:func:`line_variance`, the spread of the output's line values over the periods in the
    output's own domain, pooled over nearby lines), circular, so that gain and phase share it:
    each component has half the complex variance.  With one period: the output noise at the
    neighbouring non-excited harmonics.
    """
    p = h_p.shape[0]
    if p >= 2:
        var_y, nu = line_variance(cy, freq_hz, np.ones(cy.shape[1]), period_s)
        se = np.sqrt(var_y / 2.0) / np.maximum(np.abs(u_mean), 1e-300) * np.abs(conv)
        return se, se.copy(), nu
    se = np.sqrt(rel_floor / 2.0)
    return se, se.copy(), float(floor_dof)


#: Lines whose frequencies lie within this factor of a line pool their noise estimate with
#: it (at least :data:`POOL_MIN` lines): noise is smooth in frequency, a variance from two or
#: three periods alone is not (its inverse has a heavy tail).
POOL_SPAN = 2.5
POOL_MIN = 3


def line_variance(per_period: np.ndarray, freq_hz: np.ndarray, white: np.ndarray,
                  period_s: float | None = None) -> tuple[np.ndarray, float]:
    """Variance of the mean over periods of per-period complex line values, and its degrees
    of freedom: the one line covariance behind every interval, band, chi-square and fit.

    ``per_period`` (p, m) line values; ``white`` (m,) the power weights that make their noise
    white (``|j w|^(2 n)`` for values divided by ``(j w)^n`` from the output's own domain, where
    the sensor's noise is white).  Each line's spread over the ``p`` periods (``p - 1``
    complex degrees of freedom), whitened, is pooled with the lines within a factor
    :data:`POOL_SPAN` in frequency (at least :data:`POOL_MIN` lines), so the variance has
    ``2 (p - 1) n_pool`` real degrees of freedom (the smallest pool counts).  The complex
    error of the mean is circular: real and imaginary parts carry half of it each.  With
    fewer than two periods the variance is NaN (no spread to see) with infinite dof.

    ``period_s`` (the lines' period, for values from :func:`line_coefficients`) takes that
    fit's own inflation of each line's variance out before pooling and puts it back after
    (:func:`~stewart_emulator.analysis.excitation.design_variance_factor`: its trend term
    nearly doubles the fundamental's variance; pooled with the lines above it unweighted,
    the fundamental's interval was a fifth too narrow).
    """
    c = np.asarray(per_period)
    p = c.shape[0]
    f = np.asarray(freq_hz, dtype=float)
    if p < 2:
        return np.full(c.shape[1], np.nan), math.inf
    var = np.sum(np.abs(c - c.mean(axis=0)) ** 2, axis=0) / (p - 1) / p
    w = np.asarray(white, dtype=float)
    if period_s is not None:
        w = w / design_variance_factor(f * period_s)
    v_white = var * w
    pooled, counts = np.empty_like(v_white), []
    for k in range(f.shape[0]):
        ratio = np.maximum(f, 1e-12) / max(f[k], 1e-12)
        near = np.flatnonzero((ratio <= POOL_SPAN) & (ratio >= 1.0 / POOL_SPAN))
        if near.size < POOL_MIN:
            near = np.argsort(np.abs(np.log(np.maximum(f, 1e-12) / max(f[k], 1e-12))),
                              kind="stable")[:min(POOL_MIN, f.shape[0])]
        pooled[k] = float(np.mean(v_white[near]))
        counts.append(near.size)
    return pooled / np.maximum(w, 1e-300), 2.0 * (p - 1) * float(min(counts))


def describing_function_from_response(dof: str, freq_hz: np.ndarray, response: np.ndarray,
                                      domain: str = "position") -> DescribingFunction:
    """An exact (noise-free) describing function from a known complex response, e.g. a model
    prediction to plot or check against a criterion; intervals have zero width."""
    f = np.asarray(freq_hz, dtype=float)
    h = np.asarray(response, dtype=complex)
    ph = np.degrees(np.unwrap(np.angle(h)))
    g = np.abs(h)
    z = np.zeros_like(f)
    return DescribingFunction(
        dof=dof, freq_hz=f, response=h, per_period=h[None, :], gain_ci95=np.stack([g, g], 1),
        phase_ci95_deg=np.stack([ph, ph], 1), coherence=np.ones_like(f),
        input_amplitude=z, noise_ratio=0.0, domain=domain, gain_se=z, phase_se_deg=z,
        response_se_floor=z)


# --- JSON ------------------------------------------------------------------------------------


def describing_function_to_json(df: DescribingFunction) -> dict:
    """``{"dof", "period_s", "domain", "lines": [...], "noise_ratio"}`` as in INTERFACE.md."""
    lines = []
    for i, f in enumerate(df.freq_hz):
        lines.append({
            "freq_hz": float(f), "gain": float(df.gain[i]), "phase_deg": float(df.phase_deg[i]),
            "gain_ci95": [float(v) for v in df.gain_ci95[i]],
            "phase_ci95_deg": [float(v) for v in df.phase_ci95_deg[i]],
            "coherence": float(df.coherence[i]),
            "input_amplitude": float(df.input_amplitude[i]),
        })
    return {"dof": df.dof, "period_s": float(df.period_s), "n_periods": df.n_periods,
            "domain": df.domain, "lines": lines, "noise_ratio": float(df.noise_ratio)}
