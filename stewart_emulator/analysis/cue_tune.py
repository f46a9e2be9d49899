"""A classical washout tuned on flights: its gains and break frequencies fitted to minimise
the cue error of a set of JSBSim flights while staying inside Table 1 with a margin, and
judged on flights it was not tuned on.

Each flight is stepped offline (``core/flight.py``: JSBSim, no ROS) and run through the chain
simulated in one process as ``analysis/omct.py``'s ``simulate_chain`` does it (the washout
stepper at the chain's rate on the vehicle samples interpolated as the cueing node does,
the emulated model's and the host's batch simulation, the IMU's measurement equation, no
sensor noise).  The **cost** of a washout on a flight is the mean over the six channels of
``(rms error / threshold)^2`` (``analysis/cues.py``: the cabin's cue minus the vehicle's,
in units of each channel's perception threshold) over the flight's window; of a set, the
mean over its flights.  **Inside Table 1 with a margin**: over the flight's window (the hold
excluded: the onset of the held first state from rest is the same for every washout) the
washout clips no position and sends no speed or acceleration beyond Table 1 (its own
counters), and the emulated platform's pose uses at most ``1 - margin`` of each DOF's
range, speed and acceleration; a washout that does not is penalised
(:func:`violation`), so the optimum sits inside.

The fit: Nelder-Mead on the logarithms of :data:`TUNED` (12 parameters), bounded, from the
base preset; orders, dampings, ``omega_b`` and the tilt's rate and angle limits are kept.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.optimize import minimize

from stewart_emulator.analysis.cues import (
    CHANNELS, Thresholds, cue_fidelity, envelope_use, vehicle_inputs)
from stewart_emulator.analysis.omct import IMU_FIELDS, CueingChain
from stewart_emulator.core.cueing import Washout, WashoutConfig
from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.flight import Flight, FlightConfig
from stewart_emulator.core.frames import (
    GRAVITY_M_S2, euler_rates_to_body, euler_to_matrix, euler_to_quat)
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import ConfigError

#: ``(name, channel group, axes, parameter, lower, upper)``: what the fit moves.  Tilt and
#: the roll/pitch rotations share one value for both axes.
TUNED = (
    ("surge_gain", "translation", ("surge",), "gain", 0.05, 1.0),
    ("surge_omega", "translation", ("surge",), "omega_hp_rad_s", 0.2, 6.0),
    ("sway_gain", "translation", ("sway",), "gain", 0.05, 1.0),
    ("sway_omega", "translation", ("sway",), "omega_hp_rad_s", 0.2, 6.0),
    ("heave_gain", "translation", ("heave",), "gain", 0.05, 1.0),
    ("heave_omega", "translation", ("heave",), "omega_hp_rad_s", 0.2, 6.0),
    ("tilt_gain", "tilt", ("surge", "sway"), "gain", 0.05, 1.0),
    ("tilt_omega", "tilt", ("surge", "sway"), "omega_lp_rad_s", 0.2, 6.0),
    ("roll_pitch_gain", "rotation", ("roll", "pitch"), "gain", 0.05, 1.0),
    ("roll_pitch_omega", "rotation", ("roll", "pitch"), "omega_hp_rad_s", 0.05, 3.0),
    ("yaw_gain", "rotation", ("yaw",), "gain", 0.05, 1.0),
    ("yaw_omega", "rotation", ("yaw",), "omega_hp_rad_s", 0.05, 3.0),
)


@dataclass(frozen=True)
class FlightSpec:
    """A flight to tune or judge on: a JSBSim script, from ``start_s`` for ``duration_s``,
    its first state held ``hold_s`` first (as ``fly`` holds it)."""

    script: str
    start_s: float = 0.0
    duration_s: float = 0.0
    hold_s: float = 5.0

    @classmethod
    def parse(cls, text: str) -> "FlightSpec":
        """``SCRIPT[:START[:DURATION]]`` (s)."""
        parts = text.split(":")
        try:
            nums = [float(p) for p in parts[1:3]]
        except ValueError:
            raise ConfigError(f"a flight is SCRIPT[:START_S[:DURATION_S]], got {text!r}"
                              ) from None
        return cls(parts[0], *nums)

    def label(self) -> str:
        return f"{self.script}:{self.start_s:g}:{self.duration_s:g}"


@dataclass(frozen=True)
class FlightRecord:
    """A flight's vehicle samples (its own rate), the first ``hold_s`` held."""

    spec: FlightSpec
    vehicle: TimeSeries
    window_s: tuple[float, float]


def record_flight(spec: FlightSpec) -> FlightRecord:
    """Step the flight offline: its samples on ``k dt``, the first state held ``hold_s``."""
    f = Flight(FlightConfig(spec.script, start_s=spec.start_s, duration_s=spec.duration_s))
    rows = [f.imu_floats()]
    while f.step():
        rows.append(f.imu_floats())
    if len(rows) == f.steps:  # the last step ended it by its duration: its state too
        rows.append(f.imu_floats())
    dt = f.dt_s
    f.close()
    n_hold = int(round(spec.hold_s / dt))
    vals = np.array([rows[0]] * n_hold + rows)
    t = np.arange(vals.shape[0]) * dt
    return FlightRecord(spec, TimeSeries(t, vals, IMU_FIELDS, spec.label()),
                        (n_hold * dt, t[-1]))


@dataclass(frozen=True)
class SimRun:
    """One flight through the simulated chain: the cabin's IMU, the emulated platform's
    pose, the washout's counters over the flight's window (after the hold: the onset of
    the held first state from rest is the same for every washout, and the emulator's
    limiter takes it in the pipeline)."""

    cabin: TimeSeries
    pose: TimeSeries
    washout_stats: dict
    window_s: tuple[float, float]


def simulate(chain: CueingChain, rec: FlightRecord, rate_hz: float = 100.0) -> SimRun:
    """The flight through ``chain`` at ``rate_hz`` (see the module docstring)."""
    t = np.arange(0.0, rec.vehicle.t_s[-1], 1.0 / rate_hz)
    x, att = vehicle_inputs(rec.vehicle, t)
    wo = Washout(chain.washout, 1.0 / rate_hz)
    setp = np.empty((t.size, 6))
    k0 = int(np.searchsorted(t, rec.window_s[0]))
    at_start: dict = {}
    for k in range(t.size):
        if k == k0:
            at_start = wo.stats.to_dict()
        setp[k] = wo.step(x[k, 0:3], x[k, 3:6], x[k, 6:8] if att[k] else None)
    counters = {key: n - at_start.get(key, 0) for key, n in wo.stats.to_dict().items()}
    spline = make_interp_spline(t, setp, k=5, axis=0)
    p, v, a = chain.model.simulate(t, setp, spline(t, 1), spline(t, 2))
    pose = TimeSeries(t, p, DOFS, "emulated platform")
    hp, hv, ha = (chain.host.simulate(t, z)[0] for z in (p, v, a))
    r = euler_to_matrix(hp[:, 3:6])
    sf = np.einsum("nji,nj->ni", r, ha[:, :3] + np.array([0.0, 0.0, GRAVITY_M_S2]))
    rate = euler_rates_to_body(hp[:, 3:6], hv[:, 3:6])
    meas = chain.sensor.model().simulate(t, np.concatenate([sf, rate], 1))[0]
    q = euler_to_quat(hp[:, 3], hp[:, 4], hp[:, 5])
    cabin = TimeSeries(t, np.concatenate([meas, q], 1), IMU_FIELDS, "cabin")
    return SimRun(cabin, pose, counters, rec.window_s)


def violation(run: SimRun, margin: float) -> float:
    """How far a run is outside Table 1 with ``margin``: 0 inside; the washout's clipped and
    beyond-Table-1 ticks and the pose's use beyond ``1 - margin`` otherwise."""
    st = run.washout_stats
    ticks = (st["position_clipped"] + st["velocity_beyond_envelope"]
             + st["acceleration_beyond_envelope"])
    use = envelope_use(run.pose, run.window_s)
    over = sum(max(0.0, getattr(e, k) - (1.0 - margin)) for e in use
               for k in ("position", "velocity", "acceleration"))
    return float(ticks) / 100.0 + (1.0 if ticks else 0.0) + over


def cost_of(rec: FlightRecord, run: SimRun, thresholds: Thresholds) -> tuple[float, dict]:
    """``(cost, per channel rms error / threshold)`` of one flight."""
    res = cue_fidelity(rec.vehicle, run.cabin, rec.window_s, thresholds=thresholds)
    per = {c.name: c.rms_error / c.threshold for c in res.channels}
    return float(np.mean([v * v for v in per.values()])), per


@dataclass(frozen=True)
class Judgement:
    """A washout on a set of flights: per flight its cost, per channel error (thresholds),
    violation and the washout's counters; the mean cost; inside (no violation anywhere)."""

    washout: str
    flights: dict
    cost: float
    inside: bool

    def to_json(self) -> dict:
        return {"washout": self.washout, "cost": self.cost, "inside": self.inside,
                "flights": self.flights}


def judge(washout: WashoutConfig, base: CueingChain, records: Sequence[FlightRecord], *,
          margin: float = 0.1, rate_hz: float = 100.0,
          thresholds: Thresholds = Thresholds()) -> Judgement:
    """The washout in ``base``'s chain on every flight."""
    chain = dataclasses.replace(base, washout=washout)
    out, costs, inside = {}, [], True
    for rec in records:
        run = simulate(chain, rec, rate_hz)
        c, per = cost_of(rec, run, thresholds)
        v = violation(run, margin)
        use = envelope_use(run.pose, run.window_s)
        out[rec.spec.label()] = {
            "cost": c, "error_in_thresholds": per, "violation": v,
            "clipped_ticks": run.washout_stats["position_clipped"],
            "beyond_table1_ticks": run.washout_stats["velocity_beyond_envelope"]
            + run.washout_stats["acceleration_beyond_envelope"],
            "largest_table1_use": max(max(e.position, e.velocity, e.acceleration)
                                      for e in use)}
        costs.append(c)
        inside = inside and v == 0.0
    return Judgement(washout.name, out, float(np.mean(costs)), inside)


def apply(base: WashoutConfig, values: dict, name: str) -> WashoutConfig:
    """``base`` with the :data:`TUNED` parameters set to ``values``."""
    parts = {k: dict(getattr(base, k)) for k in ("translation", "tilt", "rotation")}
    for key, group, axes, param, _, _ in TUNED:
        for axis in axes:
            parts[group][axis] = dataclasses.replace(parts[group][axis],
                                                     **{param: float(values[key])})
    return dataclasses.replace(base, name=name, **parts)


def current(base: WashoutConfig) -> dict:
    """The :data:`TUNED` parameters' values in ``base`` (the first axis of a shared one)."""
    return {key: float(getattr(getattr(base, group)[axes[0]], param))
            for key, group, axes, param, _, _ in TUNED}


@dataclass(frozen=True)
class TuneResult:
    """The tuned washout, its parameters, the fit's evaluations and both judgements."""

    washout: WashoutConfig
    values: dict
    start: dict
    evaluations: int
    train: tuple[Judgement, Judgement]
    holdout: tuple[Judgement, Judgement] | None = None
    history: list = field(default_factory=list)

    def to_json(self) -> dict:
        return {"name": self.washout.name, "values": self.values, "start": self.start,
                "evaluations": self.evaluations,
                "train": {"before": self.train[0].to_json(), "after": self.train[1].to_json()},
                "holdout": None if self.holdout is None else {
                    "before": self.holdout[0].to_json(), "after": self.holdout[1].to_json()},
                "beats_base_on_holdout": None if self.holdout is None else bool(
                    self.holdout[1].cost < self.holdout[0].cost and self.holdout[1].inside)}


def tune(base_washout: WashoutConfig, chain: CueingChain, train: Sequence[FlightRecord], *,
         holdout: Sequence[FlightRecord] = (), name: str = "tuned", margin: float = 0.1,
         rate_hz: float = 100.0, max_evals: int = 300, thresholds: Thresholds = Thresholds(),
         penalty: float = 100.0, progress=None) -> TuneResult:
    """Fit :data:`TUNED` of ``base_washout`` on ``train`` (see the module docstring)."""
    if not train:
        raise ConfigError("tuning needs at least one flight")
    lo = np.log([t[4] for t in TUNED])
    hi = np.log([t[5] for t in TUNED])
    start = current(base_washout)
    x0 = np.clip(np.log([start[t[0]] for t in TUNED]), lo, hi)
    chain = dataclasses.replace(chain, washout=base_washout)
    history: list = []

    def objective(x: np.ndarray) -> float:
        vals = dict(zip((t[0] for t in TUNED), np.exp(np.clip(x, lo, hi))))
        wo = apply(base_washout, vals, name)
        total = 0.0
        for rec in train:
            run = simulate(dataclasses.replace(chain, washout=wo), rec, rate_hz)
            c, _ = cost_of(rec, run, thresholds)
            total += c + penalty * violation(run, margin)
        total /= len(train)
        history.append(total)
        if progress is not None:
            progress(min(1.0, len(history) / max_evals))
        return total

    opt = minimize(objective, x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
                   options={"maxfev": max_evals, "xatol": 1e-3, "fatol": 1e-4,
                            "initial_simplex": _simplex(x0, lo, hi)})
    values = dict(zip((t[0] for t in TUNED), np.exp(np.clip(opt.x, lo, hi)).tolist()))
    tuned = apply(base_washout, values, name)
    before = judge(base_washout, chain, train, margin=margin, rate_hz=rate_hz,
                   thresholds=thresholds)
    after = judge(tuned, chain, train, margin=margin, rate_hz=rate_hz, thresholds=thresholds)
    ho = None
    if holdout:
        ho = (judge(base_washout, chain, holdout, margin=margin, rate_hz=rate_hz,
                    thresholds=thresholds),
              judge(tuned, chain, holdout, margin=margin, rate_hz=rate_hz,
                    thresholds=thresholds))
    return TuneResult(tuned, values, start, len(history), (before, after), ho, history)


def _simplex(x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A start simplex of steps of a quarter of each log-range (inward at a bound)."""
    pts = [x0]
    for i in range(x0.size):
        x = x0.copy()
        step = 0.25 * (hi[i] - lo[i])
        x[i] = x0[i] + step if x0[i] + step <= hi[i] else x0[i] - step
        pts.append(x)
    return np.array(pts)


def omct_gains(washouts: Sequence[WashoutConfig], chain: CueingChain,
               omega_rad_s: Sequence[float]) -> dict:
    """The OMCT's direct tests 1-6 of each washout's chain in closed form: per washout, per
    test, gain (dB) and phase (deg, unwrapped) at ``omega_rad_s``."""
    from stewart_emulator.analysis.omct import TESTS

    w = np.asarray(omega_rad_s, dtype=float)
    out = {}
    for wo in washouts:
        ch = dataclasses.replace(chain, washout=wo)
        out[wo.name] = {}
        for test in TESTS[:6]:
            h = ch.predict(test, w)
            out[wo.name][test.name] = {
                "gain_db": (20 * np.log10(np.maximum(np.abs(h), 1e-12))).round(2).tolist(),
                "phase_deg": np.round(ch.phase_deg(test, w), 1).tolist()}
    return out


__all__ = ["CHANNELS", "FlightSpec", "TUNED", "TuneResult", "judge", "omct_gains",
           "record_flight", "simulate", "tune"]
