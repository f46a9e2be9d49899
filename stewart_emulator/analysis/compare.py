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
The statistics (``chi2``) use the same residuals over ``sigma_k^2 + (FLOOR R_k)^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.describing import (Excitation, covered_periods, dof_signal, domain_order,
                                                  estimate_describing_function,
                                                  find_excitation, line_coefficients)
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.dofs import DOFS, dof_index
from stewart_emulator.core.model import Model
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import AnalysisError

#: Relative modelling floor added to every line's uncertainty (dimensionless).
FLOOR = 0.005
#: |residual| / sigma beyond which a line lies outside the measurement's 95 % uncertainty
#: (complex residual with total variance sigma^2: P(|n|^2 > 3 sigma^2) = e^-3 ~ 5 %).
OUTSIDE_FACTOR = math.sqrt(3.0)
POSE_FIELDS = DOFS


@dataclass(frozen=True)
class Run:
    """One recording: setpoint on a uniform grid and the measured output per DOF.

    Attributes
    ----------
    label : name of the recording.
    t_s : (n,) uniform grid of the setpoint (s).
    u : (n, 6) setpoint positions (m, rad) on ``t_s``.
    exc : the excitation found in the driven DOF of the setpoint.
    out : DOF -> ``(t_s, x, domain)`` of the measured output (own stamps).
    dt_s : grid step (s).
    amplitude : RMS over lines of the driven input's position amplitude (m or rad); set by
        :func:`measure`.
    """

    label: str
    t_s: np.ndarray
    u: np.ndarray
    exc: Excitation
    out: dict
    dt_s: float
    amplitude: float = 0.0


@dataclass(frozen=True)
class Channel:
    """Complex line values of one measured quantity with their standard errors."""

    name: str
    kind: str
    run: int
    out_dof: str
    freq_hz: np.ndarray
    measured: np.ndarray
    sigma: np.ndarray
    ref: np.ndarray

    @property
    def real_dof(self) -> int:
        """Real degrees of freedom (2 per complex line, 1 for the DC line)."""
        return self.freq_hz.shape[0] * (1 if self.kind == "dc" else 2)


@dataclass(frozen=True)
class Measurement:
    """A reduced measurement of driven DOF ``dof`` (see module docstring)."""

    dof: str
    runs: tuple[Run, ...]
    channels: tuple[Channel, ...]
    dfs: tuple[DescribingFunction, ...]
    input_cu: tuple[np.ndarray, ...] = field(default=())

    @property
    def real_dof(self) -> int:
        return sum(c.real_dof for c in self.channels)


@dataclass(frozen=True)
class Misfit:
    """The error of one prediction and its chi-square (see module docstring)."""

    error: float
    chi2: float
    real_dof: int
    channel_errors: dict

    @property
    def reduced_chi2(self) -> float:
        return self.chi2 / max(self.real_dof, 1)


# --- building a measurement ----------------------------------------------------------------


def make_run(setpoint: TimeSeries, output: TimeSeries, dof: str, label: str = "run",
             period_s: float | None = None) -> Run:
    """A :class:`Run` from a setpoint pose series and a measured output series.

    ``period_s`` gives the test signal's period when known (found from the input otherwise).

    Raises
    ------
    AnalysisError : the setpoint lacks pose fields, or no output field fits a DOF.
    """
    dof_index(dof)
    missing = [f for f in POSE_FIELDS if f not in setpoint.fields]
    if missing:
        raise AnalysisError(f"input {setpoint.topic or 'series'} is not a pose "
                            f"(no field {missing[0]!r})")
    origin = float(setpoint.t_s[0])
    # Work in seconds since the first setpoint: bag stamps (~1.7e9 s) would cost precision.
    t_in = np.asarray(setpoint.t_s, dtype=float) - origin
    u_raw = np.stack([setpoint.column(f) for f in POSE_FIELDS], axis=1)
    dt = float(np.median(np.diff(t_in)))
    t = t_in[0] + dt * np.arange(int(math.floor((t_in[-1] - t_in[0]) / dt)) + 1)
    u = np.stack([np.interp(t, t_in, u_raw[:, j]) for j in range(6)], axis=1)
    out = {}
    for d in DOFS:
        try:
            t_o, x_o, dom = dof_signal(output, d)
        except AnalysisError:
            continue
        out[d] = (np.asarray(t_o, dtype=float) - origin, x_o, dom)
    if dof not in out:
        raise AnalysisError(f"output {output.topic or 'series'} has no field for {dof}")
    t_out = out[dof][0]
    nyq = 0.45 / max(dt, float(np.median(np.diff(t_out))))
    exc = _strong_lines(find_excitation(t, u[:, dof_index(dof)], "position",
                                        max_freq_hz=nyq, period_s=period_s))
    return Run(label, t, u, exc, out, dt)


#: Lines weaker than the strongest by more than this (dB) are not test-signal lines (stamp
#: rounding of bag times puts faint spurs 20 dB over a -90 dB input floor).
LINE_SPAN_DB = 50.0


def _strong_lines(exc: Excitation) -> Excitation:
    keep = exc.line_db >= float(np.max(exc.line_db)) - LINE_SPAN_DB
    return Excitation(exc.period_s, exc.harmonic[keep], exc.t0_s, exc.n_periods,
                      exc.line_db[keep])


def measure(runs: Sequence[Run], dof: str) -> Measurement:
    """Reduce recordings of a test signal in ``dof`` to channels (module docstring)."""
    channels: list[Channel] = []
    dfs, cus = [], []
    runs_amp = []
    for i, run in enumerate(runs):
        df = _main_df(run, dof)
        cu = _input_lines(run, dof, run.exc.freq_hz)
        amp = float(np.sqrt(np.mean(np.abs(cu.mean(axis=0)) ** 2)))
        run = Run(run.label, run.t_s, run.u, run.exc, run.out, run.dt_s, amp)
        runs_amp.append(run)
        dfs.append(df)
        cus.append(cu)
        channels.extend(_run_channels(i, run, dof, df, cu))
    return Measurement(dof, tuple(runs_amp), tuple(channels), tuple(dfs), tuple(cus))


def _main_df(run: Run, dof: str) -> DescribingFunction:
    t_o, y, dom = run.out[dof]
    return estimate_describing_function((run.t_s, run.u[:, dof_index(dof)]), (t_o, y), dof,
                                        "position", dom, domain="position",
                                        excitation=run.exc)


def _window(run: Run, dof: str) -> tuple[float, int]:
    """Whole periods of the excitation covered by the output's stamps."""
    return covered_periods(run.out[dof][0], run.exc)


def _input_lines(run: Run, dof: str, freq_hz: np.ndarray) -> np.ndarray:
    t0, n = _window(run, dof)
    return line_coefficients(run.t_s, run.u[:, dof_index(dof)], freq_hz, t0,
                             run.exc.period_s, n)


def harmonic_freqs(exc: Excitation, max_freq_hz: float) -> np.ndarray:
    """Frequencies (Hz) of 2x and 3x every line that are not themselves excited."""
    k = set(int(v) for v in exc.harmonic)
    h = sorted({m * kk for kk in k for m in (2, 3)} - k)
    f = np.array(h, dtype=float) / exc.period_s
    return f[f <= max_freq_hz]


def _per_period_lines(run: Run, out_dof: str, freq_hz: np.ndarray, t_s=None, x=None,
                      domain=None, dof=None) -> np.ndarray:
    """Per-period line amplitudes of an output, converted to the position domain."""
    t_o, y, dom = run.out[out_dof] if t_s is None else (t_s, x, domain)
    t0, n = _window(run, dof or out_dof)
    lines = run.exc.freq_hz
    extra = freq_hz[~np.isin(np.round(freq_hz, 9), np.round(lines, 9))]
    # Fit the excited lines together with any other frequencies asked for (harmonics): the
    # per-period trend term is not orthogonal to the lines, so leaving them out would leak.
    allf = np.concatenate([lines, extra])
    if t_s is None and not _uniform(t_o):
        c = line_coefficients(t_o, y, allf, t0, run.exc.period_s, n)
    else:
        c = grid_line_coefficients(t_o, y, allf, t0, run.exc.period_s, n)
    idx = np.searchsorted(np.round(allf, 9), np.round(freq_hz, 9), sorter=np.argsort(
        np.round(allf, 9)))
    c = c[:, np.argsort(np.round(allf, 9))[idx]]
    return c / (2j * np.pi * freq_hz) ** domain_order(dom)


_PROJECTORS: dict = {}


def _uniform(t_s: np.ndarray) -> bool:
    """True when stamps are evenly spaced to a thousandth of a step (a grid projector then
    gives exactly the per-stamp least-squares fit)."""
    d = np.diff(t_s)
    return bool(d.size and np.max(np.abs(d - d.mean())) <= 1e-3 * d.mean())


def grid_line_coefficients(t_s: np.ndarray, x: np.ndarray, freq_hz: np.ndarray, t0_s: float,
                           period_s: float, n_periods: int) -> np.ndarray:
    """:func:`~stewart_emulator.analysis.describing.line_coefficients` for a simulation on a
    fixed grid: the same per-period least-squares fit, with its pseudo-inverse cached (the
    diagnosis reduces hundreds of simulated outputs on one grid)."""
    key = (t_s.shape[0], float(t_s[0]), float(t_s[-1]), tuple(np.round(freq_hz, 9)),
           round(t0_s, 9), round(period_s, 9), n_periods)
    proj = _PROJECTORS.get(key)
    if proj is None:
        proj = _projector(t_s, freq_hz, t0_s, period_s, n_periods)
        if len(_PROJECTORS) > 64:
            _PROJECTORS.clear()
        _PROJECTORS[key] = proj
    m = freq_hz.shape[0]
    out = np.full((n_periods, m), np.nan + 0j)
    for p, (sl, pinv) in enumerate(proj):
        if pinv is not None:
            coef = pinv @ x[sl]
            out[p] = coef[2:2 + m] - 1j * coef[2 + m:]
    return out


def _projector(t_s, freq_hz, t0_s, period_s, n_periods) -> list:
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    edges = np.searchsorted(t_s, t0_s + period_s * np.arange(n_periods + 1))
    proj, seen = [], {}
    dt = float(np.median(np.diff(t_s[: min(t_s.shape[0], 1000)])))
    for p in range(n_periods):
        sl = slice(edges[p], edges[p + 1])
        tau = t_s[sl] - (t0_s + p * period_s)
        if tau.shape[0] < 2 * w.shape[0] + 4:
            proj.append((sl, None))
            continue
        # On a uniform grid every period sees the same offsets: build its matrix once.
        key = (tau.shape[0], round(float(tau[0]) / dt, 3))
        if key not in seen:
            ph = np.outer(tau, w)
            a = np.hstack([np.ones((tau.shape[0], 1)), (tau - 0.5 * period_s)[:, None],
                           np.cos(ph), np.sin(ph)])
            seen[key] = np.linalg.solve(a.T @ a, a.T)
        proj.append((sl, seen[key]))
    return proj


def _stats(per_period: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of the mean of per-period complex values, times ``scale``."""
    p = per_period.shape[0]
    mean = per_period.mean(axis=0) * scale
    if p >= 2:
        se = np.sqrt(np.sum(np.abs(per_period - per_period.mean(axis=0)) ** 2, axis=0)
                     / (p - 1) / p) * np.abs(scale)
    else:
        se = np.abs(mean) * 0.0 + np.abs(mean).mean() * 0.05
    return mean, se


def _run_channels(i: int, run: Run, dof: str, df: DescribingFunction,
                  cu: np.ndarray) -> list[Channel]:
    f = run.exc.freq_hz
    u_mean = cu.mean(axis=0)
    # The value comes from the same line fit as every prediction (consistent by construction);
    # the describing function supplies its standard errors where its lines match.
    h, se = _stats(_per_period_lines(run, dof, f), 1.0 / u_mean)
    if df.gain_se is not None and df.freq_hz.shape == f.shape and np.allclose(df.freq_hz, f):
        se = np.hypot(df.gain_se, np.radians(df.phase_se_deg) * np.abs(df.response))
    ref = np.maximum(np.abs(h), 1e-12)
    chans = [Channel(dof, "main", i, dof, f, h, se, ref)]
    for e in run.out:
        if e == dof:
            continue
        yc = _per_period_lines(run, e, f, dof=dof)
        m, se = _stats(yc, 1.0 / u_mean)
        chans.append(Channel(f"{dof}->{e}", "cross", i, e, f, m, se, ref))
    nyq = 0.45 / max(run.dt_s, float(np.median(np.diff(run.out[dof][0]))))
    fh = harmonic_freqs(run.exc, nyq)
    amp = float(np.sqrt(np.mean(np.abs(u_mean) ** 2)))
    if fh.size:
        yc = _per_period_lines(run, dof, fh)
        m, se = _stats(yc, np.full(fh.shape, 1.0 / amp))
        chans.append(Channel(f"{dof}:harmonics", "harmonic", i, dof, fh, m, se,
                             np.full(fh.shape, float(np.mean(ref)))))
    if run.out[dof][2] == "position":
        chans.append(_dc_channel(i, run, dof))
    return chans


def _period_means(run: Run, t_s: np.ndarray, x: np.ndarray, dof: str) -> np.ndarray:
    t0, n = _window(run, dof)
    edges = np.searchsorted(t_s, t0 + run.exc.period_s * np.arange(n + 1))
    return np.array([np.mean(x[edges[p]:edges[p + 1]]) for p in range(n)])


def _dc_channel(i: int, run: Run, dof: str) -> Channel:
    t_o, y, _ = run.out[dof]
    means = _period_means(run, t_o, y, dof)
    t0, n = _window(run, dof)
    sel = (t_o >= t0) & (t_o < t0 + n * run.exc.period_s)
    ref = max(float(np.std(y[sel])), 1e-12)
    se = float(np.std(means, ddof=1) / math.sqrt(n)) if n >= 2 else 0.05 * ref
    return Channel(f"{dof}:dc", "dc", i, dof, np.zeros(1), np.array([means.mean() + 0j]),
                   np.array([se]), np.array([ref]))


# --- predicting ------------------------------------------------------------------------------


def simulate_outputs(model: Model, run: Run) -> dict:
    """Model output on ``run``'s setpoint, per measured DOF, in the measured domain.

    Returns DOF -> ``(t_s, x, domain)`` on the setpoint's uniform grid.
    """
    return outputs_from_states(run, model.simulate(run.t_s, run.u))


def outputs_from_states(run: Run, states: tuple) -> dict:
    """Simulated ``(pos, vel, acc)`` (each ``(n, 6)``) as DOF -> ``(t_s, x, domain)`` in the
    domains the run's output was measured in."""
    return {d: (run.t_s, states[domain_order(dom)][:, dof_index(d)], dom)
            for d, (_, _, dom) in run.out.items()}


def predict_channels(meas: Measurement, outputs_per_run: Sequence[dict]) -> list[np.ndarray]:
    """Channel values (aligned with ``meas.channels``) of simulated outputs per run."""
    out = []
    for ch in meas.channels:
        out.append(channel_value(meas, ch, outputs_per_run[ch.run]))
    return out


def channel_value(meas: Measurement, ch: Channel, outputs: dict) -> np.ndarray:
    """One channel's value for simulated ``outputs`` (DOF -> (t_s, x, domain))."""
    run = meas.runs[ch.run]
    t_s, x, dom = outputs[ch.out_dof]
    if ch.kind == "dc":
        return np.array([_period_means(run, t_s, x, meas.dof).mean() + 0j])
    yc = _per_period_lines(run, ch.out_dof, ch.freq_hz, t_s, x, dom, dof=meas.dof)
    if ch.kind == "harmonic":
        return yc.mean(axis=0) / run.amplitude
    return yc.mean(axis=0) / meas.input_cu[ch.run].mean(axis=0)


def predict(model: Model, meas: Measurement) -> list[np.ndarray]:
    """Channel values of ``model`` simulated on every run of ``meas``."""
    return predict_channels(meas, [simulate_outputs(model, r) for r in meas.runs])


# --- the error -------------------------------------------------------------------------------


def misfit(meas: Measurement, predicted: Sequence[np.ndarray]) -> Misfit:
    """The documented error and chi-square of ``predicted`` channel values."""
    per_run: dict[int, float] = {}
    chan_err: dict[str, float] = {}
    chi2 = 0.0
    for ch, p in zip(meas.channels, predicted):
        r = (ch.measured - p) / ch.ref
        s = ch.sigma / ch.ref
        w = 1.0 / (s * s + FLOOR * FLOOR)
        e2 = float(np.sum(w * np.abs(r) ** 2) / np.sum(w))
        per_run[ch.run] = per_run.get(ch.run, 0.0) + e2
        chan_err[ch.name if len(meas.runs) == 1 else f"{ch.name}#{ch.run}"] = math.sqrt(e2)
        scale = 2.0 if ch.kind != "dc" else 1.0
        chi2 += scale * float(np.sum(w * np.abs(r) ** 2))
    err = math.sqrt(float(np.mean(list(per_run.values()))))
    return Misfit(err, chi2, meas.real_dof, chan_err)


def weighted_residuals(meas: Measurement, predicted: Sequence[np.ndarray]) -> np.ndarray:
    """Real vector whose squared sum is ``misfit(...).chi2`` (for least squares)."""
    parts = []
    for ch, p in zip(meas.channels, predicted):
        r = (ch.measured - p) / ch.ref
        s = ch.sigma / ch.ref
        wr = r / np.sqrt(s * s + FLOOR * FLOOR)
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


def _line_residuals(ch: Channel, p: np.ndarray) -> tuple[LineResidual, ...]:
    out = []
    for k, f in enumerate(ch.freq_hz):
        pk = p[k] if abs(p[k]) > 1e-300 else 1e-300
        ratio = ch.measured[k] / pk
        band = ch.sigma[k] / abs(pk)
        g = abs(ratio)
        dphi = math.degrees(math.atan2(min(band, g), g)) if g > 0 else 180.0
        ph = math.degrees(float(np.angle(ratio)))
        sig = math.hypot(ch.sigma[k], FLOOR * ch.ref[k])
        out.append(LineResidual(float(f), g, ph, (max(g - 1.96 * band, 0.0), g + 1.96 * band),
                                (ph - 1.96 * dphi, ph + 1.96 * dphi),
                                bool(abs(ch.measured[k] - p[k]) > OUTSIDE_FACTOR * sig)))
    return tuple(out)


def _time_residual(meas: Measurement, outputs: dict) -> tuple[np.ndarray, ...]:
    """Measured and simulated driven-DOF output on the measured stamps over the periods."""
    run = meas.runs[0]
    t_o, y, _ = run.out[meas.dof]
    t0, n = _window(run, meas.dof)
    sel = (t_o >= t0) & (t_o < t0 + n * run.exc.period_s)
    ts, xs, _ = outputs[meas.dof]
    return t_o[sel], y[sel], np.interp(t_o[sel], ts, xs)


def compare(meas: Measurement, models: Sequence[tuple[str, Model]]) -> CompareResult:
    """Every ``(label, model)`` against ``meas``."""
    return CompareResult(meas.dof, tuple(compare_model(meas, m, lab) for lab, m in models),
                         meas.dfs[0] if meas.dfs else None)
