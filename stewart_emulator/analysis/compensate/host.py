"""Identification of the host motion system from a recording: the measured lines of IMU
over pose (the named sensor divided out), fitted with a gain, a delay and up to two modes,
each kept by an F test; 95 % intervals from the Jacobian."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy import optimize

from stewart_emulator.analysis.compare import (
    FLOOR, Measurement, make_run, measure, weighted_residuals)
from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.imu import PROFILES
from stewart_emulator.core.model import Model
from stewart_emulator.core.quantiles import f_sf, t_ppf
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
    params, cov : the fit's parameters and their covariance (delay, log gain, log
        frequency and log damping per mode; :meth:`gain_se_db`).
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
    params: np.ndarray | None = field(default=None, repr=False)
    cov: np.ndarray | None = field(default=None, repr=False)
    structure: "_Structure | None" = field(default=None, repr=False)

    def gain_se_db(self, freq_hz: np.ndarray) -> np.ndarray:
        """Standard error (dB) of the fitted host's gain at ``freq_hz``: the parameters'
        covariance through the gain's Jacobian (delta method; zeros without a covariance).

        A compensation cancels the fitted host, so a compensated cabin's gain carries this
        error beside its own measurement's: the recording the host was fitted on was noisy
        too (``DofResult.to_json``'s ``after_gain_se_db``).
        """
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        if self.params is None or self.cov is None or self.structure is None:
            return np.zeros(f.shape)
        p = np.asarray(self.params, dtype=float)

        def gain_db(q):
            return 20.0 * np.log10(np.abs(self.structure.response(q, f)))
        jac = np.empty((f.size, p.size))
        for k in range(p.size):
            h = 1e-6 * max(1.0, abs(p[k]))
            dp = np.zeros(p.size)
            dp[k] = h
            jac[:, k] = (gain_db(p + dp) - gain_db(p - dp)) / (2.0 * h)
        return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", jac, self.cov, jac), 0.0))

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
    return float(f_sf(fstat, dk, dof_big))


def _host_fit(meas, sens, st: _Structure, fit, n_res: int, host_lines, tests) -> HostFit:
    k = fit.x.size
    dof_res = max(n_res - k, 1)
    chi2_red = float(2.0 * fit.cost / dof_res)
    jtj = fit.jac.T @ fit.jac
    cov = np.linalg.pinv(jtj) * max(1.0, chi2_red)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    q = float(t_ppf(0.975, dof_res))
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
                   ch0.sigma / np.abs(sens[0]), tests, fit.x.copy(), cov, st)


# --- design ----------------------------------------------------------------------------------
