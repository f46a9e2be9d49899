"""Motion cueing: a classical washout from vehicle motion at the pilot reference point to
platform pose setpoints (Schmidt & Conrad; Reid & Nahon), per DOF from a YAML preset.

Input (REP-103, the vehicle's body axes at the pilot reference point): specific force
``f`` (m/s^2, gravity included: +9.81 on z at rest), body angular rate ``p, q, r`` (rad/s),
and, when the simulator gives it, the vehicle's roll and pitch (rad).  Output: the platform
pose relative to neutral (m, rad; Z-Y-X angles), the setpoint of the emulated platform.

Channels (``s`` the Laplace variable; every filter's gain and frequencies per DOF):

* **translation** (surge, sway, heave): the vehicle's acceleration in its heading frame,
  ``a = R_rp f - g e_z`` (``R_rp`` from the vehicle's roll and pitch when known, level
  otherwise: ``gravity_compensation``), scaled and high-passed (order 2 or 3) and integrated
  twice: ``X/A = K HP(s) / s^2`` with ``HP2 = s^2 / (s^2 + 2 zeta w s + w^2)`` and
  ``HP3 = HP2 * s / (s + w_b)``.
* **tilt coordination** (surge -> pitch, sway -> roll): the low-passed specific force,
  ``y = K LP(s) f`` (``LP`` of order 1 or 2), gives the tilt at which gravity sustains it:
  pitch ``-asin(y_x / g)`` (REP-103 pitch is nose-down, and a cabin pitched nose-up by
  ``theta`` feels ``f_x = g sin|theta|``), roll ``+asin(y_y / g)``; the tilt follows that
  command at no more than ``rate_limit_deg_s`` and within ``max_tilt_deg``.
* **rotation** (roll, pitch, yaw): body rate scaled, high-passed (order 1 or 2) and
  integrated: ``Theta/Omega = K HP(s) / s``; the pitch and roll setpoints add the tilt.

Linear in the small-signal limit, so the washout has a closed-form frequency response
(:meth:`WashoutConfig.frequency_response`) from the vehicle's motion
``u = [x, y, z, roll, pitch, yaw]`` (vehicle position and attitude: acceleration ``s^2 x``,
rate ``s roll``) to the platform pose; with gravity compensation the translation channels see
the vehicle's acceleration ``s^2 x`` and the tilt channels its specific force
``s^2 x - g pitch`` / ``s^2 y + g roll``, which couples the vehicle's pitch into the surge
cue and its roll into the sway cue.

:class:`Washout` is the per-tick stepper: the filters are discretised exactly for an input
linear between ticks (first-order hold), every array is allocated once, and each tick counts
what it limited (tilt rate and angle; positions clipped into the Table 1 range; velocity and
acceleration beyond Table 1, which the emulator's safety layer then limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml
from scipy.linalg import block_diag, expm

from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.frames import GRAVITY_M_S2
from stewart_emulator.core.safety import MPI_AXIS_LIMITS, AxisLimits
from stewart_emulator.errors import ConfigError

TRANSLATION_AXES = ("surge", "sway", "heave")
TILT_AXES = ("surge", "sway")  # the specific force each tilt sustains
ROTATION_AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class TranslationChannel:
    """Specific-force high-pass of one axis: ``X/A = gain HP(s) / s^2``.

    ``order`` 2: ``HP = s^2 / (s^2 + 2 zeta_hp w s + w^2)``, ``w = omega_hp_rad_s``;
    order 3 adds ``s / (s + omega_b_rad_s)`` (the position then returns to neutral after a
    sustained acceleration, not only the velocity).
    """

    gain: float = 0.5
    order: int = 3
    omega_hp_rad_s: float = 2.0
    zeta_hp: float = 1.0
    omega_b_rad_s: float = 0.3

    def __post_init__(self) -> None:
        _check_order(self.order, (2, 3), "translation")
        _check_pos(self, ("omega_hp_rad_s", "zeta_hp"))
        if self.order == 3:
            _check_pos(self, ("omega_b_rad_s",))

    def hp_poly(self) -> tuple[list[float], list[float]]:
        """Numerator and denominator (descending powers of s) of ``HP(s)``."""
        w, z = self.omega_hp_rad_s, self.zeta_hp
        den = [1.0, 2 * z * w, w * w]
        if self.order == 2:
            return [1.0, 0.0, 0.0], den
        return [1.0, 0.0, 0.0, 0.0], list(np.polymul(den, [1.0, self.omega_b_rad_s]))

    def tf(self) -> tuple[list[float], list[float]]:
        """``X/A`` (position over acceleration)."""
        num, den = self.hp_poly()
        return [self.gain * c for c in num[:-2]], den


@dataclass(frozen=True)
class TiltChannel:
    """Tilt coordination of one axis: ``y = gain LP(s) f``, then tilt ``asin(y / g)`` at no
    more than ``rate_limit_deg_s`` and within ``max_tilt_deg``.

    ``order`` 1: ``LP = w / (s + w)``; 2: ``w^2 / (s^2 + 2 zeta_lp w s + w^2)``.
    """

    gain: float = 0.5
    order: int = 2
    omega_lp_rad_s: float = 2.0
    zeta_lp: float = 1.0
    rate_limit_deg_s: float = 3.0
    max_tilt_deg: float = 20.0

    def __post_init__(self) -> None:
        _check_order(self.order, (1, 2), "tilt")
        _check_pos(self, ("omega_lp_rad_s", "zeta_lp", "rate_limit_deg_s", "max_tilt_deg"))

    @property
    def rate_limit_rad_s(self) -> float:
        return math.radians(self.rate_limit_deg_s)

    @property
    def max_tilt_rad(self) -> float:
        return math.radians(self.max_tilt_deg)

    def tf(self) -> tuple[list[float], list[float]]:
        """``Y/F`` (low-passed specific force over specific force, times the gain)."""
        w, z = self.omega_lp_rad_s, self.zeta_lp
        if self.order == 1:
            return [self.gain * w], [1.0, w]
        return [self.gain * w * w], [1.0, 2 * z * w, w * w]


@dataclass(frozen=True)
class RotationChannel:
    """Rotation high-pass of one axis: ``Theta/Omega = gain HP(s) / s``.

    ``order`` 1: ``HP = s / (s + w)``; 2: ``s^2 / (s^2 + 2 zeta_hp w s + w^2)``.
    """

    gain: float = 0.5
    order: int = 1
    omega_hp_rad_s: float = 0.5
    zeta_hp: float = 1.0

    def __post_init__(self) -> None:
        _check_order(self.order, (1, 2), "rotation")
        _check_pos(self, ("omega_hp_rad_s", "zeta_hp"))

    def tf(self) -> tuple[list[float], list[float]]:
        w, z = self.omega_hp_rad_s, self.zeta_hp
        if self.order == 1:
            return [self.gain], [1.0, w]
        return [self.gain, 0.0], [1.0, 2 * z * w, w * w]


def _check_order(order: Any, allowed: tuple[int, ...], what: str) -> None:
    if isinstance(order, bool) or order not in allowed:
        raise ConfigError(f"{what} filter order must be one of {allowed}, got {order!r}")


def _check_pos(obj: Any, names: tuple[str, ...]) -> None:
    for n in names:
        v = getattr(obj, n)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0):
            raise ConfigError(f"washout {n} must be a positive number, got {v!r}")
    g = getattr(obj, "gain")
    if isinstance(g, bool) or not isinstance(g, (int, float)) or not math.isfinite(g) or g < 0:
        raise ConfigError(f"washout gain must be a finite number >= 0, got {g!r}")


def _polyval(c: list[float], s: np.ndarray) -> np.ndarray:
    return np.polyval(np.asarray(c, dtype=float), s)


def _tf_eval(tf: tuple[list[float], list[float]], s: np.ndarray) -> np.ndarray:
    return _polyval(tf[0], s) / _polyval(tf[1], s)


@dataclass(frozen=True)
class WashoutConfig:
    """A washout preset: per-axis channels, gravity compensation and the output envelope.

    ``envelope`` is the platform range the output positions are clipped into (Table 1 of the
    MPI platform by default) times ``envelope_margin``; its velocity and acceleration limits
    are only counted (the emulator's limiter enforces them).
    """

    name: str = "washout"
    translation: dict = field(default_factory=lambda: {a: TranslationChannel()
                                                       for a in TRANSLATION_AXES})
    tilt: dict = field(default_factory=lambda: {a: TiltChannel() for a in TILT_AXES})
    rotation: dict = field(default_factory=lambda: {a: RotationChannel()
                                                    for a in ROTATION_AXES})
    gravity_compensation: bool = True
    envelope_margin: float = 0.95
    envelope: AxisLimits = MPI_AXIS_LIMITS
    description: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        for attr, axes in (("translation", TRANSLATION_AXES), ("tilt", TILT_AXES),
                           ("rotation", ROTATION_AXES)):
            if set(getattr(self, attr)) != set(axes):
                raise ConfigError(f"washout {attr} needs exactly the axes {', '.join(axes)}")
        if not 0 < self.envelope_margin <= 1:
            raise ConfigError(f"envelope_margin must be in (0, 1], got {self.envelope_margin}")

    # -- the closed form --------------------------------------------------------------------
    def frequency_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """Small-signal response ``(n, 6, 6)`` from the vehicle motion
        ``u = [x, y, z, roll, pitch, yaw]`` (m, rad) to the platform pose (m, rad).

        Rows are the platform DOF, columns the vehicle DOF: a vehicle acceleration is
        ``s^2 x``, its specific force ``s^2 x - g pitch`` (surge) or ``s^2 y + g roll``
        (sway), its body rate ``s roll``.  The tilt is taken below its rate limit.
        """
        s = 2j * np.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float))
        g = GRAVITY_M_S2
        h = np.zeros(s.shape + (6, 6), dtype=complex)
        comp = 1.0 if self.gravity_compensation else 0.0
        tx, ty, tz = (_tf_eval(self.translation[a].tf(), s) for a in TRANSLATION_AXES)
        lx, ly = (_tf_eval(self.tilt[a].tf(), s) for a in TILT_AXES)
        rr, rp, ry = (_tf_eval(self.rotation[a].tf(), s) for a in ROTATION_AXES)
        # translation: a = f + comp * (g pitch | -g roll) = s^2 x - (1 - comp) g pitch ...
        h[:, 0, 0] = tx * s**2
        h[:, 0, 4] = -(1.0 - comp) * g * tx
        h[:, 1, 1] = ty * s**2
        h[:, 1, 3] = (1.0 - comp) * g * ty
        h[:, 2, 2] = tz * s**2
        # roll = rotation HP of p = s roll, plus asin(y_y / g) ~ LP (s^2 y + g roll) / g
        h[:, 3, 3] = rr * s + ly
        h[:, 3, 1] = ly * s**2 / g
        # pitch = rotation HP of q = s pitch, minus LP (s^2 x - g pitch) / g
        h[:, 4, 4] = rp * s + lx
        h[:, 4, 0] = -lx * s**2 / g
        h[:, 5, 5] = ry * s
        return h

    # -- files ------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "washout") -> "WashoutConfig":
        """Build from the preset mapping (``config/cueing/*.yaml``); raises ConfigError."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: a washout preset must be a mapping")
        known = {"name", "description", "source", "references", "gravity_compensation",
                 "envelope_margin", "translation", "tilt", "rotation", "notes"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"{source}: unknown key {unknown[0]!r} (keys: "
                              f"{', '.join(sorted(known))})")
        parts = {}
        for key, axes, kind in (("translation", TRANSLATION_AXES, TranslationChannel),
                                ("tilt", TILT_AXES, TiltChannel),
                                ("rotation", ROTATION_AXES, RotationChannel)):
            spec = data.get(key, {}) or {}
            if not isinstance(spec, Mapping) or set(spec) - set(axes):
                raise ConfigError(f"{source}: '{key}' maps axes {', '.join(axes)} to "
                                  "parameter mappings")
            parts[key] = {a: _channel(kind, spec.get(a, {}) or {}, f"{source}: {key}.{a}")
                          for a in axes}
        try:
            return cls(name=str(data.get("name", Path(source).stem)), **parts,
                       gravity_compensation=bool(data.get("gravity_compensation", True)),
                       envelope_margin=float(data.get("envelope_margin", 0.95)),
                       description=str(data.get("description", "")).strip(),
                       source=str(data.get("source", "")).strip())
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | Path) -> "WashoutConfig":
        p = Path(path)
        try:
            data = yaml.safe_load(p.read_text())
        except OSError as exc:
            raise ConfigError(f"cannot read washout preset {p}: {exc.strerror}") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"washout preset {p} is not valid YAML: {exc}".splitlines()[0]
                              ) from None
        return cls.from_dict(data, source=str(p))

    def describe(self) -> str:
        return f"washout {self.name}"

    def to_dict(self) -> dict:
        """The preset mapping (:meth:`from_dict` reads it back)."""
        chans = {key: {a: dict(ch.__dict__) for a, ch in getattr(self, key).items()}
                 for key in ("translation", "tilt", "rotation")}
        return {"name": self.name, "description": self.description, "source": self.source,
                "gravity_compensation": self.gravity_compensation,
                "envelope_margin": self.envelope_margin, **chans}


def _channel(kind, spec: Mapping, where: str):
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{where}: parameters must be a mapping")
    names = {f.name for f in fields(kind)}
    bad = sorted(set(spec) - names)
    if bad:
        raise ConfigError(f"{where}: unknown parameter {bad[0]!r} (known: "
                          f"{', '.join(sorted(names))})")
    try:
        return kind(**dict(spec))
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def load_washout(path_or_name: str | Path) -> WashoutConfig:
    """A preset from a path, or by name from the shipped ``config/cueing/``."""
    p = Path(path_or_name)
    if not p.exists() and not p.suffix:
        from stewart_emulator.resources import config_path

        p = config_path("cueing", f"{p.name}.yaml")
    return WashoutConfig.load(p)


# --- the per-tick stepper --------------------------------------------------------------------


@dataclass
class WashoutStats:
    """What the washout limited, in ticks (mutable counters, read by diagnostics)."""

    ticks: int = 0
    tilt_rate_limited: int = 0
    tilt_angle_limited: int = 0
    position_clipped: list = field(default_factory=lambda: [0] * 6)
    velocity_beyond_envelope: list = field(default_factory=lambda: [0] * 6)
    acceleration_beyond_envelope: list = field(default_factory=lambda: [0] * 6)

    def to_dict(self) -> dict[str, int]:
        out = {"ticks": self.ticks, "tilt_rate_limited": self.tilt_rate_limited,
               "tilt_angle_limited": self.tilt_angle_limited}
        for key in ("position_clipped", "velocity_beyond_envelope",
                    "acceleration_beyond_envelope"):
            out[key] = int(sum(getattr(self, key)))
            out.update({f"{key}_{d}": int(n) for d, n in zip(DOFS, getattr(self, key)) if n})
        return out


def _foh(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First-order-hold discretisation: ``x+ = Phi x + G0 u_k + G1 u_{k+1}`` exact for an
    input linear between the ticks."""
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * dt_s
    big[:n, n:n + m] = b * dt_s
    big[n:n + m, n + m:] = np.eye(m)
    e = expm(big)
    phi, gam_a, gam_b = e[:n, :n], e[:n, n:n + m], e[:n, n + m:]
    return phi, gam_a - gam_b, gam_b


class Washout:
    """The washout of ``cfg`` stepped at ``dt_s``; :meth:`step` returns the pose (6,).

    Inputs of a tick: specific force (3,) m/s^2 with gravity, body rate (3,) rad/s, and the
    vehicle's roll and pitch (rad) or None (level).  The returned array is the stepper's own
    buffer (copy it to keep it).
    """

    #: linear channels: inputs [a_x, a_y, a_z, f_x, f_y, p, q, r] -> outputs
    #: [x, y, z, y_tilt_x, y_tilt_y, roll_rot, pitch_rot, yaw_rot]
    N_IO = 8

    def __init__(self, cfg: WashoutConfig, dt_s: float) -> None:
        if not dt_s > 0:
            raise ConfigError(f"washout step must be > 0 s, got {dt_s}")
        self.cfg, self.dt_s = cfg, float(dt_s)
        tfs = ([cfg.translation[a].tf() for a in TRANSLATION_AXES]
               + [cfg.tilt[a].tf() for a in TILT_AXES]
               + [cfg.rotation[a].tf() for a in ROTATION_AXES])
        from scipy.signal import tf2ss  # here: scipy.signal costs about a second to import

        blocks = [tf2ss(num, den) for num, den in tfs]
        a = block_diag(*[blk[0] for blk in blocks])
        b = block_diag(*[blk[1] for blk in blocks])
        c = block_diag(*[blk[2] for blk in blocks])
        if any(np.any(blk[3]) for blk in blocks):  # every channel is strictly proper
            raise ConfigError("washout channels must be strictly proper")
        self._phi, self._g0, self._g1 = _foh(a, b, self.dt_s)
        self._c = np.ascontiguousarray(c)
        n = a.shape[0]
        self._x, self._t1, self._t2 = np.zeros(n), np.zeros(n), np.zeros(n)
        self._u, self._u_prev, self._y = np.zeros(8), np.zeros(8), np.zeros(8)
        self.pose = np.zeros(6)
        tl = [cfg.tilt[a] for a in TILT_AXES]
        self._tilt_step = [t.rate_limit_rad_s * self.dt_s for t in tl]
        self._tilt_max = [t.max_tilt_rad for t in tl]
        env, m = cfg.envelope, cfg.envelope_margin
        self._lo = [m * v for v in env.pos_lo]
        self._hi = [m * v for v in env.pos_hi]
        self._vmax, self._amax = list(env.vel_max), list(env.acc_max)
        self.stats = WashoutStats()
        self.reset()

    def reset(self) -> None:
        """Neutral: filters at rest, no tilt, counters kept."""
        self._x[:] = 0.0
        self._u_prev[:] = 0.0
        self._started = False
        self.tilt = [0.0, 0.0]  # pitch, roll (rad)
        self.pose[:] = 0.0
        self._prev = [0.0] * 6
        self._prev_v = [0.0] * 6

    def step(self, f_m_s2, rate_rad_s, roll_pitch_rad=None) -> np.ndarray:
        """One tick; returns the platform pose (m, rad) held in :attr:`pose`."""
        fx, fy, fz = float(f_m_s2[0]), float(f_m_s2[1]), float(f_m_s2[2])
        u = self._u
        g = GRAVITY_M_S2
        if roll_pitch_rad is not None and self.cfg.gravity_compensation:
            sr, cr = math.sin(roll_pitch_rad[0]), math.cos(roll_pitch_rad[0])
            sp, cp = math.sin(roll_pitch_rad[1]), math.cos(roll_pitch_rad[1])
            u[0] = cp * fx + sp * sr * fy + sp * cr * fz
            u[1] = cr * fy - sr * fz
            u[2] = -sp * fx + cp * sr * fy + cp * cr * fz - g
        else:
            u[0], u[1], u[2] = fx, fy, fz - g
        u[3], u[4] = fx, fy
        u[5], u[6], u[7] = float(rate_rad_s[0]), float(rate_rad_s[1]), float(rate_rad_s[2])
        if not self._started:  # the filters start at rest with this input
            self._u_prev[:] = u
            self._started = True
        np.dot(self._phi, self._x, out=self._t1)
        np.dot(self._g0, self._u_prev, out=self._t2)
        self._t1 += self._t2
        np.dot(self._g1, u, out=self._t2)
        self._t1 += self._t2
        self._x[:] = self._t1
        self._u_prev[:] = u
        y = np.dot(self._c, self._x, out=self._y)
        self._tilts(float(y[3]), float(y[4]))
        p = self.pose
        p[0], p[1], p[2] = y[0], y[1], y[2]
        p[3] = y[5] + self.tilt[1]
        p[4] = y[6] + self.tilt[0]
        p[5] = y[7]
        self._envelope()
        self.stats.ticks += 1
        return p

    def _tilts(self, y_x: float, y_y: float) -> None:
        """Tilt commands (pitch from surge, roll from sway), rate and angle limited."""
        g = GRAVITY_M_S2
        for i, cmd in enumerate((-math.asin(max(-1.0, min(1.0, y_x / g))),
                                 math.asin(max(-1.0, min(1.0, y_y / g))))):
            lim = self._tilt_max[i]
            if abs(cmd) > lim:
                cmd = math.copysign(lim, cmd)
                self.stats.tilt_angle_limited += 1
            d = cmd - self.tilt[i]
            step = self._tilt_step[i]
            if abs(d) > step:
                d = math.copysign(step, d)
                self.stats.tilt_rate_limited += 1
            self.tilt[i] += d

    def _envelope(self) -> None:
        """Clip positions into the range; count velocity / acceleration beyond Table 1."""
        p, st, dt = self.pose, self.stats, self.dt_s
        for j in range(6):
            v = p[j]
            if v < self._lo[j] or v > self._hi[j]:
                p[j] = v = min(self._hi[j], max(self._lo[j], v))
                st.position_clipped[j] += 1
            vel = (v - self._prev[j]) / dt
            if abs(vel) > self._vmax[j]:
                st.velocity_beyond_envelope[j] += 1
            if abs(vel - self._prev_v[j]) / dt > self._amax[j] and st.ticks > 1:
                st.acceleration_beyond_envelope[j] += 1
            self._prev[j], self._prev_v[j] = v, vel

    def frequency_response(self, freq_hz: np.ndarray) -> np.ndarray:
        """The closed form of :meth:`WashoutConfig.frequency_response`."""
        return self.cfg.frequency_response(freq_hz)


# --- the loop a node runs: input samples in, setpoints on a fixed grid out ------------------


@dataclass
class LoopStats:
    """Counters of :class:`CueingLoop` (mutable, read by diagnostics)."""

    received: int = 0
    out_of_order: int = 0
    stale_ticks: int = 0
    published: int = 0


class CueingLoop:
    """Vehicle samples in (any rate, own stamps), washout setpoints out on a fixed grid.

    :meth:`push` stores a sample in a preallocated ring; :meth:`advance_to` steps the washout
    at every grid time up to ``t_s`` covered by the samples, with the input linearly
    interpolated there, and writes the setpoints into :attr:`out_t_s` / :attr:`out_pose` (its
    own buffers: it returns how many).  When the newest sample is older than ``timeout_s``
    the grid goes on with the vehicle at rest (the washout returns to neutral), counted as
    stale; until the first sample the input is the vehicle at rest.
    """

    def __init__(self, cfg: WashoutConfig, rate_hz: float, timeout_s: float = 0.5,
                 capacity: int = 4096, max_out: int = 4096) -> None:
        self.washout = Washout(cfg, 1.0 / rate_hz)
        self.rate_hz, self.timeout_s = float(rate_hz), float(timeout_s)
        self._t = np.zeros(capacity)
        self._v = np.zeros((capacity, 8))  # f(3), rate(3), roll, pitch
        self._has_att = np.zeros(capacity, dtype=bool)
        self._n = 0  # samples stored in total
        self._cap = capacity
        self._rest = np.array([0.0, 0.0, GRAVITY_M_S2, 0.0, 0.0, 0.0, 0.0, 0.0])
        self._x = np.zeros(8)
        self._xf, self._xw, self._xa = self._x[0:3], self._x[3:6], self._x[6:8]  # views, once
        self.out_t_s = np.zeros(max_out)
        self.out_pose = np.zeros((max_out, 6))
        self._k = 0
        self._t0: float | None = None
        self.stats = LoopStats()

    def start(self, t0_s: float) -> None:
        """The grid is ``t0_s + k / rate_hz`` (k >= 1)."""
        self._t0, self._k = float(t0_s), 0

    @property
    def started_s(self) -> float | None:
        """The grid's origin (None until :meth:`start` or the first :meth:`advance_to`)."""
        return self._t0

    def push(self, t_s: float, f_m_s2, rate_rad_s, roll_pitch_rad=None) -> None:
        """One vehicle sample (stamps must increase; an older one is dropped and counted)."""
        self.stats.received += 1
        if self._n and t_s <= self._t[(self._n - 1) % self._cap]:
            self.stats.out_of_order += 1
            return
        i = self._n % self._cap
        self._t[i] = t_s
        v = self._v[i]
        v[0], v[1], v[2] = f_m_s2[0], f_m_s2[1], f_m_s2[2]
        v[3], v[4], v[5] = rate_rad_s[0], rate_rad_s[1], rate_rad_s[2]
        self._has_att[i] = roll_pitch_rad is not None
        if roll_pitch_rad is not None:
            v[6], v[7] = roll_pitch_rad[0], roll_pitch_rad[1]
        else:
            v[6] = v[7] = 0.0
        self._n += 1

    @property
    def latest_t_s(self) -> float | None:
        return float(self._t[(self._n - 1) % self._cap]) if self._n else None

    def _sample(self, t: float) -> bool:
        """The input at ``t`` into ``self._x``; returns whether an attitude came with it."""
        n, cap = self._n, self._cap
        if n == 0:
            self._x[:] = self._rest
            return False
        last = (n - 1) % cap
        if t >= self._t[last]:
            if t - self._t[last] > self.timeout_s:
                self._x[:] = self._rest
                self.stats.stale_ticks += 1
                return False
            self._x[:] = self._v[last]
            return bool(self._has_att[last])
        j = n - 1  # walk back to the bracket (the grid runs just behind the newest sample)
        lo = max(0, n - cap)
        while j > lo and self._t[(j - 1) % cap] > t:
            j -= 1
        if j == lo:
            self._x[:] = self._v[j % cap]
            return bool(self._has_att[j % cap])
        i0, i1 = (j - 1) % cap, j % cap
        a = (t - self._t[i0]) / (self._t[i1] - self._t[i0])
        np.subtract(self._v[i1], self._v[i0], out=self._x)
        self._x *= a
        self._x += self._v[i0]
        return bool(self._has_att[i0] and self._has_att[i1])

    def advance_to(self, t_s: float) -> int:
        """Step every grid time up to ``t_s`` -- but, while samples flow, no further than the
        newest (a late sample is waited for, up to ``timeout_s``, rather than held); returns
        how many setpoints are in the buffers."""
        if self._t0 is None:
            self.start(t_s)
        latest = self.latest_t_s
        if latest is not None and t_s - latest <= self.timeout_s:
            t_s = min(t_s, latest)
        due = int(math.floor((t_s - self._t0) * self.rate_hz + 1e-9)) - self._k
        due = max(0, min(due, self.out_t_s.shape[0]))
        for i in range(due):
            self._k += 1
            t = self._t0 + self._k / self.rate_hz
            att = self._sample(t)
            pose = self.washout.step(self._xf, self._xw, self._xa if att else None)
            self.out_t_s[i] = t
            self.out_pose[i] = pose
        self.stats.published += due
        return due
