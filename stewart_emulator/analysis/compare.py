"""Models against a measurement: the one misfit ``error``, residuals, lines out of bounds.

A measurement is one or more recordings of a periodic test signal in one driven DOF (the
setpoint) and the measured output (pose, IMU, twist or accel).  It is reduced to *channels*
of complex line values, each with a standard error (from the spread over whole periods,
:mod:`stewart_emulator.analysis.describing`):

``main``      the driven DOF's describing function ``H(f_k)`` (position over position);
``cross``     the response of each other measured DOF at the driven lines, ``H_E(f_k)``;
``harmonic``  the driven DOF's output at twice and three times each line that is not itself
              excited, over the mean input line amplitude (distortion);
``dc``        the mean of the driven DOF's output over the periods (position outputs only),
              over the output's standard deviation.

A model is judged by simulating it on the *recorded* setpoint and reducing its output with
the same least-squares line fit over the same whole periods.

The error (documented in ``docs/diagnosis.md``; the same number in ``compare`` and
``diagnose``)::

    r_k  = (M_k - P_k) / R_k              normalised residual of line k (measured M, model P)
    s_k  = sigma_k / R_k                   its normalised standard error
    w_k  = 1 / (s_k^2 + FLOOR^2)           uncertainty weight, FLOOR = 0.5 % modelling floor
    e_c  = sqrt(sum_k w_k |r_k|^2 / sum_k w_k)         per channel
    error = sqrt(mean over runs of sum over channels e_c^2)

``R_k`` is ``|H_main(f_k)|`` (measured) for the main, cross and harmonic channels: cross-axis
responses and distortion count as a fraction of the driven response.  ``error`` is a
weighted relative RMS misfit: 0.1 means the model misses the measured response by about 10 %.

The statistics use one line covariance, the measurement's own (``sigma_k``, the complex
standard error of line k with ``nu`` degrees of freedom, :func:`~stewart_emulator.analysis.
describing.line_variance`), and nothing else: chi-square, the per-line 95 % bands and
"outside" flags, the gain and phase intervals and the fits of ``diagnose`` all read it.  The
modelling floor weighs the ``error`` only (a misfit measure, not a statistic)::

    chi2 = sum_k 2 c(nu) |M_k - P_k|^2 / sigma_k^2,   c(nu) = (nu - 2) / nu

``c(nu)`` makes the weight an unbiased estimate of the inverse variance (``sigma^2`` is itself
estimated, with ``nu`` degrees of freedom: ``E[1 / sigma^2] = nu / (nu - 2) / sigma_true^2``),
so that a right model has a reduced chi-square of 1 on average (``docs/statistics.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.measurement import (  # noqa: F401  (re-exported)
    LINE_SPAN_DB, POSE_FIELDS, Channel, Measurement, Run, channel_value, harmonic_freqs,
    make_run, measure, predict, predict_channels, sensed_outputs, simulate_outputs,
    simulate_states, window)
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.model import Model
from stewart_emulator.core.quantiles import f_ppf, norm_ppf, t_ppf

#: Relative modelling floor of the ``error``'s weights (dimensionless; not a statistic).
FLOOR = 0.005
#: Relative numerical floor of a line's standard error in the statistics (noise-free
#: simulations have ``sigma = 0``; real recordings lie orders of magnitude above it).
SIGMA_EPS = 1e-9
#: Confidence of the per-line band and of the "outside" flag.
CONFIDENCE = 0.95


def band_factor(sigma_dof: float, confidence: float = CONFIDENCE) -> float:
    """Radius of a line's confidence circle in units of its standard error ``sigma``.

    ``sigma`` is the standard error of a complex line value (real and imaginary parts
    together), estimated with ``sigma_dof`` degrees of freedom.  For a model that is right,
    ``|measured - model|^2 / sigma^2`` is distributed as F(2, sigma_dof) (chi-square with two
    degrees of freedom over two when sigma is known: radius ``sqrt(-ln(1 - confidence))``,
    1.73 at 95 %).  With three periods (four degrees of freedom) the radius is 2.63.
    """
    if not math.isfinite(sigma_dof) or sigma_dof > 1e6:
        return math.sqrt(-math.log(1.0 - confidence))
    return math.sqrt(float(f_ppf(confidence, 2, max(sigma_dof, 1.0))))


def chi2_weight(sigma_dof: float) -> float:
    """``c(nu) = (nu - 2) / nu``: the factor that makes ``c / sigma^2`` an unbiased estimate
    of a line's inverse variance when ``sigma^2`` has ``nu`` degrees of freedom (scaled
    chi-square); 1 when sigma is known.  Below three degrees of freedom the inverse has no
    finite mean: the factor is held at 1/3 there (the DC line of a two-period record)."""
    if not math.isfinite(sigma_dof) or sigma_dof > 1e6:
        return 1.0
    return max((sigma_dof - 2.0) / sigma_dof, 1.0 / 3.0)


def line_weights(ch: Channel) -> np.ndarray:
    """Inverse variances ``c(nu) / sigma_k^2`` of a channel's lines, for each complex
    component's ``sigma_k^2 / 2`` (times two) -- what chi-square, the fits and every test
    weigh a line with."""
    s2 = ch.sigma ** 2 + (SIGMA_EPS * ch.ref) ** 2
    if not math.isfinite(ch.sigma_dof):
        # Fewer than two periods: no spread to estimate the noise from (``measurement._stats``
        # guesses 5 % of the values); the modelling floor is added, as before the one
        # covariance, and these statistics are not calibrated.
        s2 = s2 + (FLOOR * ch.ref) ** 2
    return chi2_weight(ch.sigma_dof) / np.maximum(s2, 1e-300)


@dataclass(frozen=True)
class Misfit:
    """The error of one prediction and its chi-square (see module docstring)."""

    error: float
    chi2: float
    real_dof: int
    channel_errors: dict
    #: chi-square with the modelling floor added to each line's variance (``sigma^2 +
    #: (FLOOR R)^2``): not a statistic, the tolerance of "explained within the measurement's
    #: uncertainty and the modelling floor" (a synthetic or simulated recording's own
    #: approximations lie below it).
    chi2_floor: float = math.nan

    @property
    def reduced_chi2(self) -> float:
        return self.chi2 / max(self.real_dof, 1)

    @property
    def reduced_chi2_floor(self) -> float:
        return self.chi2_floor / max(self.real_dof, 1)


# --- the error -------------------------------------------------------------------------------


def misfit(meas: Measurement, predicted: Sequence[np.ndarray]) -> Misfit:
    """The documented error and chi-square of ``predicted`` channel values."""
    per_run: dict[int, float] = {}
    chan_err: dict[str, float] = {}
    chi2 = chi2_floor = 0.0
    for ch, p in zip(meas.channels, predicted):
        r = (ch.measured - p) / ch.ref
        s = ch.sigma / ch.ref
        w = 1.0 / (s * s + FLOOR * FLOOR)
        e2 = float(np.sum(w * np.abs(r) ** 2) / np.sum(w))
        per_run[ch.run] = per_run.get(ch.run, 0.0) + e2
        chan_err[ch.name if len(meas.runs) == 1 else f"{ch.name}#{ch.run}"] = math.sqrt(e2)
        scale = 2.0 if ch.kind != "dc" else 1.0
        chi2 += scale * float(np.sum(line_weights(ch) * np.abs(ch.measured - p) ** 2))
        wf = chi2_weight(ch.sigma_dof) / (s * s + FLOOR * FLOOR)
        chi2_floor += scale * float(np.sum(wf * np.abs(r) ** 2))
    err = math.sqrt(float(np.mean(list(per_run.values()))))
    return Misfit(err, chi2, meas.real_dof, chan_err, chi2_floor)


def residual_weights(meas: Measurement) -> list[np.ndarray]:
    """Square roots of each channel's line weights (:func:`line_weights`), channel order:
    what :func:`weighted_residuals` multiplies by (computed once per fit)."""
    return [np.sqrt(line_weights(ch)) for ch in meas.channels]


def weighted_residuals(meas: Measurement, predicted: Sequence[np.ndarray],
                       weights: Sequence[np.ndarray] | None = None) -> np.ndarray:
    """Real vector whose squared sum is ``misfit(...).chi2`` (for least squares);
    ``weights`` are :func:`residual_weights` of ``meas`` when given."""
    parts = []
    sw = residual_weights(meas) if weights is None else weights
    for ch, p, w in zip(meas.channels, predicted, sw):
        wr = (ch.measured - p) * w
        if ch.kind == "dc":
            parts.append(wr.real)
        else:
            parts.append(math.sqrt(2.0) * np.concatenate([wr.real, wr.imag]))
    return np.concatenate(parts)


# --- compare -----------------------------------------------------------------------------


@dataclass(frozen=True)
class LineResidual:
    """Measured over model at one line of the main channel, with the interval band."""

    freq_hz: float
    gain_ratio: float
    phase_diff_deg: float
    gain_ratio_ci95: tuple[float, float]
    phase_ci95_deg: tuple[float, float]
    outside: bool


@dataclass(frozen=True)
class ModelComparison:
    """One model against the measurement."""

    model: str
    error: float
    reduced_chi2: float
    lines: tuple[LineResidual, ...]
    outside_hz: tuple[float, ...]
    time_rms_residual: float
    channel_errors: dict
    t_s: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    measured: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    simulated: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    def to_json(self) -> dict:
        return {
            "model": self.model, "error": self.error, "reduced_chi2": self.reduced_chi2,
            "outside_hz": list(self.outside_hz), "time_rms_residual": self.time_rms_residual,
            "channel_errors": self.channel_errors,
            "lines": [{"freq_hz": ln.freq_hz, "gain_ratio": ln.gain_ratio,
                       "phase_diff_deg": ln.phase_diff_deg,
                       "gain_ratio_ci95": list(ln.gain_ratio_ci95),
                       "phase_ci95_deg": list(ln.phase_ci95_deg), "outside": ln.outside}
                      for ln in self.lines]}


@dataclass(frozen=True)
class CompareResult:
    """Every model against one measurement (the ``compare --json`` document)."""

    dof: str
    models: tuple[ModelComparison, ...]
    df: DescribingFunction = field(repr=False, default=None)

    def to_json(self) -> dict:
        best = min(self.models, key=lambda m: m.error).model if self.models else None
        return {"dof": self.dof, "metric": "weighted relative RMS line misfit (docs/"
                "diagnosis.md)", "best": best, "models": [m.to_json() for m in self.models]}


def compare_model(meas: Measurement, model: Model, label: str | None = None
                  ) -> ModelComparison:
    """``model`` against ``meas``: error, per-line residuals, out-of-band lines, time RMS."""
    outs = [simulate_outputs(model, r) for r in meas.runs]
    pred = predict_channels(meas, outs)
    mf = misfit(meas, pred)
    main = [(ch, p) for ch, p in zip(meas.channels, pred) if ch.kind == "main" and ch.run == 0]
    lines = _line_residuals(*main[0]) if main else ()
    t, ym, ys = _time_residual(meas, outs[0])
    rms = float(np.sqrt(np.mean((ym - ys) ** 2)) / max(np.std(ym), 1e-300))
    return ModelComparison(label or model.name, mf.error, mf.reduced_chi2, lines,
                           tuple(ln.freq_hz for ln in lines if ln.outside), rms,
                           mf.channel_errors, t, ym, ys)


def component_factor(sigma_dof: float, confidence: float = CONFIDENCE) -> float:
    """Half-width of a 95 % interval of one component (gain along the value, phase across
    it) in units of that component's standard error ``sigma / sqrt(2)``: Student t with
    ``sigma_dof`` degrees of freedom (1.96 when sigma is known)."""
    if not math.isfinite(sigma_dof) or sigma_dof > 1e6:
        return float(norm_ppf(0.5 + confidence / 2))
    return float(t_ppf(0.5 + confidence / 2, max(sigma_dof, 1.0)))


def _line_residuals(ch: Channel, p: np.ndarray) -> tuple[LineResidual, ...]:
    """Measured over model per line, with the 95 % band and intervals of the measurement.

    The band is a circle of radius ``q sigma`` around the measured value (:func:`band_factor`,
    a joint test of both components); a line is outside when the model's value lies outside
    that circle.  The gain-ratio and phase intervals are 95 % intervals of each component on
    its own (:func:`component_factor` times ``sigma / sqrt(2)``, the same covariance), so each
    covers the truth 95 % of the time, as the circle does.
    """
    q = band_factor(ch.sigma_dof)
    qc = component_factor(ch.sigma_dof) / math.sqrt(2.0)
    out = []
    for k, f in enumerate(ch.freq_hz):
        pk = p[k] if abs(p[k]) > 1e-300 else 1e-300
        ratio = ch.measured[k] / pk
        band = qc * ch.sigma[k] / abs(pk)
        g = abs(ratio)
        dphi = math.degrees(math.asin(min(band / g, 1.0))) if g > 0 else 180.0
        ph = math.degrees(float(np.angle(ratio)))
        out.append(LineResidual(float(f), g, ph, (max(g - band, 0.0), g + band),
                                (ph - dphi, ph + dphi),
                                bool(abs(ch.measured[k] - p[k]) > q * ch.sigma[k])))
    return tuple(out)


def _time_residual(meas: Measurement, outputs: dict) -> tuple[np.ndarray, ...]:
    """Measured and simulated driven-DOF output on the measured stamps over the periods."""
    run = meas.runs[0]
    t_o, y, _ = run.out[meas.dof]
    t0, n = window(run, meas.dof)
    sel = (t_o >= t0) & (t_o < t0 + n * run.exc.period_s)
    return t_o[sel], y[sel], outputs[meas.dof][1][sel]


def compare(meas: Measurement, models: Sequence[tuple[str, Model]]) -> CompareResult:
    """Every ``(label, model)`` against ``meas``."""
    return CompareResult(meas.dof, tuple(compare_model(meas, m, lab) for lab, m in models),
                         meas.dfs[0] if meas.dfs else None)
