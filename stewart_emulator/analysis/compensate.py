"""Compensate the host motion system so that the cabin moves like a target platform.

The emulator runs model ``E``; the host motion system (e.g. the SRS) turns the emulated pose
into cabin motion through its own chain ``H``; an IMU with its own dynamics ``S`` measures it.
From one recording alone (``/stewart/platform/pose`` = what the emulator commanded, the IMU
= what the cabin did) this module

1. **identifies the host** ``H`` per DOF: the measured line values of IMU over pose (the
   reduction of :mod:`stewart_emulator.analysis.compare`) divided by the named sensor's model
   ``S`` (never part of ``H``, never compensated), fitted by weighted least squares with a
   gain, a pure delay and up to two second-order modes, each kept only when an F test says it
   is needed; 95 % intervals from the Jacobian (:func:`identify_host`);
2. **designs the emulator model** so that ``H E`` is close to the target ``T``
   (:func:`design_compensation`): ``E`` = the target's blocks, a :class:`~stewart_emulator.
   core.effects.notch.Notch` per host mode (zeros on the mode, damped poles above it, gain at
   most ``gain_limit_db``), a gain when the host's is significant, and the target's delay less
   the host's and less the notch's lag -- never below zero; what cannot be removed is the
   *residual delay*, reported with the phase error it leaves at each line;
3. **checks the envelope**: the compensated model simulated on the recorded setpoint must stay
   inside Table 1 (:data:`~stewart_emulator.core.safety.MPI_AXIS_LIMITS`), else
   :class:`CompensationError`;
4. **predicts** the cabin against the target before (measured: IMU over setpoint, sensor out)
   and after (measured host lines times the new ``E``).

:func:`fidelity` measures a cabin against a target (delay with fb known, gain and phase per
line, the error); :func:`plot_fidelity_bode` and :func:`plot_fidelity_nichols` draw runs and
the target together.  See ``docs/compensation.md``.

The error against the target is the weighted relative RMS line misfit of
:mod:`~stewart_emulator.analysis.compare` with the target in the model's place:
``r_k = (M_k - T_k) / |T_k|``, weights ``1 / (s_k^2 + FLOOR^2)``, ``s_k`` the line's relative
standard error.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy import optimize, stats

from stewart_emulator.analysis.compare import (FLOOR, Measurement, make_run, measure,
                                               weighted_residuals)
from stewart_emulator.analysis.fits import DelayFit, fit_delay_given_fb
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.blocks import Block, DelayLike
from stewart_emulator.core.dofs import DOFS, dof_index, is_rotation
from stewart_emulator.core.effects.notch import Notch
from stewart_emulator.core.imu import PROFILES
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import block_from_dict
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import AnalysisError, ConfigError

#: Largest gain of a notch (dB): the bound of the mode inverse.
GAIN_LIMIT_DB = 6.0
#: Significance level of the F test that admits a mode or a gain into the host chain.
F_TEST_ALPHA = 0.01
#: Terms damped more than this are low-passes (a Butterworth has 0.71), not modes: not inverted.
MAX_MODE_DAMPING = 0.5
#: Search ranges of a host mode's natural frequency (Hz) and damping ratio (-).
FREQ_BOUNDS_HZ = (0.2, 200.0)
DAMPING_BOUNDS = (0.005, 1.0)
#: Smallest peak-to-peak setpoint motion that counts a DOF as driven (m or rad).
MIN_EXCITATION = 1e-3


class CompensationError(AnalysisError):
    """The host cannot be compensated as asked (envelope, sensor, no usable lines)."""


# --- the sensor ----------------------------------------------------------------------------


def sensor_model(spec: str) -> Model:
    """The sensor's own chain: an IMU profile name (``mpi_imu``, ``srs_imu``, ``ideal``) or
    a model YAML file; it must be linear.  Raises :class:`ConfigError`."""
    if spec in PROFILES:
        return PROFILES[spec].model()
    if not Path(spec).exists():
        raise ConfigError(f"--sensor {spec!r} is neither an IMU profile "
                          f"({', '.join(PROFILES)}) nor a model file")
    m = Model.load(spec)
    if not m.linear:
        raise ConfigError(f"sensor model {spec} must be linear (it is divided out)")
    return m


def excited_dofs(setpoint: TimeSeries) -> list[str]:
    """DOFs whose setpoint moves by more than :data:`MIN_EXCITATION` peak to peak."""
    return [d for d in DOFS if d in setpoint.fields
            and float(np.ptp(setpoint.column(d))) > MIN_EXCITATION]


# --- identification ------------------------------------------------------------------------


@dataclass(frozen=True)
class Mode:
    """A second-order host mode ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` with 95 % intervals."""

    freq_hz: float
    damping: float
    freq_ci95: tuple[float, float]
    damping_ci95: tuple[float, float]

    @property
    def lag_s(self) -> float:
        """Low-frequency group delay ``2 zeta / wn`` (s)."""
        return 2 * self.damping / (2 * math.pi * self.freq_hz)

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        wn = 2 * np.pi * self.freq_hz
        return wn * wn / (s * s + 2 * self.damping * wn * s + wn * wn)

    def to_json(self) -> dict:
        return {"freq_hz": self.freq_hz, "freq_ci95": list(self.freq_ci95),
                "damping": self.damping, "damping_ci95": list(self.damping_ci95),
                "lag_s": self.lag_s}


@dataclass(frozen=True)
class HostFit:
    """The host chain of one DOF, from emulated pose to cabin (sensor taken out).

    Attributes
    ----------
    dof : DOF.
    delay_s, delay_ci95 : pure transport delay (s) and its 95 % interval.
    gain, gain_ci95 : static gain (-) and its interval; ``gain_significant`` when the F test
        kept it (otherwise 1).
    modes : second-order modes kept by the F test.
    chi2_red : reduced chi-square of the fit (line residuals over their uncertainty).
    error : weighted relative RMS misfit of the fit (compare.py's metric).
    freq_hz, measured, sigma : the host's measured lines (sensor divided out) and standard
        errors (position over position).
    tests : F-test p-values of the terms tried (name -> p).
    """

    dof: str
    delay_s: float
    delay_ci95: tuple[float, float]
    gain: float
    gain_ci95: tuple[float, float]
    gain_significant: bool
    modes: tuple[Mode, ...]
    chi2_red: float
    error: float
    freq_hz: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    sigma: np.ndarray = field(repr=False)
    tests: dict = field(default_factory=dict)

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        """The fitted host's complex response (position over position)."""
        f = np.asarray(freq_hz, dtype=float)
        h = self.gain * np.exp(-2j * np.pi * f * self.delay_s)
        for m in self.modes:
            h = h * m.response(f)
        return h

    @property
    def effective_delay_s(self) -> float:
        """Pure delay plus the modes' low-frequency lag (s)."""
        return self.delay_s + sum(m.lag_s for m in self.modes)

    def model(self) -> Model:
        """The host chain as a model in this DOF."""
        blocks: list[dict] = [{"effect": "delay", "tau_s": max(self.delay_s, 0.0),
                               "dofs": [self.dof]}]
        blocks += [{"effect": "resonance", "freq_hz": m.freq_hz, "damping": m.damping,
                    "dofs": [self.dof]} for m in self.modes]
        if self.gain_significant:
            blocks.append({"effect": "gain", "k": self.gain, "dofs": [self.dof]})
        return Model.from_dict({"name": f"host-{self.dof}", "blocks": blocks})

    def describe(self) -> str:
        lo, hi = self.delay_ci95
        parts = [f"delay {1e3 * self.delay_s:.1f} ms [{1e3 * lo:.1f}, {1e3 * hi:.1f}]"]
        for m in self.modes:
            parts.append(f"mode {m.freq_hz:.2f} Hz [{m.freq_ci95[0]:.2f}, {m.freq_ci95[1]:.2f}]"
                         f" damping {m.damping:.3f} [{m.damping_ci95[0]:.3f}, "
                         f"{m.damping_ci95[1]:.3f}]")
        if self.gain_significant:
            parts.append(f"gain {self.gain:.4f} [{self.gain_ci95[0]:.4f}, "
                         f"{self.gain_ci95[1]:.4f}]")
        return ", ".join(parts)

    def to_json(self) -> dict:
        return {"delay_s": self.delay_s, "delay_ci95": list(self.delay_ci95),
                "effective_delay_s": self.effective_delay_s,
                "gain": self.gain, "gain_ci95": list(self.gain_ci95),
                "gain_significant": self.gain_significant,
                "modes": [m.to_json() for m in self.modes],
                "chi2_red": self.chi2_red, "error": self.error, "n_lines": int(self.freq_hz.size),
                "f_tests_p": self.tests, "model": self.model().to_dict()}


@dataclass(frozen=True)
class _Structure:
    n_modes: int
    gain: bool

    def unpack(self, p: np.ndarray) -> tuple[float, float, list[tuple[float, float]]]:
        tau = float(p[0])
        i = 1
        g = 1.0
        if self.gain:
            g = float(np.exp(p[1]))
            i = 2
        modes = [(float(np.exp(p[i + 2 * j])), float(np.exp(p[i + 2 * j + 1])))
                 for j in range(self.n_modes)]
        return tau, g, modes

    def response(self, p: np.ndarray, f: np.ndarray) -> np.ndarray:
        tau, g, modes = self.unpack(p)
        h = g * np.exp(-2j * np.pi * f * tau)
        for fn, z in modes:
            h = h * Mode(fn, z, (fn, fn), (z, z)).response(f)
        return h


def _main_only(meas: Measurement) -> Measurement:
    main = tuple(c for c in meas.channels if c.kind == "main")
    if not main:
        raise CompensationError(f"{meas.dof}: the recording has no usable lines")
    return dataclasses.replace(meas, channels=main)


def _fit(meas: Measurement, sens: list[np.ndarray], st: _Structure, starts: list[np.ndarray]):
    """Best least-squares fit of structure ``st`` from several starts."""
    lo = [0.0] + ([-2.0] if st.gain else []) + [math.log(FREQ_BOUNDS_HZ[0]),
                                                 math.log(DAMPING_BOUNDS[0])] * st.n_modes
    hi = [1.0] + ([2.0] if st.gain else []) + [math.log(FREQ_BOUNDS_HZ[1]),
                                                math.log(DAMPING_BOUNDS[1])] * st.n_modes

    def resid(p):
        pred = [s * st.response(p, ch.freq_hz) for s, ch in zip(sens, meas.channels)]
        return weighted_residuals(meas, pred)

    best = None
    for p0 in starts:
        p0 = np.clip(p0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
        r = optimize.least_squares(resid, p0, bounds=(lo, hi), x_scale="jac")
        if best is None or r.cost < best.cost:
            best = r
    return best


def _starts(tau0: float, base: np.ndarray) -> list[np.ndarray]:
    """Starts for one more mode (no gain) after the fit ``base`` = ``[tau, modes...]``."""
    prev = list(base[1:])
    out = []
    for f in (3.0, 6.0, 10.0, 15.0, 25.0):
        for z in (0.1, 0.3):
            tau = max(tau0 - 2 * z / (2 * math.pi * f), 0.0)
            out.append(np.array([tau] + prev + [math.log(f), math.log(z)]))
    return out


def _phase_delay_start(f: np.ndarray, h: np.ndarray, w: np.ndarray) -> float:
    ph = np.unwrap(np.angle(h))
    om = 2 * np.pi * f
    return float(max(-np.sum(w * om * ph) / np.sum(w * om * om), 0.0))


def _ci(p: float, se: float, q: float, log: bool) -> tuple[float, float]:
    if log:
        return float(math.exp(p - q * se)), float(math.exp(p + q * se))
    return float(p - q * se), float(p + q * se)


def identify_host(pose: TimeSeries, imu: TimeSeries, dof: str, sensor: Model,
                  max_modes: int = 2, period_s: float | None = None) -> HostFit:
    """The host chain of ``dof`` from the emulated pose to the IMU, ``sensor`` taken out.

    Parameters
    ----------
    pose : ``/stewart/platform/pose`` (what the emulator commanded).
    imu : ``/stewart/imu/data`` (or any output series :func:`make_run` reads).
    dof : the driven DOF.
    sensor : the IMU's own chain (divided out; see :func:`sensor_model`).
    max_modes : most modes tried (0-2).

    Raises
    ------
    CompensationError, AnalysisError : no excitation or lines in ``dof``.
    """
    meas = _main_only(measure([make_run(pose, imu, dof, label="host", period_s=period_s)],
                              dof))
    sens = [sensor.frequency_response(ch.freq_hz, dof) for ch in meas.channels]
    ch0 = meas.channels[0]
    host_lines = ch0.measured / sens[0]
    w = 1.0 / ((ch0.sigma / ch0.ref) ** 2 + FLOOR ** 2)
    tau0 = _phase_delay_start(ch0.freq_hz, host_lines, w)
    n_res = 2 * sum(c.freq_hz.size for c in meas.channels)

    def chi2(r) -> float:
        return float(2.0 * r.cost)

    st = _Structure(0, False)
    fit = _fit(meas, sens, st, [np.array([tau0])])
    tests: dict = {}
    for _ in range(max_modes):  # forward selection of modes
        st2 = _Structure(st.n_modes + 1, False)
        fit2 = _fit(meas, sens, st2, _starts(tau0, fit.x))
        p = _f_test(chi2(fit), chi2(fit2), 2, n_res - fit2.x.size)
        tests[f"mode_{st2.n_modes}"] = p
        if p >= F_TEST_ALPHA or not _resolved(_host_fit(meas, sens, st2, fit2, n_res,
                                                        host_lines, {}).modes):
            break
        st, fit = st2, fit2
    stg = _Structure(st.n_modes, True)
    fitg = _fit(meas, sens, stg, [np.concatenate([fit.x[:1], [0.0], fit.x[1:]])])
    p = _f_test(chi2(fit), chi2(fitg), 1, n_res - fitg.x.size)
    tests["gain"] = p
    if p < F_TEST_ALPHA and not _contains_one(_host_fit(meas, sens, stg, fitg, n_res,
                                                         host_lines, {}).gain_ci95):
        st, fit = stg, fitg
    return _host_fit(meas, sens, st, fit, n_res, host_lines, tests)


def _contains_one(ci: tuple[float, float]) -> bool:
    return ci[0] <= 1.0 <= ci[1]


def _resolved(modes: Sequence[Mode]) -> bool:
    """Modes are told apart when their frequency intervals are finite and disjoint."""
    ms = sorted(modes, key=lambda m: m.freq_hz)
    if any(not (m.freq_ci95[1] < 2.0 * m.freq_ci95[0]) for m in ms):
        return False
    return all(a.freq_ci95[1] < b.freq_ci95[0] for a, b in zip(ms, ms[1:]))


def _f_test(chi2_small: float, chi2_big: float, dk: int, dof_big: int) -> float:
    """p-value of the F test that the bigger model's ``dk`` extra parameters are needed."""
    if dof_big <= 0:
        return 1.0
    if chi2_big <= 0:
        return 0.0 if chi2_small > 0 else 1.0
    fstat = max((chi2_small - chi2_big) / dk, 0.0) / (chi2_big / dof_big)
    return float(stats.f.sf(fstat, dk, dof_big))


def _host_fit(meas, sens, st: _Structure, fit, n_res: int, host_lines, tests) -> HostFit:
    k = fit.x.size
    dof_res = max(n_res - k, 1)
    chi2_red = float(2.0 * fit.cost / dof_res)
    jtj = fit.jac.T @ fit.jac
    cov = np.linalg.pinv(jtj) * max(1.0, chi2_red)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    q = float(stats.t.ppf(0.975, dof_res))
    tau, g, modes = st.unpack(fit.x)
    i = 1 + int(st.gain)
    mode_objs = []
    for j, (fn, z) in enumerate(modes):
        # Intervals clipped to the search bounds (a damping the band cannot see is undetermined:
        # its interval is then the whole range).
        f_ci = _ci(fit.x[i + 2 * j], se[i + 2 * j], q, True)
        z_ci = _ci(fit.x[i + 2 * j + 1], se[i + 2 * j + 1], q, True)
        mode_objs.append(Mode(fn, z, (max(f_ci[0], FREQ_BOUNDS_HZ[0]),
                                      min(f_ci[1], FREQ_BOUNDS_HZ[1])),
                              (max(z_ci[0], DAMPING_BOUNDS[0]), min(z_ci[1], DAMPING_BOUNDS[1]))))
    mode_objs.sort(key=lambda m: m.freq_hz)
    g_ci = _ci(fit.x[1], se[1], q, True) if st.gain else (1.0, 1.0)
    ch0 = meas.channels[0]
    pred = [s * st.response(fit.x, ch.freq_hz) for s, ch in zip(sens, meas.channels)]
    r = (ch0.measured - pred[0]) / ch0.ref
    w = 1.0 / ((ch0.sigma / ch0.ref) ** 2 + FLOOR ** 2)
    err = float(np.sqrt(np.sum(w * np.abs(r) ** 2) / np.sum(w)))
    return HostFit(meas.dof, tau, _ci(fit.x[0], se[0], q, False), g, g_ci, st.gain,
                   tuple(mode_objs), chi2_red, err, ch0.freq_hz.copy(), host_lines,
                   ch0.sigma / np.abs(sens[0]), tests)


# --- design ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Compensation:
    """The emulator's chain for one DOF so that host times emulator approaches the target.

    Attributes
    ----------
    dof : DOF.
    target_delay_s : the target's total delay (s).
    host_delay_s : the host's pure delay (s).
    host_mode_lag_s : the host modes' low-frequency lag (s).
    compensator_lag_s : the notches' net low-frequency lag (s; their poles' lag less the
        cancelled modes' lag).
    emulator_delay_s : delay the emulator runs (s), ``>= 0``.
    residual_delay_s : delay of host x emulator over the target that remains (s; > 0 when
        the host is slower than the budget allows).
    notches : the mode inverses.
    gain_k : compensating gain (None: none needed).
    skipped : host terms not inverted, with the reason.
    """

    dof: str
    target_delay_s: float
    host_delay_s: float
    host_mode_lag_s: float
    compensator_lag_s: float
    emulator_delay_s: float
    residual_delay_s: float
    notches: tuple[Notch, ...]
    gain_k: float | None
    skipped: tuple[str, ...] = ()

    def blocks(self) -> list[Block]:
        """The blocks this DOF adds to the target's non-delay chain (notches after it)."""
        out: list[Block] = list(self.notches)
        if self.gain_k is not None:
            out.append(block_from_dict({"effect": "gain", "k": self.gain_k,
                                        "dofs": [self.dof]}))
        if self.emulator_delay_s > 0:
            out.append(block_from_dict({"effect": "delay", "tau_s": self.emulator_delay_s,
                                        "dofs": [self.dof]}))
        return out

    def response(self, target: Model, freq_hz: np.ndarray) -> np.ndarray:
        """The emulator chain's response in this DOF (target blocks + compensation)."""
        f = np.asarray(freq_hz, dtype=float)
        h = np.exp(-2j * np.pi * f * self.emulator_delay_s) * (self.gain_k or 1.0)
        for b in target.blocks_for(self.dof):
            if not isinstance(b, DelayLike):
                h = h * b.frequency_response(f, dof=self.dof)
        for n in self.notches:
            h = h * n.frequency_response(f)
        return h

    def budget_json(self) -> dict:
        return {"target_delay_s": self.target_delay_s, "host_delay_s": self.host_delay_s,
                "host_mode_lag_s": self.host_mode_lag_s,
                "compensator_lag_s": self.compensator_lag_s,
                "emulator_delay_s": self.emulator_delay_s,
                "residual_delay_s": self.residual_delay_s,
                "available_s": self.target_delay_s - self.host_delay_s,
                "partly_compensated": self.residual_delay_s > 5e-4}

    def compensated_json(self) -> list[dict]:
        out = []
        for n in self.notches:
            out.append({"effect": "notch", "params": n.params,
                        "inverts": f"host mode {n.freq_hz:.3g} Hz, damping {n.damping:.3g}"
                                   + (" (at least 0.05)" if n.damping <= MIN_NOTCH_DAMPING
                                      else ""),
                        "peak_gain_db": 20 * math.log10(n.peak_gain()), "lag_s": n.lag_s})
        if self.gain_k is not None:
            out.append({"effect": "gain", "params": {"k": self.gain_k},
                        "inverts": "host gain"})
        out.append({"effect": "delay", "params": {"tau_s": self.emulator_delay_s},
                    "inverts": "target delay less host delay and compensator lag"})
        return out


def _design_cost(host: HostFit, t_resp: np.ndarray, t0: np.ndarray, f: np.ndarray,
                 modes: Sequence[Mode], p: np.ndarray) -> np.ndarray:
    tau_e = p[0]
    h = host.response(f) * t0 * np.exp(-2j * np.pi * f * tau_e) / host.gain
    for j, m in enumerate(modes):
        h = h * _notch(m, p[1 + 2 * j], p[2 + 2 * j]).frequency_response(f)
    r = (h - t_resp) / np.abs(t_resp)
    return np.concatenate([r.real, r.imag])


#: Least damping given to a notch's zeros (-): a mode far above the band leaves its damping
#: undetermined (the lines see only its low-frequency side); a sharper notch at an uncertain
#: frequency would dig a hole beside the host's peak instead of cancelling it.
MIN_NOTCH_DAMPING = 0.05


def _notch(m: Mode, ratio: float, pole_damping: float) -> Notch:
    return Notch(dofs=None, freq_hz=m.freq_hz, damping=max(m.damping, MIN_NOTCH_DAMPING),
                 pole_freq_hz=m.freq_hz * ratio, pole_damping=pole_damping)


def design_compensation(host: HostFit, target: Model, freq_hz: np.ndarray,
                        gain_limit_db: float = GAIN_LIMIT_DB) -> Compensation:
    """The emulator's compensation for one DOF (module docstring, step 2).

    The notches' pole frequency ratio (at most ``10^(gain_limit_db / 40)``, so the gain stays
    within the limit), their pole damping (0.5-1.2) and the emulator delay (>= 0) minimise the
    relative complex error of ``H E`` against ``T`` on a dense grid over the band of the lines
    ``freq_hz``.  Every host mode (damping <= :data:`MAX_MODE_DAMPING`) is inverted, also when
    the budget is exhausted: a delay cannot be undone, the gain can (the lag is then residual).
    """
    if not (gain_limit_db > 0 and math.isfinite(gain_limit_db)):
        raise ConfigError(f"gain limit must be a positive number of dB, got {gain_limit_db}")
    dof = host.dof
    i = dof_index(dof)
    f = np.geomspace(float(np.min(freq_hz)), float(np.max(freq_hz)), 60)
    tau_t = float(target.delay_s()[i])
    t_resp = target.frequency_response(f, dof)
    t0 = t_resp * np.exp(2j * np.pi * f * tau_t)
    modes = [m for m in host.modes if m.damping <= MAX_MODE_DAMPING]
    skipped = tuple(f"host term {m.freq_hz:.3g} Hz damping {m.damping:.3g}: a low-pass, not a "
                    "mode (not inverted; if it is the sensor's, name the sensor)"
                    for m in host.modes if m.damping > MAX_MODE_DAMPING)
    r_max = 10 ** (gain_limit_db / 40.0)
    lag0 = sum(2 * 0.7 / (2 * math.pi * m.freq_hz * r_max) - m.lag_s for m in modes)
    p0 = [max(tau_t - host.effective_delay_s - lag0, 0.0)]
    lo, hi = [0.0], [max(tau_t, 1e-6)]
    for _ in modes:
        p0 += [r_max, 0.7]
        lo += [1.0, 0.5]
        hi += [r_max, 1.2]
    p0 = np.clip(p0, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
    r = optimize.least_squares(lambda p: _design_cost(host, t_resp, t0, f, modes, p), p0,
                               bounds=(lo, hi))
    use = modes
    notches = [_notch(m, r.x[1 + 2 * j], r.x[2 + 2 * j]).with_dofs([dof])
               for j, m in enumerate(use)]
    notches = [_limit_gain(n, gain_limit_db) for n in notches]
    gain_k = 1.0 / host.gain if host.gain_significant else None
    comp = Compensation(dof, tau_t, host.delay_s, sum(m.lag_s for m in host.modes),
                        sum(n.lag_s for n in notches), _tidy_delay(r.x[0]), 0.0, tuple(notches),
                        gain_k, skipped)
    return dataclasses.replace(comp, residual_delay_s=_residual_delay(
        host.response(f) * comp.response(target, f) / t_resp, f))


def _tidy_delay(tau_s: float) -> float:
    """The optimiser's delay with its bound's round-off removed (s; 0 below 1 us)."""
    return 0.0 if tau_s < 1e-6 else float(tau_s)


def _limit_gain(n: Notch, gain_limit_db: float) -> Notch:
    """Move the poles down until the peak gain is within the limit."""
    for _ in range(50):
        if 20 * math.log10(n.peak_gain()) <= gain_limit_db + 1e-6:
            return n
        n = n.with_params(pole_freq_hz=max(n.freq_hz, 0.98 * n.pole_freq_hz))
    return n


def _residual_delay(ratio: np.ndarray, f: np.ndarray) -> float:
    """Delay (s) of ``ratio`` = achieved over target: least-squares phase slope."""
    ph = np.unwrap(np.angle(ratio))
    om = 2 * np.pi * f
    return float(-np.sum(om * ph) / np.sum(om * om))


def compensated_model(target: Model, comps: Sequence[Compensation], name: str | None = None
                      ) -> Model:
    """The emulator model: the target's chain, its delays replaced in the compensated DOFs by
    the emulator delays, and each DOF's notches and gain appended."""
    done = {c.dof for c in comps}
    blocks: list[Block] = []
    for b in target.blocks:
        if isinstance(b, DelayLike):
            keep = [d for d in b.dofs if d not in done]
            if keep:
                blocks.append(b.with_dofs(keep))
        else:
            blocks.append(b)
    extra = [blk for c in comps for blk in c.blocks()]
    blocks += [b for b in extra if not isinstance(b, DelayLike)]
    blocks += _merge_delays([b for b in extra if isinstance(b, DelayLike)])
    return Model(name or f"{target.name}-compensated", tuple(blocks))


def _merge_delays(delays: list[Block]) -> list[Block]:
    """One delay block per distinct value (DOFs joined)."""
    by: dict[float, list[str]] = {}
    for b in delays:
        by.setdefault(round(b.delay_s, 9), []).extend(b.dofs)
    return [block_from_dict({"effect": "delay", "tau_s": tau,
                             **({} if tuple(d) == DOFS else {"dofs": d})})
            for tau, d in by.items()]


# --- envelope --------------------------------------------------------------------------------


@dataclass(frozen=True)
class EnvelopeCheck:
    """Peak position, velocity and acceleration of the compensated command per DOF against
    Table 1; ``ok`` when all are inside."""

    ok: bool
    peaks: dict
    limits: dict
    worst: str

    def to_json(self) -> dict:
        return {"ok": self.ok, "peaks": self.peaks, "limits": self.limits, "worst": self.worst}


def check_envelope(model: Model, setpoint: TimeSeries, rate_hz: float = 500.0
                   ) -> EnvelopeCheck:
    """Simulate ``model`` on the recorded ``setpoint`` and compare with Table 1
    (:data:`~stewart_emulator.core.safety.MPI_AXIS_LIMITS`)."""
    from stewart_emulator.core.safety import MPI_AXIS_LIMITS as lim

    t_in = np.asarray(setpoint.t_s, dtype=float) - float(setpoint.t_s[0])
    t = np.arange(0.0, t_in[-1], 1.0 / rate_hz)
    u = np.stack([np.interp(t, t_in, setpoint.column(d)) for d in DOFS], axis=1)
    pos, vel, acc = model.simulate(t, u)
    peaks, limits, worst, ok = {}, {}, "", True
    margin = -np.inf
    for j, d in enumerate(DOFS):
        unit = "rad" if is_rotation(d) else "m"
        pk = {"pos_lo": float(pos[:, j].min()), "pos_hi": float(pos[:, j].max()),
              "vel": float(np.abs(vel[:, j]).max()), "acc": float(np.abs(acc[:, j]).max())}
        lm = {"pos_lo": lim.pos_lo[j], "pos_hi": lim.pos_hi[j], "vel": lim.vel_max[j],
              "acc": lim.acc_max[j]}
        peaks[d], limits[d] = pk, lm
        for key, name, u_ in (("pos_hi", "position", unit), ("vel", "velocity", unit + "/s"),
                              ("acc", "acceleration", unit + "/s^2")):
            frac = pk[key] / lm[key]
            if key == "pos_hi":
                frac = max(frac, pk["pos_lo"] / lm["pos_lo"])
            if frac > margin:
                margin = frac
                worst = f"{d} {name} {100 * frac:.0f} % of the Table 1 limit"
            if frac > 1.0:
                ok = False
    return EnvelopeCheck(ok, peaks, limits, worst)


# --- the whole step --------------------------------------------------------------------------


@dataclass(frozen=True)
class LineFidelity:
    """Cabin over target at one line: gain (dB) and phase (deg) differences."""

    freq_hz: float
    gain_db: float
    phase_deg: float


@dataclass(frozen=True)
class DofResult:
    """``compensate`` for one DOF: the host, the design, before/after against the target."""

    host: HostFit
    comp: Compensation
    before: tuple[LineFidelity, ...]
    after: tuple[LineFidelity, ...]
    error_before: float
    error_after: float
    before_df: DescribingFunction | None = field(default=None, repr=False)
    after_df: DescribingFunction | None = field(default=None, repr=False)

    def to_json(self) -> dict:
        lines = [{"freq_hz": b.freq_hz, "before_gain_db": b.gain_db,
                  "before_phase_deg": b.phase_deg, "after_gain_db": a.gain_db,
                  "after_phase_deg": a.phase_deg,
                  "residual_delay_phase_deg": -360.0 * b.freq_hz * self.comp.residual_delay_s}
                 for b, a in zip(self.before, self.after)]
        return {"host": self.host.to_json(), "budget": self.comp.budget_json(),
                "compensated": self.comp.compensated_json(),
                "not_compensated": list(self.comp.skipped),
                "lines_vs_target": lines,
                "error_vs_target": {"before": self.error_before,
                                    "after_predicted": self.error_after,
                                    "ratio": self.error_before / max(self.error_after, 1e-12)}}


@dataclass(frozen=True)
class CompensateResult:
    """Everything ``compensate`` found and wrote (the ``--json`` document)."""

    target: Model
    sensor_name: str
    sensor: Model
    dofs: dict
    model: Model
    envelope: EnvelopeCheck

    def to_json(self) -> dict:
        return {
            "target": self.target.to_dict(),
            "sensor": {"name": self.sensor_name, "model": self.sensor.to_dict(),
                       "taken_out": [repr(b) for b in self.sensor.blocks],
                       "compensated": False},
            "dofs": {d: r.to_json() for d, r in self.dofs.items()},
            "envelope": self.envelope.to_json(),
            "model": self.model.to_dict(),
            "metric": "weighted relative RMS line misfit against the target (docs/"
                      "compensation.md)"}

    def summary(self) -> str:
        out = [f"sensor {self.sensor_name} ({self.sensor.describe()}): taken out, not "
               "compensated"]
        for d, r in self.dofs.items():
            c = r.comp
            out.append(f"{d}: host {r.host.describe()}")
            out.append(f"  budget: target {1e3 * c.target_delay_s:.1f} ms = host "
                       f"{1e3 * c.host_delay_s:.1f} + compensator "
                       f"{1e3 * (c.host_mode_lag_s + c.compensator_lag_s):.1f} + emulator "
                       f"{1e3 * c.emulator_delay_s:.1f} ms; residual "
                       f"{1e3 * c.residual_delay_s:.1f} ms")
            for n in c.notches:
                out.append(f"  notch {n.freq_hz:.2f} Hz/{n.damping:.3f} -> poles "
                           f"{n.pole_freq_hz:.2f} Hz/{n.pole_damping:.3f}, peak gain "
                           f"{20 * math.log10(n.peak_gain()):+.1f} dB")
            for s in c.skipped:
                out.append(f"  not compensated: {s}")
            gmax_b = max(abs(x.gain_db) for x in r.before)
            gmax_a = max(abs(x.gain_db) for x in r.after)
            out.append(f"  vs target: error {r.error_before:.3g} -> {r.error_after:.3g} "
                       f"(predicted); largest gain error {gmax_b:.2f} -> {gmax_a:.2f} dB")
        out.append(f"envelope: {'inside' if self.envelope.ok else 'OUTSIDE'} Table 1 "
                   f"(worst: {self.envelope.worst})")
        out.append(f"model {self.model.describe()}")
        return "\n".join(out)


def _line_fidelity(f: np.ndarray, h: np.ndarray, t: np.ndarray) -> tuple[LineFidelity, ...]:
    ratio = h / t
    ph = np.degrees(np.angle(ratio))
    return tuple(LineFidelity(float(fk), float(20 * np.log10(abs(rk))), float(pk))
                 for fk, rk, pk in zip(f, ratio, ph))


def target_error(h: np.ndarray, sigma: np.ndarray, t: np.ndarray) -> float:
    """Weighted relative RMS misfit of line values ``h`` (standard errors ``sigma``) against
    the target's ``t`` (module docstring)."""
    r = (h - t) / np.abs(t)
    s = sigma / np.maximum(np.abs(h), 1e-300)
    w = 1.0 / (s * s + FLOOR * FLOOR)
    return float(np.sqrt(np.sum(w * np.abs(r) ** 2) / np.sum(w)))


def compensate(setpoint: TimeSeries, pose: TimeSeries, imu: TimeSeries, target: Model,
               sensor: Model, sensor_name: str = "sensor", dofs: Sequence[str] | None = None,
               gain_limit_db: float = GAIN_LIMIT_DB, period_s: float | None = None
               ) -> CompensateResult:
    """Identify the host, design the emulator model, check the envelope, predict.

    Parameters
    ----------
    setpoint, pose, imu : the recorded setpoint, emulated pose and IMU series.
    target : the platform the cabin should move like.
    sensor : the IMU's own model (taken out, never compensated).
    dofs : the DOFs to compensate (default: every DOF the setpoint drives).

    Raises
    ------
    CompensationError : the compensated command leaves Table 1, or a DOF has no lines.
    """
    if not target.linear:
        raise ConfigError("the target must be linear (a chain the emulator can invert into)")
    if not (gain_limit_db > 0 and math.isfinite(gain_limit_db)):
        raise ConfigError(f"gain limit must be a positive number of dB, got {gain_limit_db}")
    dofs = list(dofs) if dofs else excited_dofs(setpoint)
    if not dofs:
        raise CompensationError("the setpoint drives no DOF")
    results: dict[str, DofResult] = {}
    for d in dofs:
        host = identify_host(pose, imu, d, sensor, period_s=period_s)
        comp = design_compensation(host, target, host.freq_hz, gain_limit_db)
        results[d] = _predict(setpoint, imu, d, host, comp, target, sensor, period_s)
    model = compensated_model(target, [r.comp for r in results.values()])
    env = check_envelope(model, setpoint)
    if not env.ok:
        raise CompensationError(f"the compensated command leaves the platform envelope for "
                                f"this test signal ({env.worst}); lower the signal's amplitude "
                                "or the gain limit")
    return CompensateResult(target, sensor_name, sensor, results, model, env)


def _predict(setpoint, imu, dof, host: HostFit, comp: Compensation, target: Model,
             sensor: Model, period_s) -> DofResult:
    cabin = cabin_df(setpoint, imu, dof, sensor, period_s)
    # The same lines, each found from its own stream's period (k / T differs in the 6th digit)
    keep = np.array([np.min(np.abs(cabin.freq_hz - fk)) < 1e-3 * fk for fk in host.freq_hz])
    if not np.any(keep):
        raise CompensationError(f"{dof}: the setpoint and the pose share no excited line")
    f = host.freq_hz[keep]
    t = target.frequency_response(f, dof)
    idx = [int(np.argmin(np.abs(cabin.freq_hz - fk))) for fk in f]
    before_h = cabin.response[idx]
    e_new = comp.response(target, f)
    after_h = host.measured[keep] * e_new
    sig_a = host.sigma[keep] * np.abs(e_new)
    err_b = target_error(before_h, _df_sigma(cabin)[idx], t)
    err_a = target_error(after_h, sig_a, t)
    after_df = describing_function_scaled(cabin, None, replace_response=(f, after_h, sig_a))
    return DofResult(host, comp, _line_fidelity(f, before_h, t), _line_fidelity(f, after_h, t),
                     err_b, err_a, cabin, after_df)


def _df_sigma(df: DescribingFunction) -> np.ndarray:
    """Standard error of each line's complex response (gain units)."""
    if df.gain_se is not None and df.phase_se_deg is not None:
        return np.hypot(df.gain_se, np.radians(df.phase_se_deg) * df.gain)
    return (df.gain_ci95[:, 1] - df.gain_ci95[:, 0]) / (2 * 1.96)


# --- measured fidelity -----------------------------------------------------------------------


def describing_function_scaled(df: DescribingFunction, factor: np.ndarray | None,
                               replace_response=None) -> DescribingFunction:
    """``df`` times ``factor`` per line (intervals scaled and shifted with it), or with its
    lines replaced by ``(freq_hz, response, sigma)`` (intervals from ``sigma``)."""
    if replace_response is not None:
        f, h, sig = replace_response
        g = np.abs(h)
        ph = np.degrees(np.unwrap(np.angle(h)))
        dph = np.degrees(np.arctan2(np.minimum(1.96 * sig, g), g))
        return dataclasses.replace(
            df, freq_hz=np.asarray(f), response=h, per_period=h[None, :],
            gain_ci95=np.stack([np.maximum(g - 1.96 * sig, 0), g + 1.96 * sig], axis=1),
            phase_ci95_deg=np.stack([ph - dph, ph + dph], axis=1),
            coherence=np.ones(g.shape), input_amplitude=np.ones(g.shape),
            gain_se=sig, phase_se_deg=np.degrees(sig / np.maximum(g, 1e-300)),
            response_se_floor=None)
    a = np.abs(factor)
    dphi = np.degrees(np.unwrap(np.angle(factor)))
    return dataclasses.replace(
        df, response=df.response * factor, per_period=df.per_period * factor[None, :],
        gain_ci95=df.gain_ci95 * a[:, None], phase_ci95_deg=df.phase_ci95_deg + dphi[:, None],
        gain_se=None if df.gain_se is None else df.gain_se * a,
        response_se_floor=None if df.response_se_floor is None else df.response_se_floor * a)


def cabin_df(setpoint: TimeSeries, imu: TimeSeries, dof: str, sensor: Model,
             period_s: float | None = None) -> DescribingFunction:
    """The cabin's describing function over the setpoint, the sensor's model divided out."""
    meas = measure([make_run(setpoint, imu, dof, label="cabin", period_s=period_s)], dof)
    df = meas.dfs[0]
    return describing_function_scaled(df, 1.0 / sensor.frequency_response(df.freq_hz, dof))


@dataclass(frozen=True)
class Fidelity:
    """A measured cabin against the target in one DOF.

    Attributes
    ----------
    label : name of the run.
    df : cabin over setpoint, sensor out.
    delay : the paper's delay fit with the target's fb held (Table 5 procedure).
    lines : gain (dB) and phase (deg) of cabin over target per line.
    gain_ci_db : half-width of each line's 95 % gain interval (dB).
    error : error against the target (module docstring).
    """

    label: str
    df: DescribingFunction
    delay: DelayFit
    lines: tuple[LineFidelity, ...]
    gain_ci_db: np.ndarray
    error: float

    def max_gain_error_db(self, max_freq_hz: float = math.inf,
                          max_ci_db: float = math.inf) -> float:
        """Largest ``|gain over target|`` (dB) over the lines up to ``max_freq_hz`` whose 95 %
        gain interval half-width is at most ``max_ci_db`` (0 when none qualifies)."""
        return max([abs(x.gain_db) for x, c in zip(self.lines, self.gain_ci_db)
                    if x.freq_hz <= max_freq_hz + 1e-9 and c <= max_ci_db] or [0.0])

    def unresolved_hz(self, max_ci_db: float) -> list[float]:
        """Lines whose 95 % gain interval is wider than ``+-max_ci_db`` (too noisy to judge)."""
        return [x.freq_hz for x, c in zip(self.lines, self.gain_ci_db) if c > max_ci_db]

    def to_json(self) -> dict:
        return {"label": self.label, "delay_given_fb": {
            "fb_hz": self.delay.fb_hz, "tau_s": self.delay.tau_s,
            "ci95": list(self.delay.ci95)}, "error_vs_target": self.error,
            "max_gain_error_db": self.max_gain_error_db(),
            "lines": [{"freq_hz": x.freq_hz, "gain_db_vs_target": x.gain_db,
                       "phase_deg_vs_target": x.phase_deg, "gain_ci95_halfwidth_db": float(c)}
                      for x, c in zip(self.lines, self.gain_ci_db)]}


def target_fb_hz(target: Model, dof: str) -> float:
    """The target's platform-filter break frequency in ``dof`` (inf: none)."""
    i = target.find("platform_filter", dof)
    return math.inf if i is None else float(target.blocks[i].fb_hz)


def fidelity(setpoint: TimeSeries, imu: TimeSeries, dof: str, target: Model, sensor: Model,
             label: str = "cabin", period_s: float | None = None) -> Fidelity:
    """How far the cabin (IMU over setpoint, sensor out) is from ``target`` in ``dof``."""
    df = cabin_df(setpoint, imu, dof, sensor, period_s)
    t = target.frequency_response(df.freq_hz, dof)
    delay = fit_delay_given_fb(df, target_fb_hz(target, dof))
    g = np.maximum(df.gain, 1e-300)
    ci_db = 20 * np.log10(np.maximum(df.gain_ci95[:, 1], 1e-300) / g)
    return Fidelity(label, df, delay, _line_fidelity(df.freq_hz, df.response, t), ci_db,
                    target_error(df.response, _df_sigma(df), t))


# --- pictures --------------------------------------------------------------------------------


def plot_fidelity_bode(dfs: Sequence[DescribingFunction], labels: Sequence[str],
                       target: Model, title: str = ""):
    """One Bode plot of several cabins (sensor out) and the target."""
    from stewart_emulator.analysis.report import Overlay, dense_freq, plot_bode

    f = dense_freq(np.concatenate([d.freq_hz for d in dfs]))
    ov = [Overlay(f"target {target.name}", f, target.frequency_response(f, dfs[0].dof))]
    return plot_bode(dfs, ov, title=title or f"{dfs[0].dof}: cabin against the target",
                     labels=list(labels))


def plot_fidelity_nichols(dfs: Sequence[DescribingFunction], labels: Sequence[str],
                          target: Model, title: str = ""):
    """One Nichols plot (motion-fidelity criterion regions) of several cabins and the target."""
    from stewart_emulator.analysis.criterion import load_criterion
    from stewart_emulator.analysis.describing import describing_function_from_response
    from stewart_emulator.analysis.report import plot_nichols

    crit = load_criterion(None)
    f = dfs[0].freq_hz
    tdf = describing_function_from_response(dfs[0].dof, f, target.frequency_response(
        f, dfs[0].dof))
    res = [crit.check(d) for d in dfs] + [crit.check(tdf)]
    ax = plot_nichols(res, title=title or f"{dfs[0].dof}: cabin against the target",
                      labels=list(labels) + [f"target {target.name}"])
    return ax.figure


def write_fidelity_report(out_dir: str | Path, dof: str, dfs: Sequence[DescribingFunction],
                          labels: Sequence[str], target: Model, tables: Sequence[str] = (),
                          notes: Sequence[str] = ()) -> Path:
    """``index.html`` with one Bode and one Nichols plot of the runs and the target."""
    from stewart_emulator.analysis.report import write_html

    figs = {f"bode_{dof}": plot_fidelity_bode(dfs, labels, target),
            f"nichols_{dof}": plot_fidelity_nichols(dfs, labels, target)}
    return write_html(out_dir, f"{dof}: cabin against target {target.name}", figs, tables,
                      notes)
