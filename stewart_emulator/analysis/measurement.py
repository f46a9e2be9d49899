"""The measurement: recordings of a periodic test signal reduced to channels of line values,
and a model's prediction reduced exactly as the measurement is.

One module serves ``analyse``, ``compare``, ``diagnose`` and ``compensate``:

* :func:`make_run` takes a setpoint pose series and a measured output series (pose, IMU,
  twist or accel) and finds the excitation;
* :func:`measure` reduces runs to :class:`Channel` s of complex line values with standard
  errors (spread over whole periods);
* :func:`simulate_outputs` / :func:`sensed_outputs` turn a model's response into what the
  sensor would have reported, on the sensor's own stamps, and :func:`channel_value` reduces it
  with the very projector the measured values went through.

How a prediction is made to match the measurement (issue 9: the truth must be accepted):

1. **Setpoint reconstruction.**  The recorded setpoint samples are interpolated by a quintic
   spline onto a fine grid (step at most :data:`SIM_DT_MAX_S`); its derivatives give the input
   velocity and acceleration.  On a 100 Hz multisine the spline's gain error at 7 Hz is below
   1e-6 in position and 1e-5 in acceleration (``test_measurement``).
2. **Simulation** of the model on that grid, so that block discretisation errors (which scale
   with ``(f dt)^2``) stay below 1e-3 in the band.
3. **Sensing.**  Position outputs (poses) are the simulated position at each recorded stamp.
   Rate and acceleration outputs (an IMU) are, with ``sensor="average"`` (the default), the
   mean over the sensor's sample interval ``T`` centred on the stamp: a gyro reads
   ``(x(t + T/2) - x(t - T/2)) / T`` and an accelerometer ``(v(t + T/2) - v(t - T/2)) / T``.
   That is what an integrating digital IMU reports, and it needs no acceleration from a
   nonlinear block (whose instantaneous acceleration is an impulse train at a saturation's
   end): the velocity difference is kinematically consistent.  ``sensor="instant"`` samples
   the rate or acceleration at the stamp instead.
4. **Reduction** with the same per-period least-squares projector, on the same stamps, as the
   measured output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from scipy.interpolate import make_interp_spline

from stewart_emulator.analysis.describing import (  # noqa: F401  (POOL_* re-exported)
    POOL_MIN, POOL_SPAN, Excitation, covered_periods, dof_signal, domain_order,
    estimate_describing_function, find_excitation, line_variance)
from stewart_emulator.analysis.estimator_choice import choose_estimator
from stewart_emulator.analysis.excitation import design_variance_factor
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.dofs import DOFS, dof_index
from stewart_emulator.core.model import Model
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import AnalysisError

POSE_FIELDS = DOFS
#: Largest simulation step of a prediction (s).
SIM_DT_MAX_S = 0.001
#: Sensor models of rate and acceleration outputs (module docstring, step 3).
SENSOR_MODELS = ("average", "instant")
#: Lines weaker than the strongest by more than this (dB) are not test-signal lines (stamp
#: rounding of bag times puts faint spurs 20 dB over a -90 dB input floor).
LINE_SPAN_DB = 50.0


@dataclass(frozen=True)
class Run:
    """One recording: the setpoint, its fine reconstruction and the measured output per DOF.

    Attributes
    ----------
    label : name of the recording.
    t_s : (n,) uniform grid of the setpoint (s since the first setpoint).
    u : (n, 6) setpoint positions (m, rad) on ``t_s``.
    exc : the excitation found in the driven DOF of the setpoint.
    out : DOF -> ``(t_s, x, domain)`` of the measured output (own stamps).
    dt_s : setpoint grid step (s).
    amplitude : RMS over lines of the driven input's position amplitude (m or rad); set by
        :func:`measure`.
    sim_t_s : (N,) uniform simulation grid (s), step ``sim_dt_s`` <= :data:`SIM_DT_MAX_S`.
    sim_u, sim_v, sim_a : (N, 6) reconstructed setpoint position, velocity, acceleration.
    sensor : ``"average"`` or ``"instant"`` (module docstring).
    sample_interval_s : DOF -> the output's median stamp interval (s).
    estimator : ``"lines"`` (a periodic input's line fit) or ``"fir"`` (any input,
        :mod:`stewart_emulator.analysis.spectral`; ``exc`` then spans the analysed record).
    plan : the estimator's plan of a ``"fir"`` run.
    choice : the :class:`~stewart_emulator.analysis.estimator_choice.EstimatorChoice` that
        picked ``estimator`` (None for a run built by hand).
    """

    label: str
    t_s: np.ndarray
    u: np.ndarray
    exc: Excitation
    out: dict
    dt_s: float
    amplitude: float = 0.0
    sim_t_s: np.ndarray = field(default=None, repr=False)
    sim_u: np.ndarray = field(default=None, repr=False)
    sim_v: np.ndarray = field(default=None, repr=False)
    sim_a: np.ndarray = field(default=None, repr=False)
    sensor: str = "average"
    sample_interval_s: dict = field(default_factory=dict)
    estimator: str = "lines"
    plan: object = field(default=None, repr=False)
    choice: object = field(default=None, repr=False)

    @property
    def sim_dt_s(self) -> float:
        return float(self.sim_t_s[1] - self.sim_t_s[0])

    def sense(self, dof: str, pos: np.ndarray, vel: np.ndarray,
              acc: np.ndarray) -> np.ndarray:
        """What the output of ``dof`` reads for simulated ``(pos, vel, acc)`` (each (N,) on
        ``sim_t_s``), on the output's own stamps, in its own domain."""
        t_o, _, dom = self.out[dof]
        if dom == "position":
            return _hermite(self.sim_t_s, pos, vel, t_o)
        src, dsrc = (pos, vel) if dom == "velocity" else (vel, acc)
        half = 0.5 * self.sample_interval_s.get(dof, 0.0)
        if self.sensor == "instant" or half <= 0.0:
            return _hermite(self.sim_t_s, dsrc, None, t_o)
        return (_hermite(self.sim_t_s, src, dsrc, t_o + half)
                - _hermite(self.sim_t_s, src, dsrc, t_o - half)) / (2.0 * half)


def _hermite(t: np.ndarray, y: np.ndarray, dy: np.ndarray | None,
             tq: np.ndarray) -> np.ndarray:
    """``y`` on the uniform grid ``t`` at ``tq``: cubic Hermite with slopes ``dy`` (linear
    when None); held at the ends."""
    dt = float(t[1] - t[0])
    s = np.clip((tq - t[0]) / dt, 0.0, t.shape[0] - 1 - 1e-9)
    i = np.floor(s).astype(np.int64)
    a = s - i
    y0, y1 = y[i], y[i + 1]
    if dy is None:
        return y0 + a * (y1 - y0)
    m0, m1 = dy[i] * dt, dy[i + 1] * dt
    a2, a3 = a * a, a * a * a
    return ((2 * a3 - 3 * a2 + 1) * y0 + (a3 - 2 * a2 + a) * m0 + (-2 * a3 + 3 * a2) * y1
            + (a3 - a2) * m1)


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
    #: degrees of freedom of the variance estimate behind ``sigma`` (inf: known)
    sigma_dof: float = math.inf

    @property
    def real_dof(self) -> int:
        """Real degrees of freedom (2 per complex line, 1 for the DC line)."""
        return self.freq_hz.shape[0] * (1 if self.kind == "dc" else 2)


@dataclass(frozen=True)
class Measurement:
    """A reduced measurement of driven DOF ``dof``.

    Channels: ``main`` (the driven DOF's describing function, position over position),
    ``cross`` (each other measured DOF at the driven lines), ``harmonic`` (the driven DOF's
    output at 2x and 3x each line not itself excited, over the mean input line amplitude),
    ``dc`` (position outputs only: the mean over the periods).
    """

    dof: str
    runs: tuple[Run, ...]
    channels: tuple[Channel, ...]
    dfs: tuple[DescribingFunction, ...]
    input_cu: tuple[np.ndarray, ...] = field(default=())

    @property
    def real_dof(self) -> int:
        return sum(c.real_dof for c in self.channels)

    @property
    def estimator(self) -> str:
        """``"lines"``, ``"fir"`` or ``"mixed"``: how the runs were reduced."""
        kinds = {r.estimator for r in self.runs}
        return kinds.pop() if len(kinds) == 1 else "mixed"

    def estimator_choices(self) -> list[dict]:
        """Per run, which estimator reduced it and why (``EstimatorChoice.to_json`` with
        the run's ``label``); a run built without a choice says only its estimator."""
        out = []
        for r in self.runs:
            doc = r.choice.to_json() if r.choice is not None else {
                "estimator": r.estimator, "requested": None, "reason": "built by the caller"}
            out.append({"run": r.label, **doc})
        return out


# --- building a measurement ----------------------------------------------------------------


def make_run(setpoint: TimeSeries, output: TimeSeries, dof: str, label: str = "run",
             period_s: float | None = None, sensor: str = "average",
             estimator: str = "auto") -> Run:
    """A :class:`Run` from a setpoint pose series and a measured output series.

    ``period_s`` gives the test signal's period when known (found from the input otherwise);
    ``sensor`` is the model of rate and acceleration outputs (:data:`SENSOR_MODELS`);
    ``estimator`` is ``"lines"`` (a periodic input), ``"fir"`` (any input,
    :mod:`stewart_emulator.analysis.spectral`) or ``"auto"``: chosen on the evidence of the
    input (:func:`~stewart_emulator.analysis.estimator_choice.choose_estimator`: at least two
    whole periods and the input's power on the lines, else fir); ``Run.choice`` says which
    and why.

    Raises
    ------
    AnalysisError : the setpoint lacks pose fields, or no output field fits a DOF.
    """
    dof_index(dof)
    if sensor not in SENSOR_MODELS:
        raise AnalysisError(f"sensor model must be one of {', '.join(SENSOR_MODELS)}, "
                            f"got {sensor!r}")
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
    out, intervals = {}, {}
    for d in DOFS:
        try:
            t_o, x_o, dom = dof_signal(output, d)
        except AnalysisError:
            continue
        t_o = np.asarray(t_o, dtype=float) - origin
        out[d] = (t_o, x_o, dom)
        intervals[d] = float(np.median(np.diff(t_o))) if t_o.shape[0] > 1 else 0.0
    if dof not in out:
        raise AnalysisError(f"output {output.topic or 'series'} has no field for {dof}")
    t_out = out[dof][0]
    nyq = 0.45 / max(dt, float(np.median(np.diff(t_out))))
    choice = choose_estimator(t, u[:, dof_index(dof)], "position", requested=estimator,
                              max_freq_hz=nyq, period_s=period_s)
    exc = _strong_lines(choice.excitation) if choice.estimator == "lines" else None
    sim_t, su, sv, sa = _reconstruct(t_in, u_raw, t)
    run = Run(label, t, u, exc, out, dt, sim_t_s=sim_t, sim_u=su, sim_v=sv, sim_a=sa,
              sensor=sensor, sample_interval_s=intervals, choice=choice)
    if exc is None:  # not periodic (or asked): any input, analysis/spectral.py
        from stewart_emulator.analysis.spectral import fir_run
        return fir_run(run, dof)
    return run


def _reconstruct(t_in: np.ndarray, u_raw: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """The setpoint on a fine uniform grid by a quintic spline through its samples, with the
    spline's first and second derivatives (module docstring, step 1)."""
    keep = np.concatenate([[True], np.diff(t_in) > 1e-9])
    t_k, u_k = t_in[keep], u_raw[keep]
    dt = float(t[1] - t[0])
    k = max(1, int(math.ceil(dt / SIM_DT_MAX_S - 1e-9)))
    sim_dt = dt / k
    sim_t = t[0] + sim_dt * np.arange((t.shape[0] - 1) * k + 1)
    if t_k.shape[0] < 6:
        raise AnalysisError(f"the setpoint has {t_k.shape[0]} distinct samples; a test "
                            f"signal needs many more")
    spline = make_interp_spline(t_k, u_k, k=5, axis=0)
    return sim_t, spline(sim_t), spline(sim_t, 1), spline(sim_t, 2)


def _strong_lines(exc: Excitation) -> Excitation:
    keep = exc.line_db >= float(np.max(exc.line_db)) - LINE_SPAN_DB
    return Excitation(exc.period_s, exc.harmonic[keep], exc.t0_s, exc.n_periods,
                      exc.line_db[keep])


def measure(runs: Sequence[Run], dof: str) -> Measurement:
    """Reduce recordings of a test signal in ``dof`` to channels (see :class:`Measurement`)."""
    channels: list[Channel] = []
    dfs, cus, runs_amp = [], [], []
    for i, run in enumerate(runs):
        if run.estimator == "fir":  # a non-periodic input: analysis/spectral.py
            from stewart_emulator.analysis.spectral import run_channels
            chans, df = run_channels(i, run, dof)
            _note_choice(df, run)
            runs_amp.append(run)
            dfs.append(df)
            cus.append(np.zeros((1, 0), complex))
            channels.extend(chans)
            continue
        df = _main_df(run, dof)
        _note_choice(df, run)
        cu = _input_lines(run, dof, run.exc.freq_hz)
        amp = float(np.sqrt(np.mean(np.abs(cu.mean(axis=0)) ** 2)))
        run = replace(run, amplitude=amp)
        runs_amp.append(run)
        dfs.append(df)
        cus.append(cu)
        channels.extend(_run_channels(i, run, dof, df, cu))
    return Measurement(dof, tuple(runs_amp), tuple(channels), tuple(dfs), tuple(cus))


def _note_choice(df: DescribingFunction, run: Run) -> None:
    """Carry the run's estimator choice into its describing function's ``extra``."""
    if run.choice is not None:
        df.extra["estimator_choice"] = run.choice.to_json()


def _main_df(run: Run, dof: str) -> DescribingFunction:
    t_o, y, dom = run.out[dof]
    return estimate_describing_function((run.t_s, run.u[:, dof_index(dof)]), (t_o, y), dof,
                                        "position", dom, domain="position",
                                        excitation=run.exc)


def window(run: Run, dof: str) -> tuple[float, int]:
    """Whole periods of the excitation covered by the output's stamps."""
    return covered_periods(run.out[dof][0], run.exc)


def _input_lines(run: Run, dof: str, freq_hz: np.ndarray) -> np.ndarray:
    t0, n = window(run, dof)
    return projected_lines(run.t_s, run.u[:, dof_index(dof)], freq_hz, t0, run.exc.period_s, n)


def harmonic_freqs(exc: Excitation, max_freq_hz: float) -> np.ndarray:
    """Frequencies (Hz) of 2x and 3x every line that are not themselves excited."""
    k = set(int(v) for v in exc.harmonic)
    h = sorted({m * kk for kk in k for m in (2, 3)} - k)
    f = np.array(h, dtype=float) / exc.period_s
    return f[f <= max_freq_hz]


def per_period_lines(run: Run, out_dof: str, freq_hz: np.ndarray, x: np.ndarray | None = None,
                     dof: str | None = None) -> np.ndarray:
    """Per-period line amplitudes of an output on its own stamps (the measured values, or a
    prediction ``x`` on the same stamps), converted to the position domain."""
    t_o, y, dom = run.out[out_dof]
    x = y if x is None else x
    t0, n = window(run, dof or out_dof)
    allf, cols = _fitted(run, freq_hz)
    c = projected_lines(t_o, x, allf, t0, run.exc.period_s, n)[:, cols]
    return c / (2j * np.pi * freq_hz) ** domain_order(dom)


def _fitted(run: Run, freq_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The frequencies the per-period fit holds for ``freq_hz`` -- the excited lines and any
    other frequency asked for (harmonics: the per-period trend term is not orthogonal to the
    lines, so leaving them out would leak) -- and the columns of ``freq_hz`` among them."""
    lines = run.exc.freq_hz
    f = np.asarray(freq_hz, dtype=float)
    allf = np.concatenate([lines, f[~np.isin(np.round(f, 9), np.round(lines, 9))]])
    order = np.argsort(np.round(allf, 9))
    idx = np.searchsorted(np.round(allf, 9), np.round(f, 9), sorter=order)
    return allf, order[idx]


_PROJECTORS: dict = {}


def projected_lines(t_s: np.ndarray, x: np.ndarray, freq_hz: np.ndarray, t0_s: float,
                    period_s: float, n_periods: int) -> np.ndarray:
    """Least-squares complex amplitudes ``(n_periods, m)`` of the lines in each whole period
    (the model of :func:`~stewart_emulator.analysis.describing.line_coefficients`: offset,
    trend and the lines, at the samples' own stamps), with the projector cached per stamps,
    so that a measurement and its hundreds of predictions are reduced by the same matrices."""
    key = (t_s.shape[0], float(t_s[0]), float(t_s[-1]), float(t_s[t_s.shape[0] // 2]),
           tuple(np.round(freq_hz, 9)), round(t0_s, 9), round(period_s, 9), n_periods)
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
    proj = []
    for p in range(n_periods):
        sl = slice(edges[p], edges[p + 1])
        tau = t_s[sl] - (t0_s + p * period_s)
        if tau.shape[0] < 2 * w.shape[0] + 4:
            proj.append((sl, None))
            continue
        ph = np.outer(tau, w)
        a = np.hstack([np.ones((tau.shape[0], 1)), (tau / period_s - 0.5)[:, None],
                       np.cos(ph), np.sin(ph)])
        proj.append((sl, np.linalg.solve(a.T @ a, a.T)))
    return proj


def _design(run: Run, freq_hz: np.ndarray) -> np.ndarray:
    """The per-period fit's variance inflation at ``freq_hz`` (:func:`~stewart_emulator.
    analysis.excitation.design_variance_factor`), for the design :func:`per_period_lines`
    fits (:func:`_fitted`)."""
    allf, cols = _fitted(run, freq_hz)
    return design_variance_factor(allf * run.exc.period_s)[cols]


def _stats(per_period: np.ndarray, scale: np.ndarray, freq_hz: np.ndarray, domain: str,
           design: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Mean of per-period complex values times ``scale``, its standard error, and the degrees
    of freedom of that standard error: the one line covariance
    (:func:`~stewart_emulator.analysis.describing.line_variance`; the spread over the periods
    taken back to the output's own ``domain``, where its noise is white, and pooled with the
    lines nearby).  ``sigma`` is the complex standard error (real and imaginary parts carry
    ``sigma^2 / 2`` each).  ``design`` (m,) is the line fit's own variance inflation, taken
    out before pooling (:func:`_design`)."""
    p = per_period.shape[0]
    mean = per_period.mean(axis=0) * scale
    if p < 2:
        return mean, np.abs(mean) * 0.0 + np.abs(mean).mean() * 0.05, math.inf
    w = np.abs(2 * np.pi * np.asarray(freq_hz, dtype=float)) ** (2 * domain_order(domain))
    if design is not None:
        w = w / design
    var, nu = line_variance(per_period, freq_hz, w)
    return mean, np.sqrt(var) * np.abs(scale), nu


def _run_channels(i: int, run: Run, dof: str, df: DescribingFunction,
                  cu: np.ndarray) -> list[Channel]:
    f = run.exc.freq_hz
    u_mean = cu.mean(axis=0)
    # The value comes from the same line fit as every prediction (consistent by construction);
    # its standard error from the periods' spread, pooled over nearby lines (_stats).
    design = _design(run, f)
    h, se, nu = _stats(per_period_lines(run, dof, f), 1.0 / u_mean, f, run.out[dof][2], design)
    ref = np.maximum(np.abs(h), 1e-12)
    chans = [Channel(dof, "main", i, dof, f, h, se, ref, nu)]
    for e in run.out:
        if e == dof:
            continue
        m, se, nu = _stats(per_period_lines(run, e, f, dof=dof), 1.0 / u_mean, f,
                           run.out[e][2], design)
        chans.append(Channel(f"{dof}->{e}", "cross", i, e, f, m, se, ref, nu))
    nyq = 0.45 / max(run.dt_s, float(np.median(np.diff(run.out[dof][0]))))
    fh = harmonic_freqs(run.exc, nyq)
    amp = float(np.sqrt(np.mean(np.abs(u_mean) ** 2)))
    if fh.size:
        m, se, nu = _stats(per_period_lines(run, dof, fh), np.full(fh.shape, 1.0 / amp), fh,
                           run.out[dof][2], _design(run, fh))
        chans.append(Channel(f"{dof}:harmonics", "harmonic", i, dof, fh, m, se,
                             np.full(fh.shape, float(np.mean(ref))), nu))
    if run.out[dof][2] == "position":
        chans.append(_dc_channel(i, run, dof))
    return chans


def period_means(run: Run, x: np.ndarray, dof: str) -> np.ndarray:
    """Mean of the driven DOF's output values ``x`` (on its stamps) in each whole period."""
    t_o = run.out[dof][0]
    t0, n = window(run, dof)
    edges = np.searchsorted(t_o, t0 + run.exc.period_s * np.arange(n + 1))
    return np.array([np.mean(x[edges[p]:edges[p + 1]]) for p in range(n)])


def _dc_channel(i: int, run: Run, dof: str) -> Channel:
    t_o, y, _ = run.out[dof]
    means = period_means(run, y, dof)
    t0, n = window(run, dof)
    sel = (t_o >= t0) & (t_o < t0 + n * run.exc.period_s)
    ref = max(float(np.std(y[sel])), 1e-12)
    se = float(np.std(means, ddof=1) / math.sqrt(n)) if n >= 2 else 0.05 * ref
    return Channel(f"{dof}:dc", "dc", i, dof, np.zeros(1), np.array([means.mean() + 0j]),
                   np.array([se]), np.array([ref]), float(n - 1) if n >= 2 else math.inf)


# --- predicting ------------------------------------------------------------------------------


def simulate_states(model: Model, run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``model``'s ``(pos, vel, acc)``, each ``(N, 6)``, on the run's simulation grid."""
    return model.simulate(run.sim_t_s, run.sim_u, run.sim_v, run.sim_a)


def sensed_outputs(run: Run, states: tuple) -> dict:
    """Simulated ``(pos, vel, acc)`` on the simulation grid as DOF -> ``(t_s, x, domain)``:
    what each measured output would read, on its own stamps (module docstring, step 3)."""
    return {d: (t_o, run.sense(d, *(s[:, dof_index(d)] for s in states)), dom)
            for d, (t_o, _, dom) in run.out.items()}


def simulate_outputs(model: Model, run: Run) -> dict:
    """Model output on ``run``'s setpoint as each measured output would read it."""
    return sensed_outputs(run, simulate_states(model, run))


def channel_value(meas: Measurement, ch: Channel, outputs: dict) -> np.ndarray:
    """One channel's value for sensed ``outputs`` (DOF -> (t_s, x, domain) on the measured
    stamps)."""
    run = meas.runs[ch.run]
    if run.estimator == "fir":  # the measurement's own estimator (spectral.py)
        from stewart_emulator.analysis.spectral import channel_value as fir_value
        return fir_value(run, ch, outputs)
    x = outputs[ch.out_dof][1]
    if ch.kind == "dc":
        return np.array([period_means(run, x, meas.dof).mean() + 0j])
    yc = per_period_lines(run, ch.out_dof, ch.freq_hz, x, dof=meas.dof)
    if ch.kind == "harmonic":
        return yc.mean(axis=0) / run.amplitude
    return yc.mean(axis=0) / meas.input_cu[ch.run].mean(axis=0)


def predict_channels(meas: Measurement, outputs_per_run: Sequence[dict]) -> list[np.ndarray]:
    """Channel values (aligned with ``meas.channels``) of sensed outputs per run."""
    return [channel_value(meas, ch, outputs_per_run[ch.run]) for ch in meas.channels]


def predict(model: Model, meas: Measurement) -> list[np.ndarray]:
    """Channel values of ``model`` simulated on every run of ``meas``."""
    return predict_channels(meas, [simulate_outputs(model, r) for r in meas.runs])
