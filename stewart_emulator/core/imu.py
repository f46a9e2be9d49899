"""A virtual IMU on the host motion system's cabin.

Two stages, both ordinary :class:`~stewart_emulator.core.model.Model` chains:

1. **Host motion** — what the large motion system (e.g. the SRS) does with the emulated
   platform motion it is asked to perform: a delay (about 24 ms for the SRS) and optionally a
   resonance.  It must be linear: it is applied to the pose, the velocity and the acceleration
   streams separately (a linear time-invariant stage commutes with differentiation).
2. **Sensor** — the IMU's own filtering, latency and noise, applied to the six measured
   channels ``[f_x, f_y, f_z, p, q, r]``: specific force in the sensor frame (gravity
   included: +9.81 m/s^2 on z at rest) and body angular rate.

Profiles follow the paper: ``mpi_imu`` (ADIS16355-like: negligible latency, noise),
``srs_imu`` (latencies identified from the paper's Table 5: 20 ms, 33 ms on the rates; its
filtered output adds a 5 Hz Butterworth, its ``raw`` output, which matches Table 5, does not),
``ideal``.  Host presets: :data:`HOST_PRESETS` (``srs`` is an assumption, labelled as such).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from stewart_emulator.core.frames import (
    GRAVITY_M_S2, euler_to_quat_scalar, world_to_body_scalar)
from stewart_emulator.core.emulator import InputWait
from stewart_emulator.core.model import Model
from stewart_emulator.core.stage import SignalStage
from stewart_emulator.errors import ConfigError


@dataclass(frozen=True)
class SensorProfile:
    """IMU characteristics.

    ``latency_s`` transport delay; ``lowpass_hz``/``lowpass_order`` output filter (None: none);
    ``accel_noise_m_s2``/``gyro_noise_rad_s`` white noise (rms per sample); ``raw_*`` the same
    for the raw output, when the device has one.
    """

    name: str
    latency_s: float = 0.0
    lowpass_hz: float | None = None
    lowpass_order: int = 2
    accel_noise_m_s2: float = 0.0
    gyro_noise_rad_s: float = 0.0
    has_raw: bool = False
    raw_latency_s: float = 0.0
    gyro_extra_latency_s: float = 0.0

    def model(self, raw: bool = False) -> Model:
        """The sensor chain on ``[f_x, f_y, f_z, p, q, r]`` (the DOF slots surge..yaw).

        ``gyro_extra_latency_s`` is added to the rate channels (roll, pitch, yaw slots) of both
        outputs, on top of ``latency_s`` / ``raw_latency_s``.
        """
        blocks: list[dict] = []
        if self.lowpass_hz is not None and not raw:
            blocks.append({"effect": "lowpass", "fc_hz": self.lowpass_hz,
                           "order": self.lowpass_order})
        lat = self.raw_latency_s if raw else self.latency_s
        if lat > 0:
            blocks.append({"effect": "delay", "tau_s": lat})
        if self.gyro_extra_latency_s > 0:
            blocks.append({"effect": "delay", "tau_s": self.gyro_extra_latency_s,
                           "dofs": ["roll", "pitch", "yaw"]})
        return Model.from_dict({"name": f"{self.name}{'-raw' if raw else ''}", "blocks": blocks})


PROFILES: dict[str, SensorProfile] = {
    "ideal": SensorProfile("ideal"),
    # ADIS16355: 4.7 mg rms accelerometer and 0.6 deg/s rms gyro noise (datasheet, default
    # filtering); latency small against the host's.
    "mpi_imu": SensorProfile("mpi_imu", latency_s=0.0, accel_noise_m_s2=0.046,
                             gyro_noise_rad_s=0.0105),
    # ISIS IMU Rev. C: older MEMS.  IDENTIFIED from the paper's Table 5 SRS-IMU rows (16 cells:
    # SRS, 1, 5, 10 Hz x tau 0, 35 ms x heave, pitch) through the virtual Table 5 (cli/table5.py,
    # host "srs_delay_only", the same analysis): the SRS IMU reads, beyond the MPI IMU, 19.9 ms
    # more in heave (accelerometers) and 32.9 ms more in pitch (gyros), weighted least squares
    # over the cells, residuals within 3 ms except the 1 Hz pitch cells (whose own 95 %
    # intervals are +-5 ms).  Hence 20 ms on every channel and 13 ms more on the rates.  The
    # paper's "5 Hz filter" cannot be the path of Table 5: a 5 Hz low-pass alone (first order)
    # already reads as +25 ms in heave, more than the whole 20 ms; so Table 5 is matched by the
    # device's raw output (``raw=True``), and the filtered output adds a 5 Hz Butterworth
    # (the paper's Fig. 6 attenuation) on top (it reads as ~45 ms more).
    "srs_imu": SensorProfile("srs_imu", latency_s=0.020, lowpass_hz=5.0, lowpass_order=2,
                             accel_noise_m_s2=0.05, gyro_noise_rad_s=0.0175, has_raw=True,
                             raw_latency_s=0.020, gyro_extra_latency_s=0.013),
}

#: The SRS host motion: ONE definition, used by the scenarios, the virtual Table 5, the
#: criterion checks and the docs.
#:
#: ``srs_delay_only``: what the paper measured (Table 5, MPI IMU, bare SRS): 24 ms in the
#: translations, 23 ms in the rotations, nothing else.
#:
#: ``srs``: ASSUMED.  The paper reports "a slight resonance of the SRS at higher frequencies"
#: (Fig. 6) but gives no frequency or damping.  Assumed: a mode at 14 Hz with damping 0.1 above
#: the test lines (+2.5 dB at 7.1 Hz), and pure delays shortened so that the delay fitted to the
#: whole response is still the paper's 24 / 23 ms (the mode's own phase lag adds about 2.7 ms to
#: the 21.5 / 20.5 ms; test_imu checks the fit).
HOST_PRESETS: dict[str, dict] = {
    "none": {"name": "rigid-host", "blocks": []},
    "srs": {"name": "srs", "description": "ASSUMED SRS host: 14 Hz mode, damping 0.1 (the "
            "paper gives no numbers); delays 21.5/20.5 ms so the fitted delay is 24/23 ms",
            "blocks": [
                {"effect": "delay", "tau_s": 0.0215, "dofs": ["surge", "sway", "heave"]},
                {"effect": "delay", "tau_s": 0.0205, "dofs": ["roll", "pitch", "yaw"]},
                {"effect": "resonance", "freq_hz": 14.0, "damping": 0.1},
            ]},
    "srs_delay_only": {"name": "srs-delay-only", "description": "SRS host as measured in the "
                       "paper's Table 5 (MPI IMU, bare SRS): 24 ms translations, 23 ms "
                       "rotations", "blocks": [
                           {"effect": "delay", "tau_s": 0.024,
                            "dofs": ["surge", "sway", "heave"]},
                           {"effect": "delay", "tau_s": 0.023,
                            "dofs": ["roll", "pitch", "yaw"]},
                       ]},
}

#: The assumed SRS mode, for texts and checks that need its numbers.
SRS_MODE_HZ = 14.0
SRS_MODE_DAMPING = 0.1


def host_model(preset_or_dict: str | dict) -> Model:
    """A host model from a preset name or a model mapping; it must be linear."""
    if isinstance(preset_or_dict, str):
        if preset_or_dict not in HOST_PRESETS:
            raise ConfigError(f"unknown host preset {preset_or_dict!r}; known: "
                              f"{', '.join(HOST_PRESETS)}")
        m = Model.from_dict(HOST_PRESETS[preset_or_dict], source=f"host {preset_or_dict}")
    else:
        m = Model.from_dict(preset_or_dict, source="host")
    if not m.linear:
        raise ConfigError("the host stage must be linear (it is applied to pose, velocity and "
                          "acceleration streams separately)")
    return m


def profile(name: str) -> SensorProfile:
    if name not in PROFILES:
        raise ConfigError(f"unknown IMU profile {name!r}; known: {', '.join(PROFILES)}")
    return PROFILES[name]


#: the slot of each platform stream in a pending sample
_STREAMS = {"pose": 0, "twist": 1, "accel": 2}


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading: stamp (s), specific force (3,) m/s^2, rate (3,) rad/s, attitude
    quaternion (4,) x,y,z,w of the host cabin."""

    t_s: float
    specific_force: np.ndarray
    rate: np.ndarray
    quat: np.ndarray


class VirtualImu:
    """Host stage + sensor stage, sampled on a fixed grid at ``rate_hz``.

    Feed the emulated platform streams with :meth:`push_platform` (pose, twist as linear
    velocity and body rates, accel as linear and body angular acceleration); call
    :meth:`advance_to` with the current time minus a small input lag.
    """

    def __init__(self, host: Model, sensor: SensorProfile, rate_hz: float = 500.0,
                 seed: int = 0, lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 raw: bool = False, max_input_wait_s: float = 0.25) -> None:
        self.sensor = sensor
        self.raw = raw
        self.max_input_wait_s = max_input_wait_s
        self.input_wait = InputWait(max_input_wait_s, 1.0 / rate_hz)
        self._tau_host = float(host.delay_s().min())
        # pose, velocity and acceleration go through the host side by side (columns 0-5,
        # 6-11, 12-17 of one stage), so their ticks stay aligned
        self._host = SignalStage(host, rate_hz, copies=3)
        sensor_model = sensor.model(raw=raw)
        # a sensor without dynamics (the MPI IMU) passes its samples through unchanged
        self._sensor = SignalStage(sensor_model, rate_hz) if sensor_model.blocks else None
        self._rng = np.random.default_rng(seed)
        self._r = np.asarray(lever_arm_m, dtype=float)
        self._noise = np.array([sensor.accel_noise_m_s2] * 3 + [sensor.gyro_noise_rad_s] * 3)
        self._lever = bool(np.any(self._r))
        self._r_floats = self._r.tolist()
        self._noise_rows: list = []
        self._noise_i = 0
        self._att: deque[tuple[float, list[float]]] = deque()  # (t_s, [roll, pitch, yaw])
        self._pending: dict[float, list] = {}
        #: platform samples that never got all three streams (a lost message)
        self.incomplete = 0

    def start(self, t0_s: float) -> None:
        for e in (self._host, self._sensor):
            if e is not None:
                e.start(t0_s)

    def push_platform(self, kind: str, t_s: float, values: np.ndarray) -> None:
        """``kind`` is "pose", "twist" or "accel"; ``values`` (6,).  A sample enters the
        host once its three streams have arrived (same stamp); one that a newer complete
        sample overtook is dropped and counted in :attr:`incomplete`."""
        idx = _STREAMS[kind]
        parts = self._pending.setdefault(t_s, [None, None, None])
        parts[idx] = values
        if parts[0] is None or parts[1] is None or parts[2] is None:
            return
        del self._pending[t_s]
        stale = [t for t in self._pending if t < t_s]
        for t in stale:
            del self._pending[t]
        self.incomplete += len(stale)
        self.push_state(t_s, *parts)

    def push_state(self, t_s: float, pose: np.ndarray, twist: np.ndarray,
                   accel: np.ndarray) -> None:
        """One platform sample: pose, twist (linear velocity, body rates) and accel (linear
        and body angular acceleration), (6,) each."""
        self._host.push(t_s, np.concatenate([pose, twist, accel]))

    def _ready_s(self, t_s: float) -> float:
        """How far the host may step: as far as the platform stream covers, waiting up to
        ``max_input_wait_s`` for it; on time when it is missing longer
        (:class:`~stewart_emulator.core.emulator.InputWait`: its own stalls not counted)."""
        latest = self._host.buffer.latest_t_s
        covered = -math.inf if latest is None else latest + self._tau_host
        return min(t_s, self.input_wait.ready_until(t_s, covered))

    def advance_to(self, t_s: float) -> list[ImuSample]:
        """IMU samples up to ``t_s`` (fewer while platform data are still on their way)."""
        return [ImuSample(t, np.array(v[:3]), np.array(v[3:6]), np.array(v[6:]))
                for t, v in self.advance_floats(t_s)]

    def advance_floats(self, t_s: float) -> list[tuple[float, list[float]]]:
        """:meth:`advance_to` in plain floats, the node's per-tick path: ``(t_s, [f_x, f_y,
        f_z, p, q, r, qx, qy, qz, qw])`` per sample (the same numbers; a test checks it)."""
        ticks = self._host.advance_to(self._ready_s(t_s))
        if not ticks:
            return []
        measured = []
        att = self._att
        for tick in ticks:
            x = tick.pos.tolist()
            measured.append((tick.t_s, self._measure(x)))
            att.append((tick.t_s, x[3:6]))
        if self._sensor is not None:
            for t, y in measured:
                self._sensor.push(t, np.array(y))
            measured = [(s.t_s, s.pos.tolist())
                        for s in self._sensor.advance_to(ticks[-1].t_s)]
        out = []
        for t, y in measured:
            n = self._next_noise()
            out.append((t, [y[0] + n[0], y[1] + n[1], y[2] + n[2], y[3] + n[3], y[4] + n[4],
                            y[5] + n[5], *self._attitude(t)]))
        return out

    #: noise rows drawn at once: the same numbers as one draw of six per sample, in order
    NOISE_BLOCK = 512

    def _next_noise(self) -> list[float]:
        """The next sample's noise (6 floats)."""
        if self._noise_i >= len(self._noise_rows):
            self._noise_rows = (self._noise * self._rng.standard_normal(
                (self.NOISE_BLOCK, 6))).tolist()
            self._noise_i = 0
        self._noise_i += 1
        return self._noise_rows[self._noise_i - 1]

    def _measure(self, x: list[float]) -> list[float]:
        """The six measured channels ``[f_x, f_y, f_z, p, q, r]`` of one host tick ``x``
        (pose, twist and accel, 18 floats): specific force with gravity in the sensor frame,
        at the lever arm when there is one, and the body rate."""
        fx, fy, fz = world_to_body_scalar(x[3], x[4], x[5], x[12], x[13],
                                          x[14] + GRAVITY_M_S2)
        p, q, r = x[9], x[10], x[11]
        if self._lever:  # + dw x r + w x (w x r)
            rx, ry, rz = self._r_floats
            dp, dq, dr = x[15], x[16], x[17]
            cx, cy, cz = q * rz - r * ry, r * rx - p * rz, p * ry - q * rx
            fx = fx + (dq * rz - dr * ry) + (q * cz - r * cy)
            fy = fy + (dr * rx - dp * rz) + (r * cx - p * cz)
            fz = fz + (dp * ry - dq * rx) + (p * cy - q * cx)
        return [fx, fy, fz, p, q, r]

    def _attitude(self, t_s: float) -> tuple[float, float, float, float]:
        """Host attitude at ``t_s - latency`` (what the device's attitude output would say),
        as a quaternion ``(x, y, z, w)``."""
        target = t_s - self.sensor.latency_s
        att = self._att
        while len(att) > 1 and att[1][0] <= target:
            att.popleft()
        roll, pitch, yaw = att[0][1] if att else (0.0, 0.0, 0.0)
        return euler_to_quat_scalar(roll, pitch, yaw)
