"""What a periodic test signal reveals about itself: its period, its excited lines and the
whole periods of its steady part.

``find_excitation(t_s, x, *, period_s=None, ...) -> Excitation``
    Period (from the input spectrum), excited lines (bins well above the input's noise floor)
    and the whole periods of the steady part (fade-in/out skipped).
``find_period(t_s, x) -> float``
    The input's period (s) from its spectral lines, refined by the phase drift across periods.
``covered_periods(t_out, exc)``
    How many of those periods an output's stamps cover.
``line_coefficients(t_s, x, freq_hz, t0_s, period_s, n_periods) -> (p, m) complex``
    Least-squares sinusoid fit per whole period (any stamps): ``x ~ Re(c e^{j w (t - t_p)})``.
``design_variance_factor(harmonic) -> (m,)``
    How much that fit's DC and trend terms inflate each line's noise variance.

Steps 1-3 of :mod:`stewart_emulator.analysis.describing`'s method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stewart_emulator.analysis.domains import domain_order
from stewart_emulator.core.filters import detrend, find_peaks
from stewart_emulator.errors import AnalysisError

#: Lines are searched up to this multiple of the highest strong peak of the input spectrum.
BAND_FACTOR = 1.5


@dataclass(frozen=True)
class Excitation:
    """What the input reveals about the test signal.

    Attributes
    ----------
    period_s : period of the test signal (s).
    harmonic : (m,) int harmonic numbers of the excited lines (``freq = k / period``).
    t0_s : start of the first whole period used (s, on the input's clock).
    n_periods : number of whole periods used.
    line_db : (m,) input power of each line over the input noise floor (dB).
    """

    period_s: float
    harmonic: np.ndarray
    t0_s: float
    n_periods: int
    line_db: np.ndarray

    @property
    def freq_hz(self) -> np.ndarray:
        return self.harmonic / self.period_s

    @property
    def t1_s(self) -> float:
        """End of the last whole period used (s)."""
        return self.t0_s + self.n_periods * self.period_s


def _as_pair(sig: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(t_s, x)`` from a pair or a one-column TimeSeries; checks shapes and order."""
    if hasattr(sig, "t_s") and hasattr(sig, "values"):
        vals = np.asarray(sig.values, dtype=float)
        if vals.ndim == 2 and vals.shape[1] != 1:
            raise AnalysisError(f"{name}: pass one column (t_s, x), not {vals.shape[1]} fields")
        t, x = np.asarray(sig.t_s, dtype=float), vals.reshape(-1)
    else:
        t, x = (np.asarray(a, dtype=float) for a in sig)
    if t.ndim != 1 or x.shape != t.shape:
        raise AnalysisError(f"{name}: stamps {t.shape} and values {x.shape} do not match")
    if t.shape[0] < 16:
        raise AnalysisError(f"{name}: only {t.shape[0]} samples")
    if np.any(np.diff(t) <= 0):
        order = np.argsort(t, kind="stable")
        t, x = t[order], x[order]
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, x = t[keep], x[keep]
    if not np.all(np.isfinite(x)):
        raise AnalysisError(f"{name}: values are not all finite")
    return t, x


def _uniform(t: np.ndarray, x: np.ndarray,
             period_s: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Resample onto a uniform grid at the median step (linear interpolation); with
    ``period_s`` the step is adjusted to divide the period exactly."""
    dt = float(np.median(np.diff(t)))
    if period_s:
        dt = period_s / max(round(period_s / dt), 2)
    n = int(math.floor((t[-1] - t[0]) / dt)) + 1
    tu = t[0] + dt * np.arange(n)
    return tu, np.interp(tu, t, x), dt


def _spectral_peaks(x: np.ndarray, dt: float, n_deriv: int) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and powers of the clear peaks of ``x`` (weighted to acceleration)."""
    n = x.shape[0]
    xw = detrend(x) * np.hanning(n)
    spec = np.abs(np.fft.rfft(xw)) ** 2
    f = np.fft.rfftfreq(n, dt)
    spec = spec * (2 * np.pi * np.maximum(f, f[1])) ** (2 * (2 - n_deriv))
    spec[0] = 0.0
    floor = float(np.median(spec[1:]))
    thr = max(floor * 1e2, spec.max() * 1e-5)
    idx = find_peaks(spec, height=thr)
    # A Hann sidelobe sits >= 31 dB under its main lobe within a few bins: drop such peaks.
    keep = [i for i in idx
            if spec[i] * 10 ** 2.5 >= spec[max(i - 8, 0):i + 9].max()]
    idx = np.asarray(keep, dtype=int)
    idx = idx[(idx > 0) & (idx < spec.shape[0] - 1)]
    if idx.size == 0:
        raise AnalysisError("the input shows no spectral lines: is it a periodic test signal?")
    ly = np.log(np.stack([spec[idx - 1], spec[idx], spec[idx + 1]], axis=1) + 1e-300)
    denom = ly[:, 0] - 2 * ly[:, 1] + ly[:, 2]
    shift = np.where(denom < 0, 0.5 * (ly[:, 0] - ly[:, 2]) / np.where(denom < 0, denom, 1), 0)
    return (idx + np.clip(shift, -0.5, 0.5)) / (n * dt), spec[idx]


def _fundamental(freqs: np.ndarray, powers: np.ndarray, resolution_hz: float) -> float:
    """The largest f0 of which every strong peak is a whole multiple (Hz).

    Candidates are the strongest (best located) peak divided by 1, 2, 3, ...; every peak
    within 20 dB of the strongest must lie within 0.4 frequency bins of a multiple (weaker
    peaks, e.g. a stroke-limited low line with few cycles in the record, are located too
    poorly to take part; the line search after the period is found still sees them).  Peaks
    within :data:`EDGE_BINS` bins of zero frequency are left out of the test as well: a line
    with only a few cycles in the record is pulled by the window and the detrend (a 0.1 Hz
    line in a 30 s record reads 0.116 Hz).
    """
    strong = powers >= powers.max() * 1e-2
    clear = strong & (freqs >= EDGE_BINS * resolution_hz)
    if np.count_nonzero(clear) >= 2:
        strong = clear
    fs, ps = freqs[strong], powers[strong]
    base = float(fs[np.argmax(ps)])
    for m in range(1, 400):
        f0 = base / m
        if f0 < 1.5 * resolution_hz:
            break
        fitted = _fit_comb(fs, ps, f0, 0.4 * resolution_hz)
        if fitted is not None:
            return fitted
    raise AnalysisError("the input's spectral lines share no common period within the record: "
                        "it needs at least two whole periods of a periodic signal")


#: Spectral peaks closer than this many bins to zero frequency do not decide the period.
EDGE_BINS = 4.0


def _fit_comb(fs: np.ndarray, ps: np.ndarray, f0: float, tol_hz: float) -> float | None:
    """``f0`` refitted to the peaks ``fs`` (powers ``ps``) if each lies on one of its
    multiples, else None.

    Peaks are taken strongest (best located) first and ``f0`` is refitted by least squares
    after each, so that neither the error of the first guess nor a weak peak's is multiplied
    up to the other harmonics.
    """
    order = np.argsort(-np.asarray(ps))
    fs = np.asarray(fs)[order]
    n_acc: list[float] = []
    for i, fi in enumerate(fs):
        n = round(fi / f0)
        if n < 1 or abs(fi - n * f0) > tol_hz:
            return None
        n_acc.append(n)
        nn = np.asarray(n_acc)
        f0 = float(np.sum(nn * fs[: i + 1]) / np.sum(nn * nn))
    return f0


def find_period(t_s: np.ndarray, x: np.ndarray, input_domain: str = "position") -> float:
    """Period (s) of a periodic test signal from its own spectrum, no prior knowledge.

    Needs at least two whole periods.  Raises :class:`AnalysisError` when the input is not
    periodic.
    """
    return _period_and_band(t_s, x, input_domain)[0]


def _period_and_band(t_s: np.ndarray, x: np.ndarray, input_domain: str,
                     period_s: float | None = None) -> tuple[float, float]:
    """Period (s; ``period_s`` when given) and the highest strong spectral peak (Hz)."""
    t, x = _as_pair((t_s, x), "input")
    g0, g1 = _gap_free_span(t)
    tu, xu, dt = _uniform(t[g0:g1], x[g0:g1])
    a, b = _active_span(xu, dt)
    tu, xu = tu[a:b], xu[a:b]
    freqs, powers = _spectral_peaks(xu, dt, domain_order(input_domain))
    strong = powers >= powers.max() * 1e-2
    f_top = float(freqs[strong].max())
    if period_s:
        return float(period_s), f_top
    f0 = _fundamental(freqs, powers, 1.0 / (xu.shape[0] * dt))
    period = 1.0 / f0
    if (tu[-1] - tu[0]) < 2 * period * 0.999:
        raise AnalysisError(f"the record ({tu[-1] - tu[0]:.1f} s) holds less than two periods "
                            f"of {period:.2f} s")
    ks = np.unique(np.round(freqs[strong] / f0).astype(int))
    for _ in range(3):
        t0, n_per = _steady_window(t, x, period, 0.02, tighten=False)
        period = _refine_period(t, x, period, ks, t0, n_per)
    return period, f_top


def _gap_free_span(t: np.ndarray, factor: float = 10.0) -> tuple[int, int]:
    """Index span (start, stop) of the longest stretch without a gap of more than ``factor``
    median steps (a stalled recorder)."""
    d = np.diff(t)
    ok = d <= factor * float(np.median(d))
    if np.all(ok):
        return 0, t.shape[0]
    a, b = _longest_run(ok)
    return a, b + 2


def _gap_mask(t: np.ndarray, tu: np.ndarray, factor: float = 10.0) -> np.ndarray:
    """True on the uniform grid ``tu`` where the samples ``t`` have a gap."""
    d = np.diff(t)
    bad = np.flatnonzero(d > factor * float(np.median(d)))
    mask = np.zeros(tu.shape, bool)
    for i in bad:
        mask |= (tu > t[i]) & (tu < t[i + 1])
    return mask


def _active_span(x: np.ndarray, dt: float, window_s: float = 2.0) -> tuple[int, int]:
    """Index span of the longest stretch where the input moves (moving rms of the change
    over ``window_s`` above 5% of its largest): a test in one DOF of a longer recording
    (other DOFs, rest) is analysed on its own."""
    L = max(4, min(int(round(window_s / dt)), x.shape[0] // 4))
    d = np.diff(x, prepend=x[0])
    c = np.concatenate([[0.0], np.cumsum(d * d)])
    rms = np.sqrt(np.maximum(c[L:] - c[:-L], 0.0) / L)
    if rms.size == 0 or rms.max() <= 0:
        return 0, x.shape[0]
    a, b = _longest_run(rms > 0.05 * rms.max())
    return a, min(x.shape[0], b + L)


def _refine_period(t: np.ndarray, x: np.ndarray, period: float, ks: np.ndarray, t0: float,
                   n_per: int) -> float:
    """Refine the period from the phase steps of the lines ``ks`` between consecutive periods.

    Each period is represented by its central half (robust to a misplaced window touching a
    fade), fitted with all lines at once; per line the step gives a period, combined with
    weights ``(k |c|)^2`` (higher lines are more precise).
    """
    if n_per < 2:
        return period
    f = ks / period
    c = line_coefficients(t, x, f, t0 + 0.25 * period, period, n_per, span=0.5)
    c = c[np.all(np.isfinite(c), axis=1)]
    if c.shape[0] < 2:
        return period
    step = np.median(np.angle(c[1:] * np.conj(c[:-1])), axis=0)  # rad per period, per line
    est = ks / (f + step / (2 * np.pi * period))
    w = (ks * np.abs(c).mean(axis=0)) ** 2
    return float(np.sum(w * est) / np.sum(w)) if np.sum(w) > 0 else period


def _steady_window(t: np.ndarray, x: np.ndarray, period: float,
                   tol: float, tighten: bool = True) -> tuple[float, int]:
    """Start (s) and count of the whole periods in the longest steady run of the input.

    The variance over a moving one-period window is constant where the input is periodic.
    A first pass keeps windows within ``tol`` of the largest; with ``tighten`` the tolerance
    then shrinks to 20 times the scatter of that plateau, at least 1e-6 (noise-free inputs:
    fades are excluded to a sample or two; needs a precise period, hence off while the
    period is refined).
    """
    tu, xu, dt = _uniform(t, x, period)
    L = max(int(round(period / dt)), 2)
    if xu.shape[0] < L + 1:
        raise AnalysisError("the record is shorter than one period")
    xc = xu - xu.mean()
    c1 = np.concatenate([[0.0], np.cumsum(xc)])
    c2 = np.concatenate([[0.0], np.cumsum(xc * xc)])
    mean = (c1[L:] - c1[:-L]) / L
    var = (c2[L:] - c2[:-L]) / L - mean ** 2
    gaps = np.concatenate([[0], np.cumsum(_gap_mask(t, tu))])
    var[(gaps[L:] - gaps[:-L]) > 0] = -np.inf  # no window across a gap in the recording
    k_a, k_b = _longest_run(var >= (1.0 - tol) * var.max())
    ref = float(np.median(var[k_a:k_b + 1]))
    scatter = float(np.median(np.abs(var[k_a:k_b + 1] - ref))) / max(ref, 1e-300)
    if tighten:
        tol_eff = min(tol, max(1e-6, 20.0 * scatter))
        k_a, k_b = _longest_run(np.abs(var - ref) <= tol_eff * ref)
    # A run up to 1% of a period short of a whole one still counts (the tolerance trims the
    # windows that touch the fades by a sample or two); the periods are centred in the run.
    n_per = int(math.floor((k_b - k_a) * dt / period + 0.01)) + 1
    slack = (k_b - k_a) * dt - (n_per - 1) * period
    return float(tu[k_a] + 0.5 * slack), n_per


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """First and last index of the longest run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    i = int(np.argmax(ends - starts))
    return int(starts[i]), int(ends[i])


def _harmonic_spectrum(t: np.ndarray, x: np.ndarray, t0: float, period: float,
                       n_per: int) -> np.ndarray:
    """Complex amplitudes (p, M//2) of harmonics 0..M//2-1 per period (uniform resampling)."""
    dt = float(np.median(np.diff(t)))
    M = max(int(round(period / dt)), 4)
    grid = t0 + period * (np.arange(n_per * M) / M)
    xs = np.interp(grid, t, x).reshape(n_per, M)
    return 2.0 * np.fft.rfft(xs, axis=1)[:, : M // 2] / M


def find_excitation(t_s: np.ndarray, x: np.ndarray, input_domain: str = "position", *,
                    period_s: float | None = None, min_line_db: float = 20.0,
                    steady_tol: float = 0.02, skip_periods: int = 0,
                    max_freq_hz: float | None = None,
                    max_line_range_db: float = 60.0) -> Excitation:
    """Period, excited lines and steady whole periods of a test input.

    Parameters
    ----------
    t_s, x : input stamps (s) and values (any rate, jitter allowed).
    input_domain : derivative domain of ``x``.
    period_s : known period (s); found from the spectrum when None.
    min_line_db : a harmonic is excited when its power is this far above the input noise floor
        (the lower quartile of the harmonics around it, see :func:`_local_floor`).
    steady_tol : relative drop of the one-period moving variance tolerated in the steady part.
    skip_periods : whole periods to drop at the start of the steady part (system transient).
    max_freq_hz : ignore lines above this (e.g. the output's Nyquist frequency).
    max_line_range_db : lines lie within this range below the strongest one, both weighted to
        the acceleration domain (the test signals' design domain), and below
        :data:`BAND_FACTOR` times the highest peak within 20 dB of the strongest; weaker or
        higher periodic content (e.g. interpolation residue of a recorded setpoint, weighted
        up at high frequencies) is not a line.

    Raises
    ------
    AnalysisError : no period, no lines, or fewer than one whole period.
    """
    t, x = _as_pair((t_s, x), "input")
    period, f_top = _period_and_band(t, x, input_domain, period_s)
    t0, n_per = _steady_window(t, x, period, steady_tol)
    if skip_periods:
        t0, n_per = t0 + skip_periods * period, n_per - skip_periods
    if n_per < 1:
        raise AnalysisError(f"no whole steady period of {period:.2f} s left in the input")
    spec = _harmonic_spectrum(t, x, t0, period, n_per)
    k_all = np.arange(spec.shape[1])
    # Weighted to the acceleration domain, where the test signals are flat.
    power = np.mean(np.abs(spec) ** 2, axis=0) * (
        2 * np.pi * k_all / period) ** (2 * (2 - domain_order(input_domain)))
    power[0] = 0.0
    cand = np.flatnonzero(power > power.max() * 10 ** (-max_line_range_db / 10))
    cand = cand[cand >= 1]
    floor = np.array([_local_floor(power, int(k)) for k in cand])
    k = cand[power[cand] > floor * 10 ** (min_line_db / 10)]
    k = k[k / period <= BAND_FACTOR * f_top]
    if max_freq_hz is not None:
        k = k[k / period <= max_freq_hz]
    if k.size == 0:
        raise AnalysisError("no excited line stands out of the input's noise floor")
    line_db = 10 * np.log10(power[k] / np.maximum(floor[np.isin(cand, k)],
                                                  power.max() * 1e-30))
    return Excitation(period, k.astype(int), t0, n_per, line_db)


def _local_floor(power: np.ndarray, k: int) -> float:
    """Noise floor at harmonic ``k``: lower quartile of the harmonics around it (a window of
    +-max(10, k/2) harmonics, ``k`` itself left out), so that a coloured floor (e.g. the
    interpolation noise of jittered stamps, weighted up at high frequencies) is followed."""
    half = max(10, k // 2)
    lo, hi = max(1, k - half), min(power.shape[0], k + half + 1)
    near = np.concatenate([power[lo:k], power[k + 1:hi]])
    return float(np.percentile(near, 25)) if near.size else 0.0


def covered_periods(t_out: np.ndarray, exc: Excitation) -> tuple[float, int]:
    """Shrink the input's whole periods to those the output's stamps cover: ``(t0_s, n)``;
    AnalysisError when not one whole period is covered."""
    t0, n = exc.t0_s, exc.n_periods
    while n > 0 and t0 < t_out[0]:
        t0, n = t0 + exc.period_s, n - 1
    while n > 0 and t0 + n * exc.period_s > t_out[-1]:
        n -= 1
    if n < 1:
        raise AnalysisError("the output does not cover one whole period of the input")
    return t0, n


def line_coefficients(t_s: np.ndarray, x: np.ndarray, freq_hz: np.ndarray, t0_s: float,
                      period_s: float, n_periods: int, span: float = 1.0) -> np.ndarray:
    """Least-squares complex amplitudes (p, m) of the lines in each whole period.

    Per period ``[t_p, t_p + span T)`` with ``t_p = t0 + p T``, fits
    ``x ~ a0 + a1 (t - t_p) + sum_i Re(c_i exp(j w_i (t - t_p)))`` at the samples' own stamps
    (``span`` < 1 fits a part of each period only).  Periods with too few samples give NaN.
    """
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    m = w.shape[0]
    out = np.full((n_periods, m), np.nan + 0j)
    starts = t0_s + period_s * np.arange(n_periods)
    lo = np.searchsorted(t_s, starts)
    hi = np.searchsorted(t_s, starts + span * period_s)
    for p in range(n_periods):
        sl = slice(lo[p], hi[p])
        tau = t_s[sl] - (t0_s + p * period_s)
        if tau.shape[0] < 2 * m + 4:
            continue
        ph = np.outer(tau, w)
        a = np.hstack([np.ones((tau.shape[0], 1)), (tau / period_s - 0.5 * span)[:, None],
                       np.cos(ph), np.sin(ph)])
        # Over a whole period the columns are nearly orthogonal: normal equations are well
        # conditioned and much faster than an SVD-based solve.
        coef = np.linalg.solve(a.T @ a, a.T @ x[sl])
        out[p] = coef[2:2 + m] - 1j * coef[2 + m:]
    return out


_DESIGN_FACTORS: dict = {}


def design_variance_factor(harmonic: np.ndarray) -> np.ndarray:
    """How much the per-period fit of :func:`line_coefficients` (whole periods) inflates each
    line's noise variance over a fit of that sinusoid alone: the diagonal of the inverse
    Gram matrix of its design (DC, a centred ramp, a cosine and a sine per line) on a uniform
    grid, over the sinusoid's own ``2 / N``; the complex variance is the cosine's and the
    sine's together.

    The ramp is orthogonal to DC and to every cosine over a whole period but not to the sines
    (``t / T - 1/2 = -sum sin(2 pi k t / T) / (pi k)``): it takes most from the fundamental,
    whose variance it raises 1.9-fold in the test multisines (3.3-fold when harmonics 1, 2
    and 3 are all excited), and little above the fourth harmonic.  A line variance pooled
    over nearby lines must take this out first, or it under-states the lowest lines' noise.
    """
    k = np.rint(np.asarray(harmonic, dtype=float)).astype(int)
    key = tuple(k.tolist())
    if key not in _DESIGN_FACTORS:
        n = max(256, 32 * int(k.max(initial=1)))
        tau = np.arange(n) / n
        ph = 2 * np.pi * np.outer(tau, k)
        a = np.hstack([np.ones((n, 1)), (tau - 0.5)[:, None], np.cos(ph), np.sin(ph)])
        d = np.diag(np.linalg.pinv(a.T @ a))
        m = k.size
        _DESIGN_FACTORS[key] = (d[2:2 + m] + d[2 + m:]) / (4.0 / n)
    return _DESIGN_FACTORS[key].copy()
