"""The objective motion cueing test (OMCT, ICAO 9625 4th ed.) of the whole cueing chain.

The chain: vehicle motion at the pilot reference point -> washout (``core/cueing.py``) ->
emulated platform (the model) -> host motion system -> the cabin IMU's sensor.  Its response
is known in closed form (:class:`CueingChain`), per DOF and across axes; the OMCT measures it
with one sinusoid at a time at the 12 frequencies :data:`OMCT_OMEGA_RAD_S` (0.1 to
15.85 rad/s, log-spaced), each faded in, held until steady, measured over whole periods and
faded out, in ten tests (:data:`TESTS`): the six direct ones (roll, pitch, yaw rate; surge,
sway, heave specific force) and four cross ones (pitch -> surge specific force, roll -> sway
specific force, and the tilt-coordination paths surge -> pitch, sway -> roll).

Conventions (REP-103).  Inputs and outputs are what a vehicle simulator and an IMU report:
specific force ``f`` (gravity included; only its oscillation counts) and body rate.  A
rotation test drives the vehicle's attitude about the pilot reference point, so the vehicle
itself feels gravity tilt (``f_x = -g sin(pitch)``, ``f_y = g sin(roll)``); the cross tests
7 and 8 compare the cabin's specific force with that.  Tests 9 and 10 compare the cabin's
attitude (its rate over ``j omega``) with the tilt that would sustain the vehicle's specific
force (``-f_x / g`` in pitch, ``f_y / g`` in roll): gain 1, phase 0 is a perfect cue in every
test.

Tests sharing no channel run at once (:data:`GROUPS`): the rotation group (pitch, roll, yaw
drives: tests 1, 2, 3, 7, 8) and the translation group (surge, sway, heave: 4, 5, 6, 9, 10) --
the chain is linear and decoupled between them, and products of simultaneous drives fall on
2 omega and 0.  Heave does not run beside the rotations: the Euler kinematics of three
simultaneous rotations give the cabin a small pitch offset, which turns the heave channel's
tiny low-frequency response into a false reading.  ``omct --one-at-a-time`` drives each test
alone instead (``analysis/omct_plan.py``: one recording per test, the user's amplitudes where
given).  Where this departs from ICAO 9625: :data:`ICAO_DEPARTURES` (grouped), what remains of
them for the drive used: :meth:`OmctResult.departures`.

Words: a line is *checked* when its predicted gain is at least -20 dB (:data:`CHECK_GAIN`); a
checked line *agrees* or not by one criterion (:meth:`OmctResult.criterion`); the OMCT passes
when every checked line agrees and, with boundaries (:func:`load_boundaries`), every line they
cover lies inside them (:attr:`OmctResult.ok`).  Phases are unwrapped (:class:`OmctLine`).

Compute and plot are separate: :func:`reduce_run` -> :class:`OmctResult`; ``.plot_test()``,
``.plot_nichols()`` and :func:`write_report` draw.
"""

from __future__ import annotations

import dataclasses
import math
import re
from statistics import NormalDist
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from stewart_emulator.core.cueing import WashoutConfig
from stewart_emulator.core.dofs import DOFS, dof_index
from stewart_emulator.core.frames import GRAVITY_M_S2
from stewart_emulator.core.imu import SensorProfile
from stewart_emulator.core.model import Model
from stewart_emulator.core.safety import MPI_AXIS_LIMITS
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.core.signals import VehicleMotion, VehicleSine
from stewart_emulator.errors import AnalysisError, ConfigError

#: The OMCT frequencies: 0.1 * 10^(0.2 k) rad/s, k = 0 .. 11 (0.1 .. 15.85 rad/s).
OMCT_OMEGA_RAD_S = tuple(float(0.1 * 10 ** (0.2 * k)) for k in range(12))
#: IMU channels in the order of the DOF slots: f_x, f_y, f_z (m/s^2), p, q, r (rad/s).
CHANNELS = ("f_x", "f_y", "f_z", "p", "q", "r")
#: A line is *checked* (by the acceptance) when its predicted gain is at least this (-20 dB);
#: below it the cue is too small for its phase to be defined to 3 deg by any sensor.
CHECK_GAIN = 0.1
PASS_GAIN = CHECK_GAIN  # its old name
#: Tolerances of the acceptance check (beyond the line's own 95 % interval).
TOL_DB, TOL_DEG = 0.5, 3.0
#: sqrt of the 95 % point of chi^2 with 2 degrees of freedom (a complex value's error disc).
DISC95 = math.sqrt(-2.0 * math.log(0.05))
Z95 = 1.959963984540054
#: The acceptance's family-wise level: a right chain fails the whole OMCT (any checked line
#: disagreeing) at most this often; each of its N checked lines is judged at FAMILY_ALPHA / N
#: (Bonferroni), as one line in 20 of a right chain falls outside its own 95 % intervals.
FAMILY_ALPHA = 0.05
#: Where this OMCT departs from ICAO 9625's (docs/cueing.md; the report's header).
ICAO_DEPARTURES = (
    "Amplitudes are chosen per chain (the largest it allows: the platform within 15 % of "
    "Table 1, the tilt within half its limits, at most 0.1 rad, 0.5 rad/s, 2 m/s²), not taken "
    "from ICAO 9625's tables (not available here; --one-at-a-time --amplitudes FILE drives "
    "each test at a file's): a linear chain's gain and phase do not depend on them, a limited "
    "one's would.",
    "Tests run in two groups, each group's drives at once at the same frequency (pitch, roll, "
    "yaw; surge, sway, heave), not one test at a time: noise-free at 0.1-0.63 rad/s, roll "
    "reads up to -0.05 dB and +0.24 deg off the prediction driven with pitch and yaw, "
    "against -0.01 dB and +0.05 deg alone (the Euler kinematics of simultaneous rotations; "
    "--one-at-a-time drives each test alone).",
    "The check is the chain against its own closed-form prediction, with this project's "
    "tolerance (0.5 dB and 3 deg beyond each line's interval); ICAO 9625's fidelity "
    "boundaries are the user's (--boundaries), none ship.",
    "Tests 7 and 8 equal tests 1 and 2 exactly here (the demo chain: ratio 1 within 3e-16): "
    "the cabin IMU sits at the centre of rotation (no lever arm in the scenario), so the "
    "cabin's specific force in a rotation test is its own gravity tilt.",
    "The cabin's response is what its IMU reads (the sensor model, its noise and dynamics, "
    "included), not the platform's pose at the pilot reference point.",
)
#: Points per decade of omega on which the prediction's phase is unwrapped (a step of 1.2 %:
#: fine for a delay's phase and for modes damped down to 0.01).
PHASE_GRID_PER_DECADE = 200


def disc_and_z(p: float) -> tuple[float, float]:
    """The radius (in standard errors per real component) of a complex estimate's error disc
    that a right value leaves with probability ``p`` (chi^2 with 2 degrees of freedom), and the
    two-sided normal quantile of the same level (its gain and phase intervals)."""
    if not 0.0 < p < 1.0:
        raise AnalysisError(f"a test level must lie in (0, 1), not {p!r}")
    return math.sqrt(-2.0 * math.log(p)), NormalDist().inv_cdf(1.0 - 0.5 * p)


@dataclass(frozen=True)
class OmctTest:
    """One OMCT test: drive ``drive`` (a vehicle DOF), read channel ``out`` of the cabin over
    channel ``inp`` of the vehicle times ``in_scale``; ``integrate``: the output over
    ``j omega`` (an attitude from a rate)."""

    number: int
    name: str
    drive: str
    inp: int
    out: int
    kind: str = "direct"
    in_scale: float = 1.0
    integrate: bool = False
    ratio: str = ""

    @property
    def label(self) -> str:
        return f"{self.number} {self.name}"

    @property
    def amplitude_unit(self) -> str:
        """What the drive's amplitude is (:class:`OmctPlan`): a rotation's attitude in rad, a
        translation's specific force in m/s^2 -- whatever the test reads."""
        if dof_index(self.drive) >= 3:
            return f"rad, vehicle {self.drive} attitude"
        return f"m/s², vehicle {self.drive} specific force"


G = GRAVITY_M_S2
TESTS: tuple[OmctTest, ...] = (
    OmctTest(1, "pitch", "pitch", 4, 4,
             ratio="cabin pitch rate / vehicle pitch rate (rad/s per rad/s)"),
    OmctTest(2, "roll", "roll", 3, 3,
             ratio="cabin roll rate / vehicle roll rate (rad/s per rad/s)"),
    OmctTest(3, "yaw", "yaw", 5, 5, ratio="cabin yaw rate / vehicle yaw rate (rad/s per rad/s)"),
    OmctTest(4, "surge", "surge", 0, 0,
             ratio="cabin f_x / vehicle f_x, specific force (m/s² per m/s²)"),
    OmctTest(5, "sway", "sway", 1, 1,
             ratio="cabin f_y / vehicle f_y, specific force (m/s² per m/s²)"),
    OmctTest(6, "heave", "heave", 2, 2,
             ratio="cabin f_z / vehicle f_z, specific force (m/s² per m/s²)"),
    OmctTest(7, "pitch -> surge SF", "pitch", 0, 0, "cross",
             ratio="cabin f_x / vehicle f_x = -g sin(pitch) (m/s² per m/s²)"),
    OmctTest(8, "roll -> sway SF", "roll", 1, 1, "cross",
             ratio="cabin f_y / vehicle f_y = g sin(roll) (m/s² per m/s²)"),
    OmctTest(9, "surge SF -> pitch", "surge", 0, 4, "cross", -1.0 / G, True,
             ratio="cabin pitch attitude / the vehicle's -f_x/g (rad per rad)"),
    OmctTest(10, "sway SF -> roll", "sway", 1, 3, "cross", 1.0 / G, True,
             ratio="cabin roll attitude / the vehicle's f_y/g (rad per rad)"),
)
#: Drives that run at once (one recording each).
GROUPS: dict[str, tuple[str, ...]] = {"rotation": ("pitch", "roll", "yaw"),
                                      "translation": ("surge", "sway", "heave")}


def test_by_name(name: str) -> OmctTest:
    for t in TESTS:
        if name in (t.name, str(t.number), t.label):
            return t
    raise ConfigError(f"unknown OMCT test {name!r}; known: "
                      + ", ".join(t.name for t in TESTS))


def group_of(test: OmctTest) -> str:
    return next(g for g, drives in GROUPS.items() if test.drive in drives)


#: A recording of the one-at-a-time drive: ``test<N>``, test N alone.
ONE_TEST_GROUP = re.compile(r"^test(\d+)$")


def tests_of_group(group: str, drives: Sequence[str]) -> list[OmctTest]:
    """The tests recording ``group`` (its ``drives``) measures (:meth:`OmctPlan.tests_of`)."""
    m = ONE_TEST_GROUP.match(group)
    if m:
        return [test_by_name(m.group(1))]
    return [t for t in TESTS if t.drive in drives]


# --- the chain's prediction --------------------------------------------------------------------


def _imu_map(s: np.ndarray) -> np.ndarray:
    """``(n, 6, 6)``: a pose's Laplace transform -> the IMU channels (small angles)."""
    q = np.zeros(s.shape + (6, 6), dtype=complex)
    for k in range(3):
        q[:, k, k] = s**2
        q[:, 3 + k, 3 + k] = s
    q[:, 0, 4] = -G
    q[:, 1, 3] = G
    return q


@dataclass(frozen=True)
class CueingChain:
    """Washout -> emulated platform (``model``) -> host -> sensor, in closed form."""

    washout: WashoutConfig
    model: Model
    host: Model
    sensor: SensorProfile

    def pose_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """``(n, 6, 6)`` vehicle motion -> the cabin pose (host included)."""
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        d = np.stack([self.model.frequency_response(f, dof) * self.host.frequency_response(
            f, dof) for dof in DOFS], axis=1)
        return d[:, :, None] * self.washout.frequency_response(f)

    def platform_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """``(n, 6, 6)`` vehicle motion -> the emulated platform's pose (no host)."""
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        d = np.stack([self.model.frequency_response(f, dof) for dof in DOFS], axis=1)
        return d[:, :, None] * self.washout.frequency_response(f)

    def imu_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """``(n, 6, 6)`` vehicle motion -> the cabin IMU's channels (sensor included)."""
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        s = 2j * np.pi * f
        sens = self.sensor.model()
        sd = np.stack([sens.frequency_response(f, dof) for dof in DOFS], axis=1)
        return sd[:, :, None] * np.einsum("nij,njk->nik", _imu_map(s), self.pose_response(f))

    def predict(self, test: OmctTest, omega_rad_s: np.ndarray) -> np.ndarray:
        """The test's response at ``omega_rad_s`` (complex, output over input)."""
        w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        f = w / (2 * np.pi)
        j = dof_index(test.drive)
        out = self.imu_response(f)[:, test.out, j]
        inp = test.in_scale * _imu_map(1j * w)[:, test.inp, j]
        if test.integrate:
            out = out / (1j * w)
        return out / inp

    def phase_deg(self, test: OmctTest, omega_rad_s: np.ndarray) -> np.ndarray:
        """The test's predicted phase (deg) at ``omega_rad_s``, unwrapped: continuous in
        omega, on the principal branch at the lowest OMCT frequency (0.1 rad/s), so the same
        frequency reads the same phase whichever frequencies a run holds."""
        w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        w0 = OMCT_OMEGA_RAD_S[0]
        lo, hi = min(w0, float(w.min())), max(w0, float(w.max()))
        n = int(math.ceil(PHASE_GRID_PER_DECADE * math.log10(hi / lo))) + 2
        grid = np.unique(np.concatenate([np.geomspace(lo, hi, n), w, [w0]]))
        ph = np.unwrap(np.angle(self.predict(test, grid)))
        k0 = int(np.searchsorted(grid, w0))
        ph += float(np.angle(self.predict(test, np.array([w0]))[0])) - ph[k0]
        return np.degrees(ph[np.searchsorted(grid, w)])


# --- the test signals --------------------------------------------------------------------------


@dataclass(frozen=True)
class OmctTiming:
    """Length of each sinusoid: a fade in and out of ``fade_periods`` (at least
    ``min_fade_s``), ``settle_periods`` to reach steady state (at least ``min_settle_s``, a few
    time constants of the washout's slowest mode), ``measure_periods`` measured."""

    fade_periods: float = 2.0
    settle_periods: int = 2
    measure_periods: int = 4
    min_fade_s: float = 2.0
    min_settle_s: float = 6.0
    gap_s: float = 1.0
    min_measure_s: float = 10.0

    def measured(self, omega: float) -> int:
        """Whole periods measured at ``omega`` (more at high frequencies, where a period is
        short and the amplitude small: the interval shrinks as their square root)."""
        return max(self.measure_periods, math.ceil(self.min_measure_s * omega / (2 * math.pi)))

    def sine(self, dof: str, omega: float, amplitude: float) -> VehicleSine:
        period = 2 * math.pi / omega
        fade = max(self.fade_periods, self.min_fade_s / period)
        settle = max(self.settle_periods, math.ceil(self.min_settle_s / period))
        return VehicleSine(dof, omega, amplitude, n_periods=settle + self.measured(omega),
                           fade_periods=fade)


#: The CLI's default (the full test) and a short one for CI (fewer, shorter periods).
FULL_TIMING = OmctTiming()
QUICK_TIMING = OmctTiming(fade_periods=1.0, settle_periods=1, measure_periods=2,
                          min_fade_s=1.0, min_settle_s=2.0, gap_s=0.5, min_measure_s=4.0)


@dataclass(frozen=True)
class OmctPlan:
    """The sinusoids of each group: ``amplitudes[group][drive]`` per frequency (translation
    drives in m/s^2 of specific force, rotations in rad of attitude)."""

    omegas: tuple[float, ...]
    amplitudes: dict
    timing: OmctTiming

    @property
    def groups(self) -> dict[str, tuple[str, ...]]:
        """The recordings and the drives of each (the keys of :attr:`amplitudes`):
        :data:`GROUPS` for the grouped drive, ``test<N>`` with one drive each for the
        one-at-a-time drive (``analysis/omct_plan.py``)."""
        return {g: tuple(a) for g, a in self.amplitudes.items()}

    def tests_of(self, group: str) -> list[OmctTest]:
        """The tests a recording measures: ``test<N>`` test N alone; a group of
        :data:`GROUPS` every test driven by one of its drives."""
        return tests_of_group(group, self.groups[group])

    @property
    def one_at_a_time(self) -> bool:
        """Each test driven alone, one recording per test (no drives at once)."""
        return all(ONE_TEST_GROUP.match(g) for g in self.amplitudes)

    def motion(self, group: str) -> VehicleMotion:
        tracks = tuple(tuple(self.timing.sine(d, w, a) for w, a in zip(
            self.omegas, self.amplitudes[group][d])) for d in self.groups[group])
        return VehicleMotion(tracks, gap_s=self.timing.gap_s)

    def windows(self, group: str) -> list[tuple[float, float, float]]:
        """``(omega, t0, t1)`` of each measured stretch, seconds since the motion's start."""
        motion = self.motion(group)
        out = []
        for start, s in zip(motion.starts_s(0), motion.tracks[0]):
            n = self.timing.measured(s.omega_rad_s)
            t0 = start + s.fade_s + (s.n_periods - n) * s.period_s
            out.append((s.omega_rad_s, t0, t0 + n * s.period_s))
        return out

    def duration_s(self, group: str) -> float:
        return self.motion(group).duration_s

    def to_dict(self) -> dict:
        return {"omegas_rad_s": list(self.omegas), "amplitudes": {
            g: {d: [float(a) for a in v] for d, v in a.items()}
            for g, a in self.amplitudes.items()}, "timing": self.timing.__dict__}


def plan_omct(chain: CueingChain, omegas: Sequence[float] = OMCT_OMEGA_RAD_S,
              timing: OmctTiming = FULL_TIMING, envelope_fraction: float = 0.15,
              accel_cap_m_s2: float = 2.0, angle_cap_rad: float = 0.1,
              rate_cap_rad_s: float = 0.5) -> OmctPlan:
    """Amplitudes as large as the chain allows: the emulated platform's predicted pose,
    speed and acceleration within ``envelope_fraction`` of Table 1 in every DOF, the tilt
    below half its rate limit and angle, and the vehicle's own motion below the caps."""
    lim = MPI_AXIS_LIMITS
    rng = np.minimum(-np.asarray(lim.pos_lo), np.asarray(lim.pos_hi))
    vel, acc = np.asarray(lim.vel_max), np.asarray(lim.acc_max)
    cfg = chain.washout
    amps: dict = {g: {d: [] for d in drives} for g, drives in GROUPS.items()}
    for w in omegas:
        f = np.array([w / (2 * np.pi)])
        p = np.abs(chain.platform_response(f)[0])  # (6 platform, 6 vehicle)
        tilt = np.abs(_tilt_response(cfg, f)[0])  # (2 tilts, 6 vehicle)
        tl = [cfg.tilt[a] for a in ("surge", "sway")]
        for g, drives in GROUPS.items():
            for d in drives:
                j = dof_index(d)
                col = p[:, j]
                bound = [envelope_fraction * b / max(c, 1e-12) for b, c in (
                    *zip(rng, col), *zip(vel, w * col), *zip(acc, w * w * col))]
                for k in range(2):
                    bound.append(0.5 * tl[k].rate_limit_rad_s / max(w * tilt[k, j], 1e-12))
                    bound.append(0.5 * tl[k].max_tilt_rad / max(tilt[k, j], 1e-12))
                pos = min(bound)  # vehicle position / attitude amplitude
                if j < 3:
                    amps[g][d].append(min(accel_cap_m_s2, pos * w * w))
                else:
                    amps[g][d].append(min(angle_cap_rad, rate_cap_rad_s / w, pos))
    return OmctPlan(tuple(float(w) for w in omegas), amps, timing)


def _tilt_response(cfg: WashoutConfig, freq_hz: np.ndarray) -> np.ndarray:
    """``(n, 2, 6)`` vehicle motion -> the tilt commands (pitch, roll)."""
    s = 2j * np.pi * np.atleast_1d(freq_hz)
    lx, ly = (np.polyval(cfg.tilt[a].tf()[0], s) / np.polyval(cfg.tilt[a].tf()[1], s)
              for a in ("surge", "sway"))
    out = np.zeros(s.shape + (2, 6), dtype=complex)
    out[:, 0, 0], out[:, 0, 4] = -lx * s**2 / G, lx
    out[:, 1, 1], out[:, 1, 3] = ly * s**2 / G, ly
    return out


# --- the reduction -----------------------------------------------------------------------------


def fit_line(t_s: np.ndarray, x: np.ndarray, omega: float, t0: float, t1: float
             ) -> tuple[complex, float, int]:
    """Complex amplitude ``c`` of ``x = Re(c e^{j omega (t - t0)})`` over ``[t0, t1)`` by least
    squares with an offset and a trend, its standard error per real component (from the
    residual, white-noise theory) and the number of samples."""
    m = (t_s >= t0) & (t_s < t1)
    n = int(np.count_nonzero(m))
    if n < 12:
        raise AnalysisError(f"{n} samples in the window at {omega:.3g} rad/s: too few")
    tau = t_s[m] - t0
    a = np.stack([np.ones(n), tau - tau.mean(), np.cos(omega * tau), np.sin(omega * tau)], 1)
    coef, res, *_ = np.linalg.lstsq(a, x[m], rcond=None)
    resid = x[m] - a @ coef
    var = float(resid @ resid) / max(n - 4, 1)
    cov = var * np.linalg.inv(a.T @ a)
    se = math.sqrt(0.5 * (cov[2, 2] + cov[3, 3]))
    return complex(coef[2] - 1j * coef[3]), se, n


@dataclass(frozen=True)
class OmctLine:
    """One test at one frequency: measured and predicted response with the 95 % intervals.

    Phases are unwrapped: the prediction's continuous from the lowest OMCT frequency up
    (``predicted_unwrapped_deg``, :meth:`CueingChain.phase_deg`; its principal value when not
    given), the measured phase on the branch nearest it (the prediction's plus
    :attr:`d_phase_deg`, which lies in (-180, 180] deg)."""

    omega_rad_s: float
    amplitude: float
    measured: complex
    se: float
    predicted: complex
    n_samples: int
    predicted_unwrapped_deg: float | None = None

    @property
    def gain(self) -> float:
        return abs(self.measured)

    @property
    def gain_ci95(self) -> tuple[float, float]:
        return self._gain_ci(Z95)

    def _gain_ci(self, z: float) -> tuple[float, float]:
        return max(0.0, self.gain - z * self.se), self.gain + z * self.se

    @property
    def phase_half_width_deg(self) -> float:
        return self._phase_half_width_deg(Z95)

    def _phase_half_width_deg(self, z: float) -> float:
        r = z * self.se / max(self.gain, 1e-300)
        return 180.0 if r >= 1 else math.degrees(math.asin(r))

    @property
    def checked(self) -> bool:
        """The acceptance checks this line: its predicted gain is at least
        :data:`CHECK_GAIN` (-20 dB).  Nothing about the cue's quality."""
        return abs(self.predicted) >= CHECK_GAIN

    @property
    def passes(self) -> bool:
        """:attr:`checked`, by its old name (``bench/omct.py``)."""
        return self.checked

    @property
    def gain_db(self) -> float:
        return 20 * math.log10(max(self.gain, 1e-300))

    @property
    def phase_deg(self) -> float:
        """The measured phase (deg), unwrapped (the class docstring)."""
        return self.predicted_phase_deg + self.d_phase_deg

    @property
    def predicted_phase_deg(self) -> float:
        """The predicted phase (deg), unwrapped (the class docstring)."""
        if self.predicted_unwrapped_deg is not None:
            return float(self.predicted_unwrapped_deg)
        return math.degrees(float(np.angle(self.predicted)))

    @property
    def d_gain_db(self) -> float:
        return 20 * math.log10(max(self.gain, 1e-300) / max(abs(self.predicted), 1e-300))

    @property
    def d_phase_deg(self) -> float:
        return math.degrees(float(np.angle(self.measured / self.predicted)))

    @property
    def within_tolerance(self) -> bool:
        """Within :data:`TOL_DB` and :data:`TOL_DEG` of the prediction by the point alone."""
        return abs(self.d_gain_db) <= TOL_DB and abs(self.d_phase_deg) <= TOL_DEG

    @property
    def gain_half_width_db(self) -> float:
        return self._gain_half_width_db(Z95)

    def _gain_half_width_db(self, z: float) -> float:
        lo, hi = self._gain_ci(z)
        return 20 * math.log10(hi / lo) / 2 if lo > 0 else math.inf

    @property
    def agrees(self) -> bool:
        """:meth:`agrees_at` 95 %, the line on its own (``bench/omct.py``'s
        ``lines_agree_95``).  The verdict, the report and the JSON judge a checked line at
        the acceptance's level instead (:meth:`OmctResult.line_level`)."""
        return self.agrees_at(0.05)

    def agrees_at(self, p: float) -> bool:
        """:attr:`agrees` with the disc and the intervals at level ``1 - p`` (a right
        prediction falls outside the disc with probability ``p``: white-noise theory)."""
        disc, z = disc_and_z(p)
        if abs(self.measured - self.predicted) <= disc * self.se:
            return True
        return (abs(self.d_gain_db) <= TOL_DB + self._gain_half_width_db(z)
                and abs(self.d_phase_deg) <= TOL_DEG + self._phase_half_width_deg(z))

    def to_dict(self, bounds: "BoundCheck | None" = None, p: float = 0.05) -> dict:
        """The line; ``agrees`` at level ``1 - p`` (None when not checked)."""
        out = {"omega_rad_s": self.omega_rad_s, "amplitude": self.amplitude,
               "gain": self.gain, "gain_db": self.gain_db, "gain_ci95": list(self.gain_ci95),
               "phase_deg": self.phase_deg,
               "phase_half_width_deg": self.phase_half_width_deg,
               "predicted_gain": abs(self.predicted),
               "predicted_phase_deg": self.predicted_phase_deg,
               "d_gain_db": self.d_gain_db, "d_phase_deg": self.d_phase_deg,
               "checked": self.checked,
               "agrees": self.agrees_at(p) if self.checked else None,
               "n_samples": self.n_samples}
        if bounds is not None:
            out["boundaries"] = bounds.to_dict()
        return out


# --- boundaries --------------------------------------------------------------------------------

#: The keys of a test's boundaries (``docs/cueing.md``): frequencies, gain in dB, phase in deg.
BOUND_KEYS = ("omega_rad_s", "gain_lo_db", "gain_hi_db", "phase_lo_deg", "phase_hi_deg")
#: A line this close (as a factor) outside a boundary's first or last frequency is still
#: covered by it, at that end's value (a file written to 3 digits: 15.8 for 15.85 rad/s).
BOUND_OMEGA_SLACK = 1.01
#: The verdict names this many lines outside the boundaries (the report and JSON: every one).
BOUND_LISTED = 6


def per_test_entries(path, what: str):
    """A per-test YAML file (boundaries, amplitudes: ``docs/cueing.md``) as ``(path, its
    mapping, [(OmctTest, name as written, entry)])``; raises ConfigError (one line) when it
    cannot be read, has no ``tests`` mapping, names an unknown test or one twice."""
    from pathlib import Path

    import yaml

    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {p}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{what} {p} are not valid YAML: {exc}".splitlines()[0]) from None
    tests = (data or {}).get("tests") if isinstance(data, Mapping) else None
    if not isinstance(tests, Mapping) or not tests:
        raise ConfigError(f"{p}: {what} need a 'tests' mapping")
    entries, seen = [], set()
    for name, spec in tests.items():
        try:
            t = test_by_name(str(name))
        except ConfigError as exc:
            raise ConfigError(f"{p}: {exc}") from None
        if t.name in seen:
            raise ConfigError(f"{p}: test {t.name!r} given twice")
        seen.add(t.name)
        entries.append((t, name, spec))
    return p, data, entries


def load_boundaries(path) -> dict:
    """A user's boundary file (format in ``docs/cueing.md``) as ``{"name", "source",
    "tests": {test name: {key: array}}}``; test names or numbers as :func:`test_by_name`
    takes them; raises ConfigError (one line) on anything it cannot judge by."""
    p, data, entries = per_test_entries(path, "boundaries")
    out: dict = {}
    for t, name, spec in entries:
        if not isinstance(spec, Mapping) or "omega_rad_s" not in spec:
            raise ConfigError(f"{p}: test {name!r} needs omega_rad_s and the bounds")
        unknown = sorted(set(map(str, spec)) - set(BOUND_KEYS))
        if unknown:
            raise ConfigError(f"{p}: test {name!r}: unknown key {unknown[0]!r}; known: "
                              + ", ".join(BOUND_KEYS))
        try:
            arr = {k: np.asarray(spec[k], float) for k in BOUND_KEYS if k in spec}
        except (TypeError, ValueError):
            raise ConfigError(f"{p}: test {name!r}: the bounds must be lists of numbers"
                              ) from None
        w = arr["omega_rad_s"]
        if w.ndim != 1 or w.shape[0] < 1 or not np.all(w > 0) or np.any(np.diff(w) <= 0):
            raise ConfigError(f"{p}: test {name!r}: omega_rad_s must be a list of "
                              "increasing positive frequencies")
        if len(arr) < 2:
            raise ConfigError(f"{p}: test {name!r}: no bound (give gain_lo_db, gain_hi_db, "
                              "phase_lo_deg or phase_hi_deg)")
        if any(v.shape != w.shape for v in arr.values()):
            raise ConfigError(f"{p}: test {name!r}: every bound needs {w.shape[0]} values")
        if any(np.isnan(v).any() for v in arr.values()):
            raise ConfigError(f"{p}: test {name!r}: a bound is not a number")
        for lo, hi in (("gain_lo_db", "gain_hi_db"), ("phase_lo_deg", "phase_hi_deg")):
            if lo in arr and hi in arr and np.any(arr[lo] > arr[hi]):
                raise ConfigError(f"{p}: test {name!r}: {lo} above {hi}")
        out[t.name] = arr
    return {"name": str(data.get("name", p.stem)), "source": str(data.get("source", "")),
            "tests": out}


@dataclass(frozen=True)
class BoundCheck:
    """One line against its test's boundaries at its frequency: the measured gain (dB) and
    phase (deg) and the bounds there (None: the file gives none).  A margin is how far inside
    the nearer bound the point lies: positive inside, negative outside by that much."""

    gain_db: float
    phase_deg: float
    gain_lo_db: float | None = None
    gain_hi_db: float | None = None
    phase_lo_deg: float | None = None
    phase_hi_deg: float | None = None

    @staticmethod
    def _margin(v: float, lo: float | None, hi: float | None) -> tuple[float | None, str]:
        m = [(v - lo, "lower") if lo is not None else None,
             (hi - v, "upper") if hi is not None else None]
        m = [x for x in m if x is not None]
        return min(m) if m else (None, "")

    @property
    def gain_margin_db(self) -> float | None:
        return self._margin(self.gain_db, self.gain_lo_db, self.gain_hi_db)[0]

    @property
    def phase_margin_deg(self) -> float | None:
        return self._margin(self.phase_deg, self.phase_lo_deg, self.phase_hi_deg)[0]

    @property
    def inside(self) -> bool:
        return all(m is None or m >= 0 for m in (self.gain_margin_db, self.phase_margin_deg))

    def describe(self) -> str:
        """What is outside, and by how much (empty when inside)."""
        out = []
        for what, unit, v, lo, hi in (
                ("gain", "dB", self.gain_db, self.gain_lo_db, self.gain_hi_db),
                ("phase", "deg", self.phase_deg, self.phase_lo_deg, self.phase_hi_deg)):
            m, side = self._margin(v, lo, hi)
            if m is not None and m < 0:
                b = lo if side == "lower" else hi
                out.append(f"{what} {v:+.2f} {unit}, {-m:.2f} {unit} "
                           f"{'below' if side == 'lower' else 'above'} its {side} bound "
                           f"{b:+.2f}")
        return "; ".join(out)

    def to_dict(self) -> dict:
        return {"inside": self.inside, "gain_margin_db": self.gain_margin_db,
                "phase_margin_deg": self.phase_margin_deg,
                "gain_bounds_db": [self.gain_lo_db, self.gain_hi_db],
                "phase_bounds_deg": [self.phase_lo_deg, self.phase_hi_deg],
                "outside": self.describe() or None}


def check_bounds(line: OmctLine, bounds: Mapping | None) -> BoundCheck | None:
    """``line`` against one test's boundaries (a ``tests`` entry of :func:`load_boundaries`),
    interpolated in log omega; None when they do not cover its frequency."""
    if not bounds:
        return None
    w = np.asarray(bounds["omega_rad_s"], float)
    x = line.omega_rad_s
    if not (w[0] / BOUND_OMEGA_SLACK <= x <= w[-1] * BOUND_OMEGA_SLACK):
        return None
    at = {k: float(np.interp(math.log(x), np.log(w), np.asarray(bounds[k], float)))
          for k in BOUND_KEYS[1:] if k in bounds}
    return BoundCheck(line.gain_db, line.phase_deg, **at)


@dataclass(frozen=True)
class OmctResult:
    """Lines per test (by test name), the chain, what the nodes counted, and the user's
    boundaries when given (:func:`load_boundaries`; :meth:`with_boundaries`)."""

    lines: dict
    chain: CueingChain
    counters: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    boundaries: Mapping | None = None

    def test(self, name: str) -> tuple[OmctTest, list[OmctLine]]:
        t = test_by_name(name)
        return t, self.lines[t.name]

    def with_boundaries(self, boundaries: Mapping | None) -> "OmctResult":
        return dataclasses.replace(self, boundaries=boundaries)

    @property
    def drive(self):
        """How the tests were driven (``analysis/omct_plan.py`` :class:`Drive`, from
        ``meta['drive']``; a run that does not say was grouped at the project's
        amplitudes)."""
        from stewart_emulator.analysis.omct_plan import Drive, grouped_drive

        d = self.meta.get("drive")
        return Drive.from_dict(d) if d else grouped_drive(
            [t for t in TESTS if t.name in self.lines])

    def departures(self) -> list[str]:
        """The departures from ICAO 9625 that remain for the drive used."""
        return self.drive.departures()

    @property
    def n_checked(self) -> int:
        """The checked lines (predicted gain at least :data:`CHECK_GAIN`)."""
        return sum(ln.checked for lines in self.lines.values() for ln in lines)

    n_passed = n_checked  # its old name

    def line_level(self, alpha: float = FAMILY_ALPHA) -> float:
        """The level each checked line is judged at: ``alpha`` over their number."""
        return alpha / max(self.n_checked, 1)

    def agree(self, alpha: float = FAMILY_ALPHA) -> bool:
        """Every checked line agrees at :meth:`line_level` (a right chain fails this at most
        ``alpha`` of the time, however many lines: Bonferroni)."""
        p = self.line_level(alpha)
        return all(ln.agrees_at(p) for lines in self.lines.values() for ln in lines
                   if ln.checked)

    @property
    def all_agree(self) -> bool:
        """The acceptance: :meth:`agree` at :data:`FAMILY_ALPHA`."""
        return self.agree(FAMILY_ALPHA)

    def criterion(self, alpha: float = FAMILY_ALPHA) -> str:
        """The one agreement criterion (the acceptance's), in words with its numbers."""
        p = self.line_level(alpha)
        disc, z = disc_and_z(p)
        return (f"a checked line (predicted gain at least {20 * math.log10(CHECK_GAIN):.0f} dB) "
                f"agrees when the prediction lies inside its {disc:.2f}-sigma error disc or "
                f"within {TOL_DB:g} dB and {TOL_DEG:g} deg beyond its gain and phase intervals "
                f"at the same level ({z:.2f} sigma): each line at p = {100 * p:.2g} %, "
                f"{100 * alpha:g} % over the {self.n_checked} checked lines (Bonferroni)")

    # -- boundaries ----------------------------------------------------------------------
    def bound_checks(self, name: str) -> list[BoundCheck | None]:
        """Per line of test ``name``: its :class:`BoundCheck`, None where not covered."""
        t = test_by_name(name)
        b = (self.boundaries or {}).get("tests", {}).get(t.name)
        return [check_bounds(ln, b) for ln in self.lines[t.name]]

    def bound_results(self) -> list[tuple[str, OmctLine, BoundCheck]]:
        """Every covered line: ``(test name, line, check)``."""
        return [(name, ln, c) for name in self.lines
                for ln, c in zip(self.lines[name], self.bound_checks(name)) if c is not None]

    def boundary_verdict(self) -> str | None:
        """The boundaries in one phrase (None without boundaries)."""
        if self.boundaries is None:
            return None
        res = self.bound_results()
        head = f"boundaries {self.boundaries['name']!r}"
        if not res:
            return (f"{head} cover none of the measured lines (tests "
                    + ", ".join(self.boundaries["tests"]) + ")")
        out = [(n, ln, c) for n, ln, c in res if not c.inside]
        if out:
            more = len(out) - BOUND_LISTED
            return (f"{head}: {len(out)} of the {len(res)} lines they cover outside: "
                    + "; ".join(f"{n} at {ln.omega_rad_s:.3g} rad/s ({c.describe()})"
                                for n, ln, c in out[:BOUND_LISTED])
                    + (f"; and {more} more (the report and the JSON list each)"
                       if more > 0 else ""))
        gm = [(c.gain_margin_db, n, ln) for n, ln, c in res if c.gain_margin_db is not None]
        pm = [(c.phase_margin_deg, n, ln) for n, ln, c in res if c.phase_margin_deg is not None]
        close = [f"{what} {m:.2f} {unit} ({n} at {ln.omega_rad_s:.3g} rad/s)"
                 for what, unit, ms in (("gain", "dB", gm), ("phase", "deg", pm)) if ms
                 for m, n, ln in [min(ms, key=lambda x: x[0])]]
        return (f"{head}: all {len(res)} lines they cover inside (least margin: "
                + ", ".join(close) + ")")

    def failures(self, alpha: float = FAMILY_ALPHA) -> list[str]:
        """Why the OMCT fails: the acceptance, the boundaries; empty when it passes."""
        out = [] if self.agree(alpha) else [self.acceptance_verdict(alpha)]
        if self.boundaries is not None and not self.inside_boundaries:
            out.append(self.boundary_verdict())
        return out

    @property
    def inside_boundaries(self) -> bool | None:
        """Every line the boundaries cover inside them, and one at least (None: none given)."""
        if self.boundaries is None:
            return None
        res = self.bound_results()
        return bool(res) and all(c.inside for _, _, c in res)

    @property
    def ok(self) -> bool:
        """The OMCT passes: the acceptance holds and, when boundaries are given, every line
        they cover lies inside them (and they cover one at least)."""
        return not self.failures()

    def acceptance_verdict(self, alpha: float = FAMILY_ALPHA) -> str:
        """The acceptance in one phrase: passed, or the lines that fail it."""
        p = self.line_level(alpha)
        bad = [f"{name} at {ln.omega_rad_s:.3g} rad/s ({ln.d_gain_db:+.2f} dB, "
               f"{ln.d_phase_deg:+.1f} deg)" for name, lines in self.lines.items()
               for ln in lines if ln.checked and not ln.agrees_at(p)]
        level = (f"family-wise {100 * alpha:g} %: each line at {100 * p:.2g} %, "
                 f"disc {disc_and_z(p)[0]:.2f} sigma")
        if not bad:
            return (f"acceptance: the {self.n_checked} checked lines agree with the "
                    f"prediction ({level})")
        return (f"acceptance FAILS: {len(bad)} of {self.n_checked} checked lines "
                f"disagree with the prediction ({level}): " + "; ".join(bad))

    def verdict(self, alpha: float = FAMILY_ALPHA) -> str:
        """The OMCT in one line: passes or FAILS, with the acceptance and the boundaries."""
        fail = self.failures(alpha)
        if fail:
            return "OMCT FAILS: " + " | ".join(fail)
        b = self.boundary_verdict()
        return ("OMCT passes: " + self.acceptance_verdict(alpha)
                + (f" | {b}" if b else " (no boundaries given)"))

    def summary(self) -> list[dict]:
        """Per test: its lines, the checked ones, those of them that agree (by
        :meth:`criterion`), the worst deviations of the checked ones (``None``: no line
        checked) and, with boundaries, the lines inside and the least margins."""
        p = self.line_level()
        out = []
        for t in TESTS:
            if t.name not in self.lines:
                continue
            lines = self.lines[t.name]
            checked = [ln for ln in lines if ln.checked]
            row = {"test": t.label, "kind": t.kind, "lines": len(lines),
                   "checked lines": len(checked),
                   "checked lines that agree": sum(ln.agrees_at(p) for ln in checked),
                   "worst |Δ gain|, checked (dB)": max(
                       [abs(ln.d_gain_db) for ln in checked], default=None),
                   "worst |Δ phase|, checked (deg)": max(
                       [abs(ln.d_phase_deg) for ln in checked], default=None)}
            if self.boundaries is not None:
                row.update(_bound_summary(self.bound_checks(t.name)))
            out.append(row)
        return out

    def to_dict(self) -> dict:
        b = None
        if self.boundaries is not None:
            res = self.bound_results()
            b = {"name": self.boundaries["name"], "source": self.boundaries["source"],
                 "lines_covered": len(res),
                 "lines_outside": sum(not c.inside for _, _, c in res),
                 "inside": self.inside_boundaries,
                 "verdict": self.boundary_verdict(),
                 "rule": "each line the file covers (its frequency within the test's "
                         "omega_rad_s, bounds interpolated in log omega) is inside when its "
                         "measured gain (dB) and phase (deg) lie within the bounds given; a "
                         "margin is positive inside, negative outside by that much"}
        p = self.line_level()
        return {"tests": {name: [ln.to_dict(c, p) for ln, c in zip(
                                     lines, self.bound_checks(name))]
                          for name, lines in self.lines.items()},
                "passes": self.ok, "verdict": self.verdict(),
                "failures": self.failures(), "boundaries": b,
                "all_agree": self.all_agree, "family_alpha": FAMILY_ALPHA,
                "line_level": self.line_level(), "summary": self.summary(),
                "counters": self.counters, "meta": self.meta,
                "drive": self.drive.to_dict(),
                "n_checked": self.n_checked,
                "tolerance": {"gain_db": TOL_DB, "phase_deg": TOL_DEG,
                              "check_gain": CHECK_GAIN,
                              "rule": self.criterion() + "; all_agree: every checked line "
                                      "agrees; per line 'agrees' by this rule (null: not "
                                      "checked)"},
                "units": {"omega_rad_s": "rad/s", "amplitude": "the drive's: rad of attitude "
                          "(pitch, roll, yaw drives: tests 1-3, 7, 8) or m/s^2 of specific "
                          "force (surge, sway, heave: 4-6, 9, 10)", "gain": "the test's "
                          "ratio (summary 'ratio'), gain_db 20 log10 of it",
                          "phase_deg": "deg, unwrapped (continuous from 0.1 rad/s up)",
                          "margins": "dB and deg, positive inside"},
                "ratios": {t.name: t.ratio for t in TESTS if t.name in self.lines}}

    # -- pictures (drawn by analysis/report helpers) ---------------------------------------
    def plot_test(self, name: str, boundaries: Mapping | None = None, fig=None,
                  legend: bool = True):
        from stewart_emulator.analysis.omct_report import plot_test

        t, lines = self.test(name)
        return plot_test(t, lines, self.chain, boundaries or self.boundaries, fig, legend)

    def plot_nichols(self, criterion=None, ax=None):
        from stewart_emulator.analysis.omct_report import plot_nichols_direct

        return plot_nichols_direct(self, criterion, ax)


def _bound_summary(checks: Sequence[BoundCheck | None]) -> dict:
    cov = [c for c in checks if c is not None]
    gm = [c.gain_margin_db for c in cov if c.gain_margin_db is not None]
    pm = [c.phase_margin_deg for c in cov if c.phase_margin_deg is not None]
    return {"inside boundaries": (f"{sum(c.inside for c in cov)} of {len(cov)}" if cov
                                  else "not covered"),
            "least gain margin (dB)": min(gm) if gm else None,
            "least phase margin (deg)": min(pm) if pm else None}


def reduce_run(vehicle: TimeSeries, cabin: TimeSeries, plan: OmctPlan, group: str,
               start_s: float, chain: CueingChain,
               tests: Sequence[OmctTest] | None = None) -> dict:
    """The lines of every test of ``group`` from one recording.

    ``vehicle`` and ``cabin`` are the Imu series (:data:`stewart_emulator.io.cdr.FIELDS`
    columns) of the vehicle and of the cabin IMU; ``start_s`` the stamp of the motion's t = 0.
    """
    mine = {t.name for t in plan.tests_of(group)}
    tests = [t for t in (tests or TESTS) if t.name in mine]
    out: dict = {t.name: [] for t in tests}
    tv, tc = vehicle.t_s - start_s, cabin.t_s - start_s
    windows = plan.windows(group)
    omegas = np.array([w for w, _, _ in windows])
    phase = {t.name: chain.phase_deg(t, omegas) for t in tests}
    for i, (w, t0, t1) in enumerate(windows):
        for t in tests:
            u, _, _ = fit_line(tv, vehicle.values[:, t.inp], w, t0, t1)
            y, se, n = fit_line(tc, cabin.values[:, t.out], w, t0, t1)
            scale = t.in_scale * u * ((1j * w) if t.integrate else 1.0)
            pred = complex(chain.predict(t, np.array([w]))[0])
            out[t.name].append(OmctLine(w, plan.amplitudes[group][t.drive][i], y / scale,
                                        se / abs(scale), pred, n,
                                        float(phase[t.name][i])))
    return out


# --- the chain simulated without ROS (a dry run, and the tests' reference) ----------------------


def simulate_omct(chain: CueingChain, plan: OmctPlan, rate_hz: float, seed: int | None = None,
                  tests: Sequence[OmctTest] | None = None, meta: dict | None = None
                  ) -> OmctResult:
    """Every group of ``plan`` through :func:`simulate_chain`, reduced by :func:`reduce_run`."""
    lines: dict = {}
    for g in plan.groups:
        if tests is not None and not {t.name for t in tests} & {
                t.name for t in plan.tests_of(g)}:
            continue  # a recording of none of the tests asked for
        veh, cab = simulate_chain(chain, plan.motion(g), rate_hz, seed=seed)
        lines.update(reduce_run(veh, cab, plan, g, 0.0, chain, tests))
    return OmctResult(lines, chain, {}, meta or {})

IMU_FIELDS = ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2", "rate_x_rad_s", "rate_y_rad_s",
              "rate_z_rad_s", "qx", "qy", "qz", "qw")


def simulate_chain(chain: CueingChain, motion: VehicleMotion, rate_hz: float,
                   seed: int | None = None, tail_s: float = 1.0) -> tuple[TimeSeries, ...]:
    """The vehicle's and the cabin's Imu series of ``motion`` through the chain, stepped at
    ``rate_hz`` in one process (the washout stepper, the models' batch simulation, the IMU's
    measurement equation); sensor noise from the profile when ``seed`` is given."""
    from stewart_emulator.core.cueing import Washout
    from stewart_emulator.core.frames import euler_rates_to_body, euler_to_matrix, euler_to_quat

    t = np.arange(0.0, motion.duration_s + tail_s, 1.0 / rate_hz)
    f, w, rpy = motion.imu(t)
    wo = Washout(chain.washout, 1.0 / rate_hz)
    pose = np.array([wo.step(f[k], w[k], rpy[k, :2]).copy() for k in range(t.shape[0])])
    from scipy.interpolate import make_interp_spline

    spline = make_interp_spline(t, pose, k=5, axis=0)  # the setpoint's rates, as in
    p, v, a = chain.model.simulate(t, pose, spline(t, 1), spline(t, 2))  # measurement.py
    # the host on each stream separately, as the IMU node applies it (core/imu.py)
    p, v, a = (chain.host.simulate(t, x)[0] for x in (p, v, a))
    r = euler_to_matrix(p[:, 3:6])
    sf = np.einsum("nji,nj->ni", r, a[:, :3] + np.array([0.0, 0.0, G]))
    rate = euler_rates_to_body(p[:, 3:6], v[:, 3:6])
    meas = chain.sensor.model().simulate(t, np.concatenate([sf, rate], 1))[0]
    if seed is not None:
        rng = np.random.default_rng(seed)
        sd = np.array([chain.sensor.accel_noise_m_s2] * 3 + [chain.sensor.gyro_noise_rad_s] * 3)
        meas = meas + sd * rng.standard_normal(meas.shape)
    q_v = euler_to_quat(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    q_c = euler_to_quat(p[:, 3], p[:, 4], p[:, 5])
    return (TimeSeries(t, np.concatenate([f, w, q_v], 1), IMU_FIELDS, "vehicle"),
            TimeSeries(t, np.concatenate([meas, q_c], 1), IMU_FIELDS, "cabin"))
