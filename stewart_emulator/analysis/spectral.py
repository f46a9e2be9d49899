"""The measurement of a recording whose input is not periodic: a frequency response with
95 % intervals from any input (sweeps, steps, ordinary runs).

Sweeps, steps and ordinary runs (a pilot flying, a washout moving the platform) have no
spectral lines, so the per-period line fit of :mod:`stewart_emulator.analysis.measurement`
cannot reduce them.  This module gives what that path gives -- channels of complex values
with standard errors, a :class:`~stewart_emulator.analysis.types.DescribingFunction` with 95 %
intervals -- and reduces every model prediction with the very same linear estimator, so that
whatever bias the estimator has is the same on both sides.

Estimator ``fir`` (``docs/analysis.md``, "Non-periodic inputs")
---------------------------------------------------------------
1. **Grid.**  The measured output is taken on a uniform grid at its median stamp interval
   (linear interpolation between its stamps; a prediction, sensed on the same stamps, goes
   through the same interpolation).  The input is the setpoint's quintic-spline
   reconstruction (:func:`~stewart_emulator.analysis.measurement.make_run`) differentiated
   into the output's own domain (acceleration for an IMU's translations), so that the ratio
   is position over position and the noise is white where it is estimated.
2. **Response.**  A finite impulse response from ``-FIR_LEAD_S`` to ``FIR_LAG_S`` (plus an
   offset and a trend) is fitted to the output by least squares on every sample whose whole
   input history lies in the record; the response is its Fourier transform at the
   frequencies ``k / T_fir`` (``T_fir`` the FIR's length: the resolution the record
   supports, neighbouring values nearly independent).  A response shorter than the FIR is
   estimated without leakage, whatever the input -- unlike the H1 estimator of windowed Welch
   spectra, whose error from a segment's edges is first order in ``tau / L`` (a 90 ms
   response in 10 s Hann segments: 1-2 % per frequency, random, not in Bendat and Piersol's
   variance; measured in ``test_spectral``).  The Welch coherence is still reported.
3. **Uncertainty.**  The fit's covariance ``sigma^2(f) phi^H (A^T A)^+ phi``, with the noise
   power ``sigma^2(f)`` from the residual's periodogram smoothed over one resolution cell
   (coloured noise is followed) and corrected for the fitted taps; its degrees of freedom
   are twice the periodogram bins averaged (the F(2, nu) band of ``compare`` applies).
4. **Band.**  Frequencies where the input's power (in the output's domain, over a cell, from
   a Hann-tapered periodogram) is more than :data:`INPUT_SPAN_DB` under the peak of its
   spectrum, or where the relative standard
   error exceeds :data:`MAX_REL_SE`, are dropped: the input had too little power there to say
   anything.  Frequencies whose coherence is under :data:`WEAK_COHERENCE` are kept (their
   intervals say how little they know) and listed as weak.

Weaker than a multisine: the noise is estimated from a residual, not averaged away over
whole periods; there are no harmonic, distortion or DC channels; a nonlinearity's
distortion counts as noise; and dynamics longer than the FIR (a washout below about
``1 / FIR_LAG_S``) are truncated alike in the measurement and in every prediction but not in
a block's analytic response.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline

from stewart_emulator.analysis.describing import Excitation, domain_order
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.dofs import dof_index
from stewart_emulator.core.quantiles import f_sf, t_ppf
from stewart_emulator.errors import AnalysisError

#: Estimators of the measurement: ``auto`` (lines when the input is periodic, else fir).
ESTIMATORS = ("auto", "lines", "fir")
#: The FIR: taps before the input (s) and after it (s).
FIR_LEAD_S = 0.05
FIR_LAG_S = 2.5
#: The FIR takes at most this fraction of the record's samples as taps.
MAX_TAP_FRACTION = 0.15
#: Highest frequency used, as a fraction of the slower signal's sample rate: the setpoint's
#: reconstruction between samples (spline here, causal cubic in the emulator) agrees to
#: better than 1 % only well below Nyquist.
MAX_FREQ_FRACTION = 0.1
#: Frequencies whose input power lies more than this under its peak are not used (dB).
INPUT_SPAN_DB = 60.0
#: Frequencies whose relative standard error exceeds this are not used.
MAX_REL_SE = 0.25
#: A cross-axis output enters the measurement only when its response is significant at this
#: level (F-test against its own noise): an output that shows nothing but noise adds only
#: noise to the error (an IMU's gyros under a heave test).
P_CROSS = 1e-3
#: Coherence under which a frequency is reported as weak.
WEAK_COHERENCE = 0.5


# --- the plan ---------------------------------------------------------------------------


@dataclass
class FirPlan:
    """How one run is reduced (shared by the measurement and every prediction).

    Attributes
    ----------
    t_g : (N,) uniform analysis grid (s, the run's clock).
    lead, lag : FIR taps before and after the input (samples).
    rows : (n,) grid samples fitted (their whole input history in the record).
    freq_hz : (m,) frequencies ``k / T_fir`` below the usable maximum.
    inputs : domain order -> (N,) input on the grid in that domain.
    maps : domain order -> (estimator (m, n) complex, variance factors (m,), residual
        projector pieces) -- see :func:`_solver`.
    cache : per-DOF measured estimates.
    """

    t_g: np.ndarray
    lead: int
    lag: int
    rows: np.ndarray
    freq_hz: np.ndarray
    inputs: dict
    maps: dict = field(default_factory=dict)
    cache: dict = field(default_factory=dict)

    @property
    def dt_s(self) -> float:
        return float(self.t_g[1] - self.t_g[0])

    @property
    def n_taps(self) -> int:
        return self.lead + self.lag + 1

    @property
    def fir_s(self) -> float:
        return self.n_taps * self.dt_s

    def solver(self, order: int) -> "_Solver":
        if order not in self.maps:
            self.maps[order] = _solver(self, order)
        return self.maps[order]


@dataclass(frozen=True)
class _Solver:
    est: np.ndarray      # (m, n) complex: H = est @ y[rows]
    var: np.ndarray      # (m,) E|dH|^2 per unit white noise variance
    resid: np.ndarray    # (n, p) orthonormal basis of the regressors' column space
    p: int
    input_power: np.ndarray  # (m,) input power smoothed over a cell
    kept: np.ndarray     # (n // 2 + 1,) residual's share of a white noise per bin
    input_level: np.ndarray  # (m,) Hann-tapered input power per bin over its peak


def make_plan(input_at, span: tuple[float, float], dt_s: float, max_freq_hz: float,
              fir_lag_s: float | None = None) -> FirPlan:
    """The plan of a record on ``[span]`` at ``dt_s``; ``input_at(t, order)`` gives the
    input's ``order``-th derivative."""
    t0, t1 = span
    n = int(math.floor((t1 - t0) / dt_s + 1e-9)) + 1
    if n < 200:
        raise AnalysisError(f"the record has {n} samples: too short for a frequency response")
    t_g = t0 + dt_s * np.arange(n)
    lead = max(1, int(round(FIR_LEAD_S / dt_s)))
    lag = int(round((FIR_LAG_S if fir_lag_s is None else fir_lag_s) / dt_s))
    lag = max(8, min(lag, int(MAX_TAP_FRACTION * n) - lead - 1))
    rows = np.arange(lag, n - lead)
    fir_s = (lead + lag + 1) * dt_s
    k = np.arange(1, int(math.floor(max_freq_hz * fir_s)) + 1)
    if k.size < 3:
        raise AnalysisError("the record is too short for three frequencies below the "
                            "usable maximum")
    inputs = {o: input_at(t_g, o) for o in range(3)}
    return FirPlan(t_g, lead, lag, rows, k / fir_s, inputs)


def _regressors(plan: FirPlan, order: int) -> np.ndarray:
    u = plan.inputs[order]
    rows = plan.rows
    cols = [u[rows - m] for m in range(-plan.lead, plan.lag + 1)]
    r = (rows - rows.mean()) / max(rows.shape[0], 1)
    return np.stack(cols + [np.ones(rows.shape[0]), r], axis=1)


def _solver(plan: FirPlan, order: int) -> _Solver:
    a = _regressors(plan, order)
    scale = np.maximum(np.sqrt(np.mean(a * a, axis=0)), 1e-300)
    a = a / scale
    # eigen-decomposition of the normal matrix (taps x taps; far cheaper than an SVD of the
    # regressors); directions the input does not excite (eigenvalue under 1e-12 of the
    # largest) are left out, as a pseudo-inverse does
    lam, v = np.linalg.eigh(a.T @ a)
    keep = lam > lam.max() * 1e-12
    lam, v = lam[keep], v[:, keep]
    s = np.sqrt(lam)
    vt = v.T
    u_ = (a @ v) / s[None, :]
    m = np.arange(-plan.lead, plan.lag + 1)
    phi = np.exp(-2j * np.pi * np.outer(plan.freq_hz, m) * plan.dt_s)  # (f, taps)
    phi = np.hstack([phi, np.zeros((phi.shape[0], 2))]) / scale[None, :]
    b = phi @ vt.T / s[None, :]            # (f, r)
    est = b @ u_.T                         # (f, n)
    var = np.sum(np.abs(b) ** 2, axis=1)
    # input power at each frequency, smoothed over one resolution cell
    ui = plan.inputs[order][plan.rows]
    ui = ui - ui.mean()
    return _Solver(est, var, u_, int(keep.sum()), _cell_power(plan, ui)[0],
                   _kept_fraction(plan, u_), _input_level(plan, ui))


def _input_level(plan: FirPlan, ui: np.ndarray) -> np.ndarray:
    """The input's power in each cell over the peak of its whole spectrum, from a
    Hann-tapered periodogram (whose leakage falls 60 dB within a few bins, so that a cell
    with no input of its own reads as empty, not as a line's leakage)."""
    n = ui.shape[0]
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    p = np.abs(np.fft.rfft(ui * w)) ** 2
    cells = _cells(plan, n)
    return np.array([p[c].mean() for c in cells]) / max(float(p[1:].max()), 1e-300)


def _cells(plan: FirPlan, n: int) -> list[np.ndarray]:
    """Periodogram bins (of ``n`` samples) within half a resolution cell of each frequency."""
    fb = np.fft.rfftfreq(n, plan.dt_s)
    half = 0.5 / plan.fir_s
    return [np.flatnonzero(np.abs(fb - f) <= half) for f in plan.freq_hz]


def _cell_power(plan: FirPlan, x: np.ndarray, y: np.ndarray | None = None
                ) -> tuple[np.ndarray, int]:
    """Periodogram of ``x`` (cross-periodogram with ``y``) averaged over the bins within half
    a resolution cell of each frequency, and the number of bins averaged (the fewest)."""
    n = x.shape[0]
    fx = np.fft.rfft(x)
    p = np.abs(fx) ** 2 / n if y is None else np.conj(fx) * np.fft.rfft(y) / n
    cells = _cells(plan, n)
    return np.array([p[c].mean() for c in cells]), min(c.size for c in cells)


def _kept_fraction(plan: FirPlan, basis: np.ndarray) -> np.ndarray:
    """Per periodogram bin, the fraction ``1 - |U^T e_b|^2`` of a white noise's power the
    least-squares residual keeps (``U`` the fit's orthonormal basis, ``e_b`` the bin's
    unit Fourier vector): the fit takes its taps' share where the input has power."""
    n = basis.shape[0]
    f = np.fft.rfft(basis, axis=0)
    return np.clip(1.0 - np.sum(np.abs(f) ** 2, axis=1) / n, 1e-6, 1.0)


# --- estimation ---------------------------------------------------------------------------


@dataclass(frozen=True)
class FirEstimate:
    """The response of one output at the plan's frequencies, with its uncertainty."""

    index: np.ndarray
    freq_hz: np.ndarray
    response: np.ndarray
    sigma: np.ndarray
    sigma_dof: float
    coherence: np.ndarray
    input_power: np.ndarray
    noise_power: np.ndarray
    noise_rms: float = math.nan


def estimate(plan: FirPlan, order: int, y_g: np.ndarray, index: np.ndarray | None = None
             ) -> FirEstimate:
    """The response of output ``y_g`` (on the grid, domain ``order``) at the plan's
    frequencies (``index`` of them; all when None)."""
    sv = plan.solver(order)
    y = y_g[plan.rows]
    h = sv.est @ y
    r = y - sv.resid @ (sv.resid.T @ y)
    n = r.shape[0]
    pr = np.abs(np.fft.rfft(r)) ** 2 / n
    cells = _cells(plan, n)
    # noise power per cell: the residual's periodogram over what the fit leaves of a white
    # noise there (exact for noise white within the cell), with 2 sum(kept) degrees of freedom
    noise = np.array([pr[c].sum() / sv.kept[c].sum() for c in cells])
    count = min(float(sv.kept[c].sum()) for c in cells)
    sigma = np.sqrt(noise * sv.var)
    ui = plan.inputs[order][plan.rows]
    ui = ui - ui.mean()
    yc = y - y.mean()
    suy, _ = _cell_power(plan, ui, yc)
    syy, _ = _cell_power(plan, yc)
    coh = np.abs(suy) ** 2 / np.maximum(sv.input_power * np.real(syy), 1e-300)
    idx = np.arange(plan.freq_hz.shape[0]) if index is None else index
    rms = math.sqrt(float(np.sum(r * r)) / max(n - sv.p, 1))
    return FirEstimate(idx, plan.freq_hz[idx], h[idx], sigma[idx], 2.0 * count,
                       np.clip(coh[idx], 0.0, 1.0), sv.input_power[idx], noise[idx], rms)


def usable(plan: FirPlan, order: int, est: FirEstimate) -> np.ndarray:
    """Indices of the frequencies the input says something at (module docstring, 4)."""
    ok = plan.solver(order).input_level[est.index] >= 10.0 ** (-INPUT_SPAN_DB / 10.0)
    # the response's size from its neighbours (a running median over five frequencies), so
    # that a value is not kept because its own error happened to make it large
    g = np.abs(est.response)
    pad = np.pad(g, 2, mode="edge")
    g_s = np.median(np.stack([pad[i:i + g.shape[0]] for i in range(5)]), axis=0)
    ok &= est.sigma <= MAX_REL_SE * np.maximum(g_s, 1e-300)
    if np.count_nonzero(ok) < 3:
        raise AnalysisError("the input has power at fewer than three frequencies the record "
                            "resolves: nothing to estimate a response from")
    return np.flatnonzero(ok)


def channel_response(plan: FirPlan, order: int, y_g: np.ndarray,
                     index: np.ndarray) -> np.ndarray:
    """The estimator applied to ``y_g`` (a prediction) at ``index``: linear in ``y_g``."""
    return plan.solver(order).est[index] @ y_g[plan.rows]


def _select(est: FirEstimate, idx: np.ndarray) -> FirEstimate:
    pos = np.searchsorted(est.index, idx)
    return FirEstimate(idx, est.freq_hz[pos], est.response[pos], est.sigma[pos],
                       est.sigma_dof, est.coherence[pos], est.input_power[pos],
                       est.noise_power[pos], est.noise_rms)


# --- runs -------------------------------------------------------------------------------


def _resample(t_o: np.ndarray, x: np.ndarray, t_g: np.ndarray) -> np.ndarray:
    return np.interp(t_g, t_o, x)


def _span(t_o: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """The grid's span: from the first output stamp at or after ``lo`` (so that the grid
    falls on the stamps, and interpolating onto it does not average neighbouring samples'
    noise) to the last stamp at or before ``hi``."""
    inside = t_o[(t_o >= lo) & (t_o <= hi)]
    if inside.shape[0] < 2:
        raise AnalysisError("the output and the input do not overlap in time")
    return float(inside[0]), float(inside[-1])


def max_freq(run, dof: str) -> float:
    dt_out = float(np.median(np.diff(run.out[dof][0])))
    return MAX_FREQ_FRACTION / max(run.dt_s, dt_out)


def fir_run(run, dof: str, fir_lag_s: float | None = None):
    """A :class:`~stewart_emulator.analysis.measurement.Run` (built without an excitation)
    made ready for this estimator: its plan, and a one-"period" excitation spanning the
    analysed record (so that time-domain residuals and windows cover the whole of it)."""
    from stewart_emulator.analysis.measurement import _hermite

    t_o = run.out[dof][0]
    dt = float(np.median(np.diff(t_o)))
    t0, t1 = _span(t_o, float(run.sim_t_s[0]), float(run.sim_t_s[-1]))
    j = dof_index(dof)
    derivs = (run.sim_u, run.sim_v, run.sim_a)

    def input_at(t, order):
        slope = derivs[order + 1][:, j] if order < 2 else None
        return _hermite(run.sim_t_s, derivs[order][:, j], slope, t)

    plan = make_plan(input_at, (t0, t1), dt, max_freq(run, dof), fir_lag_s)
    span = float(plan.t_g[plan.rows[-1]] - plan.t_g[plan.rows[0]]) + dt
    exc = Excitation(span, np.array([1]), float(plan.t_g[plan.rows[0]]), 1, np.array([0.0]))
    amp = math.sqrt(2.0) * float(np.std(plan.inputs[0][plan.rows]))
    return replace(run, exc=exc, amplitude=amp, estimator="fir", plan=plan)


def run_channels(i: int, run, dof: str) -> tuple[list, DescribingFunction]:
    """The ``main`` and ``cross`` channels of a run and its describing function."""
    from stewart_emulator.analysis.measurement import Channel

    plan: FirPlan = run.plan
    t_o, y, dom = run.out[dof]
    order = domain_order(dom)
    full = estimate(plan, order, _resample(t_o, y, plan.t_g))
    idx = usable(plan, order, full)
    est = _select(full, idx)
    plan.cache[("idx", dof)] = idx
    plan.cache[("noise_rms", dof)] = full.noise_rms
    ref = np.maximum(np.abs(est.response), 1e-12)
    chans = [Channel(dof, "main", i, dof, est.freq_hz, est.response, est.sigma, ref,
                     est.sigma_dof)]
    quiet = []
    for e, (t_e, y_e, dom_e) in run.out.items():
        if e == dof:
            continue
        ee = estimate(plan, domain_order(dom_e), _resample(t_e, y_e, plan.t_g), idx)
        if cross_p_value(ee) >= P_CROSS:
            quiet.append(e)
            continue
        chans.append(Channel(f"{dof}->{e}", "cross", i, e, ee.freq_hz, ee.response,
                             ee.sigma, ref, ee.sigma_dof))
    plan.cache["quiet"] = tuple(quiet)
    return chans, to_describing_function(dof, est, plan, dom)


def cross_p_value(est: FirEstimate) -> float:
    """p-value of "this output does not respond at all": ``mean |H|^2 / sigma^2`` over the
    frequencies is F(2m, sigma_dof) for an output that is noise only."""
    m = est.freq_hz.shape[0]
    num, den = np.abs(est.response) ** 2, est.sigma ** 2
    z = np.divide(num, den, out=np.where(num > 0, np.inf, 0.0), where=den > 0)
    stat = float(np.mean(z))
    return float(f_sf(stat, 2 * m, max(est.sigma_dof, 1.0)))


def channel_value(run, ch, outputs: dict) -> np.ndarray:
    """One channel's value for sensed ``outputs`` (the prediction's reduction)."""
    plan: FirPlan = run.plan
    t_o, x, dom = outputs[ch.out_dof]
    idx = plan.cache[("idx", ch.name.split("->")[0])]
    return channel_response(plan, domain_order(dom), _resample(t_o, x, plan.t_g), idx)


# --- the describing function ----------------------------------------------------------------


def to_describing_function(dof: str, est: FirEstimate, plan: FirPlan, domain: str,
                           confidence: float = 0.95,
                           input_domain: str = "position") -> DescribingFunction:
    """A :class:`DescribingFunction` of an estimate (position over position)."""
    f, h = est.freq_hz, est.response
    q = float(t_ppf(0.5 + confidence / 2, est.sigma_dof))
    se = est.sigma / math.sqrt(2.0)  # along and across H alike
    gain = np.abs(h)
    gain_ci = np.stack([np.maximum(gain - q * se, 0.0), gain + q * se], axis=1)
    half = np.where(q * se < gain, np.degrees(np.arcsin(np.minimum(
        q * se / np.maximum(gain, 1e-300), 1.0))), 180.0)
    phase = np.degrees(np.unwrap(np.angle(h)))
    w = (2 * np.pi * f) ** domain_order(domain)
    amp = np.sqrt(2.0 * est.input_power / plan.rows.shape[0] * plan.fir_s
                  / plan.dt_s) / w  # RMS-equivalent line amplitude per resolution cell
    weak = f[est.coherence < WEAK_COHERENCE]
    sig = np.abs(h) ** 2 * est.input_power
    noise_ratio = float(np.sum(est.noise_power) / max(np.sum(sig + est.noise_power), 1e-300))
    extra = {"estimator": "fir", "ci_method": "FIR least squares, noise from its residual",
             "fir_s": plan.fir_s, "record_s": float(plan.rows.shape[0] * plan.dt_s),
             "band_hz": [float(f.min()), float(f.max())],
             "weak_hz": [float(v) for v in weak], "t0_s": float(plan.t_g[plan.rows[0]]),
             "output_domain": domain, "input_domain": input_domain,
             "sigma_dof": est.sigma_dof}
    return DescribingFunction(
        dof=dof, freq_hz=f, response=h, per_period=h[None, :], gain_ci95=gain_ci,
        phase_ci95_deg=np.stack([phase - half, phase + half], axis=1),
        coherence=est.coherence, input_amplitude=amp, noise_ratio=noise_ratio,
        domain="position", period_s=plan.fir_s, extra=extra, gain_se=se,
        phase_se_deg=np.degrees(se / np.maximum(gain, 1e-300)), ci_dof=est.sigma_dof,
        response_se_floor=se, confidence=confidence)


def estimate_any(inp: Any, out: Any, dof: str, input_domain: str = "position",
                 output_domain: str = "position", *, confidence: float = 0.95,
                 fir_lag_s: float | None = None, **_ignored) -> DescribingFunction:
    """The describing function of ``out`` over ``inp`` (``(t_s, x)`` pairs, own stamps) for
    any input: the non-periodic counterpart of
    :func:`~stewart_emulator.analysis.describing.estimate_describing_function` (whose
    period options it ignores).

    The input is reconstructed by a quintic spline (as a prediction's is) and differentiated
    into the output's domain; the ratio is the same in every domain (position over
    position for a pose input).
    """
    dof_index(dof)
    t_in, u = (np.asarray(a, dtype=float) for a in inp)
    t_out, y = (np.asarray(a, dtype=float) for a in out)
    keep = np.concatenate([[True], np.diff(t_in) > 1e-9])
    t_in, u = t_in[keep], u[keep]
    if t_in.shape[0] < 64 or t_out.shape[0] < 64:
        raise AnalysisError("too few samples for a frequency response")
    spline = make_interp_spline(t_in, u, k=5)
    n_in = domain_order(input_domain)
    order = domain_order(output_domain)
    if order < n_in:
        raise AnalysisError("the input is in a higher derivative domain than the output: use "
                            "the setpoint pose as the input")

    def input_at(t, o):
        if o < n_in:
            return np.zeros_like(t)
        return spline(np.clip(t, t_in[0], t_in[-1]), o - n_in)

    dt = float(np.median(np.diff(t_out)))
    span = _span(t_out, float(t_in[0]), float(t_in[-1]))
    fmax = MAX_FREQ_FRACTION / max(float(np.median(np.diff(t_in))), dt)
    plan = make_plan(input_at, span, dt, fmax, fir_lag_s)
    full = estimate(plan, order, np.interp(plan.t_g, t_out, y))
    est = _select(full, usable(plan, order, full))
    return to_describing_function(dof, est, plan, output_domain, confidence, input_domain)


def estimator_note(df: DescribingFunction) -> str:
    """One line on the estimate and where it is weaker than a multisine's."""
    x = df.extra
    weak = x.get("weak_hz", [])
    s = (f"estimator fir (any input: impulse response of {x['fir_s']:.3g} s fitted to "
         f"{x['record_s']:.3g} s; {df.freq_hz.size} frequencies in "
         f"{x['band_hz'][0]:.3g}-{x['band_hz'][1]:.3g} Hz where the input has power; noise "
         f"with {x['sigma_dof']:.0f} degrees of freedom)")
    if weak:
        s += (f"; {len(weak)} frequencies have coherence under {WEAK_COHERENCE:g} "
              f"({weak[0]:.3g}-{weak[-1]:.3g} Hz): little to say there")
    s += ("; weaker than a multisine: noise from a residual, no harmonic, distortion or DC "
          "channel")
    return s


def estimator_json(df: DescribingFunction) -> dict:
    """The ``estimate`` part of ``analyse --json`` for this estimator: what it is, where the
    input had power, where it is weak, and the note on its limits."""
    x = df.extra
    return {"method": "fir least squares (any input)", "fir_s": float(x["fir_s"]),
            "record_s": float(x["record_s"]), "band_hz": list(x["band_hz"]),
            "weak_hz": list(x.get("weak_hz", [])), "sigma_dof": float(x["sigma_dof"]),
            "note": estimator_note(df)}


def measurement_note(meas) -> str:
    """What ``compare``, ``diagnose`` and ``compensate`` say about a measurement reduced by
    this estimator: per run, the note of :func:`estimator_note`, and the cross-axis outputs
    left out because they show nothing but noise."""
    parts = []
    for run, df in zip(meas.runs, meas.dfs):
        if run.estimator != "fir":
            continue
        quiet = run.plan.cache.get("quiet", ())
        s = f"{run.label}: {estimator_note(df)}"
        if quiet:
            s += (f"; cross-axis outputs {', '.join(quiet)} show only noise (F-test p >= "
                  f"{P_CROSS:g}) and are left out")
        parts.append(s)
    return "\n".join(parts)
