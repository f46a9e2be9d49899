"""Cue fidelity: the vehicle's motion cues against what the cabin's IMU measured.

Per channel -- specific force surge, sway, heave (m/s^2) and angular rate roll, pitch, yaw
(rad/s), REP-103 body axes -- the vehicle's cue (``vehicle/imu``, the pilot station of the
vehicle simulator) against the cabin's (``stewart/imu/data``, the virtual IMU on the host
cabin), both as interval means on one grid over the flight's window:

* traces, the rms of each and of their difference, the correlation;
* gain, phase and coherence from Welch cross spectra (cabin over vehicle) over the band the
  flight excites (the vehicle's power between its 5 % and 95 % cumulative points);
* false cues: grid samples where the cabin's cue exceeds the perception threshold in the
  direction opposite to the vehicle's (heave: both taken from 1 g);
* the tilt (the washout re-run on the recorded vehicle samples, checked against the
  recorded setpoints) and its rate against the 3 deg/s threshold;
* the Table 1 envelope the emulated platform used per DOF, and the ticks the chain clipped.

Every figure is defined in ``docs/cueing.md`` ("Cue fidelity").  Pure numpy/scipy: the
result (:class:`CueResult`) has ``to_json``; ``analysis/cues_report.py`` only draws it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from stewart_emulator.core.cueing import Washout, WashoutConfig
from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.frames import GRAVITY_M_S2, quat_to_euler
from stewart_emulator.core.safety import MPI_AXIS_LIMITS, AxisLimits
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import AnalysisError

#: ``(channel, Imu field, unit)`` in REP-103 body axes.
CHANNELS = (("surge", "accel_x_m_s2", "m/s^2"), ("sway", "accel_y_m_s2", "m/s^2"),
            ("heave", "accel_z_m_s2", "m/s^2"), ("roll", "rate_x_rad_s", "rad/s"),
            ("pitch", "rate_y_rad_s", "rad/s"), ("yaw", "rate_z_rad_s", "rad/s"))


@dataclass(frozen=True)
class Thresholds:
    """Perception thresholds: specific force (m/s^2; surge, sway, heave), angular rate
    (deg/s; roll, pitch, yaw) and tilt rate (deg/s).

    The defaults are the values commonly quoted in the motion-cueing literature (e.g. by
    Reid & Nahon, UTIAS Report 296, 1985, after earlier vestibular studies): 0.17, 0.17,
    0.28 m/s^2 and 3.0, 3.6, 2.6 deg/s; the tilt rate 3 deg/s.  They were not checked
    against the reports here: pass your own (``stewart-emulator cues --thresholds``).
    """

    specific_force_m_s2: tuple[float, float, float] = (0.17, 0.17, 0.28)
    rate_deg_s: tuple[float, float, float] = (3.0, 3.6, 2.6)
    tilt_rate_deg_s: float = 3.0

    def __post_init__(self) -> None:
        vals = [*self.specific_force_m_s2, *self.rate_deg_s, self.tilt_rate_deg_s]
        if len(vals) != 7 or not all(math.isfinite(v) and v > 0 for v in vals):
            raise AnalysisError(f"thresholds must be 3 + 3 + 1 positive numbers, got {vals}")

    def of(self, channel: str) -> float:
        """The threshold of a channel in its own unit (m/s^2, rad/s)."""
        i = [c for c, _, _ in CHANNELS].index(channel)
        return (self.specific_force_m_s2[i] if i < 3
                else math.radians(self.rate_deg_s[i - 3]))

    def to_json(self) -> dict:
        return {"specific_force_m_s2": dict(zip(("surge", "sway", "heave"),
                                                self.specific_force_m_s2)),
                "rate_deg_s": dict(zip(("roll", "pitch", "yaw"), self.rate_deg_s)),
                "tilt_rate_deg_s": self.tilt_rate_deg_s}


@dataclass(frozen=True)
class Spectrum:
    """Welch estimates, cabin over vehicle: per bin ``freq_hz``, ``gain``, ``phase_deg``,
    ``coherence``; ``band_hz`` the excited band (None when the channel is not excited) and
    the band's figures from the summed cross spectra (None likewise)."""

    freq_hz: np.ndarray
    gain: np.ndarray
    phase_deg: np.ndarray
    coherence: np.ndarray
    band_hz: tuple[float, float] | None
    band_gain: float | None
    band_phase_deg: float | None
    band_coherence: float | None


@dataclass(frozen=True)
class ChannelCue:
    """One channel's figures (docs/cueing.md, "Cue fidelity"); units are the channel's."""

    name: str
    unit: str
    threshold: float
    excited: bool
    rms_vehicle: float
    rms_cabin: float
    rms_error: float
    max_abs_error: float
    correlation: float | None
    spectrum: Spectrum
    false_cue_share: float
    false_cue_s: float
    false_cue_longest_s: float
    false_cue_peak: float

    def to_json(self) -> dict:
        sp = self.spectrum
        band = sp.band_hz is not None
        inside = ((sp.freq_hz >= sp.band_hz[0]) & (sp.freq_hz <= sp.band_hz[1]) if band
                  else np.zeros(sp.freq_hz.shape, bool))
        return {"unit": self.unit, "threshold": self.threshold, "excited": self.excited,
                "rms_vehicle": self.rms_vehicle, "rms_cabin": self.rms_cabin,
                "rms_error": self.rms_error, "max_abs_error": self.max_abs_error,
                "correlation": self.correlation,
                "band_hz": list(sp.band_hz) if band else None, "gain": sp.band_gain,
                "phase_deg": sp.band_phase_deg, "coherence": sp.band_coherence,
                "lines": {"freq_hz": sp.freq_hz[inside].tolist(),
                          "gain": sp.gain[inside].tolist(),
                          "phase_deg": sp.phase_deg[inside].tolist(),
                          "coherence": sp.coherence[inside].tolist()},
                "false_cues": {"share": self.false_cue_share, "duration_s": self.false_cue_s,
                               "longest_s": self.false_cue_longest_s,
                               "peak": self.false_cue_peak}}


@dataclass(frozen=True)
class TiltCue:
    """The tilt (pitch from surge, roll from sway) and its rate over the window:
    ``t_s`` (m,), ``angle_rad`` (m, 2) and ``rate_deg_s`` (m, 2); ``source`` says where it
    came from (``washout`` re-run, or ``platform`` attitude when no preset is known);
    ``resim_max_error`` the re-run's largest difference from the recorded setpoints (m or
    rad; None for the platform source)."""

    source: str
    t_s: np.ndarray
    angle_rad: np.ndarray
    rate_deg_s: np.ndarray
    threshold_deg_s: float
    resim_max_error: float | None

    def figures(self) -> dict:
        out = {}
        dt = float(np.median(np.diff(self.t_s))) if self.t_s.size > 1 else 0.0
        for j, axis in enumerate(("pitch", "roll")):
            r = np.abs(self.rate_deg_s[:, j]) if self.rate_deg_s.size else np.zeros(0)
            above = r > self.threshold_deg_s * (1 + 1e-6)
            out[axis] = {"max_angle_deg": float(np.degrees(np.max(np.abs(
                             self.angle_rad[:, j])))) if self.angle_rad.size else 0.0,
                         "max_rate_deg_s": float(r.max()) if r.size else 0.0,
                         "share_above_threshold": float(above.mean()) if r.size else 0.0,
                         "time_above_threshold_s": float(above.sum() * dt)}
        return out

    def to_json(self) -> dict:
        return {"source": self.source, "threshold_deg_s": self.threshold_deg_s,
                "resim_max_error": self.resim_max_error, **self.figures()}


@dataclass(frozen=True)
class EnvelopeUse:
    """One DOF's largest position, speed and acceleration over the window, as shares of
    the Table 1 limits (position: of the range on its own side)."""

    dof: str
    position: float
    velocity: float
    acceleration: float


@dataclass(frozen=True)
class CueResult:
    """The cue-fidelity figures of one recording; arrays kept for the report's plots."""

    window_s: tuple[float, float]
    grid_hz: float
    t_s: np.ndarray
    vehicle: np.ndarray
    cabin: np.ndarray
    channels: tuple[ChannelCue, ...]
    tilt: TiltCue
    envelope: tuple[EnvelopeUse, ...]
    clipping: dict
    thresholds: Thresholds
    flight: TimeSeries | None = None
    meta: dict = field(default_factory=dict)

    def channel(self, name: str) -> ChannelCue:
        return next(c for c in self.channels if c.name == name)

    def summary_lines(self) -> list[str]:
        """One line per channel (the terminal's view)."""
        out = []
        for c in self.channels:
            sp = c.spectrum
            fr = ("not excited" if sp.band_hz is None else
                  f"gain {sp.band_gain:.2f} phase {sp.band_phase_deg:+.0f} deg coh "
                  f"{sp.band_coherence:.2f} over {sp.band_hz[0]:.2f}-{sp.band_hz[1]:.2f} Hz")
            corr = "-" if c.correlation is None else f"{c.correlation:+.2f}"
            out.append(f"{c.name:<6} rms {c.rms_vehicle:.3g} -> {c.rms_cabin:.3g} {c.unit}, "
                       f"error {c.rms_error:.3g}, r {corr}, {fr}, false cues "
                       f"{100 * c.false_cue_share:.1f} %")
        tf = self.tilt.figures()
        out.append("tilt   max rate pitch %.2f, roll %.2f deg/s (threshold %g; %s)" % (
            tf["pitch"]["max_rate_deg_s"], tf["roll"]["max_rate_deg_s"],
            self.tilt.threshold_deg_s, self.tilt.source))
        clipped = self.clipping.get("in_window", {})
        out.append("clipped in the window: " + (", ".join(
            f"{k} {v}" for k, v in clipped.items() if v) or "nothing"))
        return out

    def to_json(self) -> dict:
        return {"window_s": list(self.window_s), "grid_hz": self.grid_hz,
                "channels": {c.name: c.to_json() for c in self.channels},
                "tilt": self.tilt.to_json(),
                "envelope": {e.dof: {"position": e.position, "velocity": e.velocity,
                                     "acceleration": e.acceleration} for e in self.envelope},
                "clipping": self.clipping, "thresholds": self.thresholds.to_json(),
                "flight": flight_summary(self.flight), **self.meta}


# --- the grid ------------------------------------------------------------------------------
def interval_means(ts: TimeSeries, fields: list[str], t0: float, n: int,
                   grid_hz: float) -> np.ndarray:
    """Means of each field over the grid's intervals ``[t0 + k/grid, t0 + (k+1)/grid)``,
    ``(n, len(fields))``; an interval without a sample takes the linear interpolation of
    the stream at its centre."""
    k = np.floor((ts.t_s - t0) * grid_hz).astype(np.int64)
    inside = (k >= 0) & (k < n)
    vals = np.column_stack([ts.column(f) for f in fields])
    count = np.bincount(k[inside], minlength=n).astype(float)
    out = np.empty((n, len(fields)))
    centres = t0 + (np.arange(n) + 0.5) / grid_hz
    for j in range(len(fields)):
        s = np.bincount(k[inside], weights=vals[inside, j], minlength=n)
        col = np.interp(centres, ts.t_s, vals[:, j])
        np.divide(s, count, out=col, where=count > 0)
        out[:, j] = col
    return out


# --- per channel ---------------------------------------------------------------------------
def _nperseg(n: int) -> int:
    """Welch segment length: the power of two at most a third of the samples (>= 16)."""
    return int(max(16, 2 ** int(math.floor(math.log2(max(n / 3.0, 16))))))


def excited_band(freq_hz: np.ndarray, pxx: np.ndarray, lo_share: float = 0.05,
                 hi_share: float = 0.95) -> tuple[float, float] | None:
    """The band the vehicle's power spans between its ``lo_share`` and ``hi_share``
    cumulative points (bins above 0 Hz), or None without power."""
    f, p = freq_hz[1:], np.maximum(pxx[1:], 0.0)
    total = float(p.sum())
    if not total > 0:
        return None
    c = np.cumsum(p) / total
    i_lo = int(np.searchsorted(c, lo_share))
    i_hi = int(min(np.searchsorted(c, hi_share), f.size - 1))
    return float(f[i_lo]), float(f[max(i_lo, i_hi)])


def spectrum(x: np.ndarray, y: np.ndarray, fs_hz: float, excited: bool) -> Spectrum:
    """Cabin ``y`` over vehicle ``x``: Welch (Hann, half overlap, linear detrend)."""
    nper = min(_nperseg(x.size), x.size)
    kw = {"fs": fs_hz, "nperseg": nper, "detrend": "linear"}
    from scipy.signal import csd, welch  # here: scipy.signal costs about a second to import

    f, pxx = welch(x, **kw)
    _, pyy = welch(y, **kw)
    _, pxy = csd(x, y, **kw)  # conj(X) Y: the cabin over the vehicle
    with np.errstate(divide="ignore", invalid="ignore"):
        h = pxy / pxx
        coh = np.abs(pxy) ** 2 / (pxx * pyy)
    band = excited_band(f, pxx) if excited else None
    bg = bp = bc = None
    if band is not None:
        m = (f >= band[0]) & (f <= band[1])
        sxy, sxx, syy = pxy[m].sum(), pxx[m].sum(), pyy[m].sum()
        bg = float(abs(sxy) / sxx)
        bp = float(np.degrees(np.angle(sxy)))
        bc = float(abs(sxy) ** 2 / (sxx * syy)) if syy > 0 else 0.0
    return Spectrum(f, np.abs(h), np.degrees(np.angle(h)), np.nan_to_num(coh), band, bg, bp,
                    bc)


def false_cues(vehicle: np.ndarray, cabin: np.ndarray, threshold: float,
               grid_hz: float) -> tuple[float, float, float, float]:
    """``(share, seconds, longest episode s, peak |cabin|)`` of the samples where the
    cabin's cue exceeds ``threshold`` opposite to the vehicle's."""
    bad = (vehicle * cabin < 0) & (np.abs(cabin) > threshold)
    if not bad.any():
        return 0.0, 0.0, 0.0, 0.0
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    runs = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
    return (float(bad.mean()), float(bad.sum() / grid_hz), float(runs.max() / grid_hz),
            float(np.abs(cabin[bad]).max()))


def channel_cue(name: str, unit: str, v: np.ndarray, c: np.ndarray, threshold: float,
                grid_hz: float) -> ChannelCue:
    """The figures of one channel from its two grid series (heave already taken from 1 g)."""
    err = c - v
    sv, sc = float(np.std(v)), float(np.std(c))
    excited = bool(np.max(np.abs(_detrend(v))) >= threshold)
    corr = float(np.corrcoef(v, c)[0, 1]) if sv > 1e-12 and sc > 1e-12 else None
    share, secs, longest, peak = false_cues(v, c, threshold, grid_hz)
    return ChannelCue(name, unit, threshold, excited, _rms(v), _rms(c), _rms(err),
                      float(np.max(np.abs(err))), corr, spectrum(v, c, grid_hz, excited),
                      share, secs, longest, peak)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _detrend(x: np.ndarray) -> np.ndarray:
    t = np.arange(x.size, dtype=float)
    return x - np.polyval(np.polyfit(t, x, 1), t) if x.size > 2 else x - x.mean()


# --- tilt ----------------------------------------------------------------------------------
def vehicle_inputs(vehicle: TimeSeries, t_s: np.ndarray, timeout_s: float = 0.5
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The cueing node's input at ``t_s``: ``(m, 8)`` [f (3), rate (3), roll, pitch], each
    linearly interpolated between the vehicle's samples as ``core/cueing.CueingLoop``
    does, the vehicle at rest before its first sample and beyond ``timeout_s`` after its
    last; and whether an attitude came with it (m,)."""
    rpy = quat_to_euler(np.column_stack([vehicle.column(q) for q in ("qx", "qy", "qz", "qw")]))
    cols = [vehicle.column(f) for _, f, _ in CHANNELS] + [rpy[:, 0], rpy[:, 1]]
    out = np.column_stack([np.interp(t_s, vehicle.t_s, col) for col in cols])
    rest = (t_s < vehicle.t_s[0]) | (t_s > vehicle.t_s[-1] + timeout_s)
    out[rest] = [0.0, 0.0, GRAVITY_M_S2, 0.0, 0.0, 0.0, 0.0, 0.0]
    return out, ~rest


#: Ticks the cueing node may have stepped past the vehicle's first stamp, with the vehicle
#: at rest, before that first sample reached it (its grid is not held back before any
#: sample has arrived); the re-run tries each and keeps the one the setpoints agree with.
MAX_REST_TICKS = 10


def washout_tilt(washout: WashoutConfig, vehicle: TimeSeries, setpoint: TimeSeries,
                 rest_ticks: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The washout re-run on the recorded vehicle samples at the recorded setpoints' stamps
    (one tick each): ``(tilt (m, 2) pitch, roll in rad, pose (m, 6))``; the first
    ``rest_ticks`` ticks at or after the vehicle's first stamp see the vehicle at rest (the
    cueing node had not received it yet)."""
    t = setpoint.t_s
    if t.size < 3:
        raise AnalysisError("too few setpoints to re-run the washout")
    rate = 1.0 / float(np.median(np.diff(t)))
    wo = Washout(washout, 1.0 / rate)
    x, att = vehicle_inputs(vehicle, t)
    if rest_ticks:
        first = int(np.searchsorted(t, vehicle.t_s[0]))
        x[first:first + rest_ticks] = [0.0, 0.0, GRAVITY_M_S2, 0.0, 0.0, 0.0, 0.0, 0.0]
        att[first:first + rest_ticks] = False
    tilt, pose = np.empty((t.size, 2)), np.empty((t.size, 6))
    for i in range(t.size):
        pose[i] = wo.step(x[i, 0:3], x[i, 3:6], x[i, 6:8] if att[i] else None)
        tilt[i] = wo.tilt
    return tilt, pose


def tilt_cue(window: tuple[float, float], thresholds: Thresholds, *,
             washout: WashoutConfig | None, vehicle: TimeSeries,
             setpoint: TimeSeries | None, pose: TimeSeries | None) -> TiltCue:
    """The tilt over the window: from the washout re-run when a preset and the setpoints
    are at hand, else the platform's roll and pitch (tilt and rotation cues together)."""
    if washout is not None and setpoint is not None:
        rec = np.column_stack([setpoint.column(d) for d in DOFS])
        best = None
        for k in range(MAX_REST_TICKS + 1):  # when did the first sample reach the node?
            tilt_k, sim = washout_tilt(washout, vehicle, setpoint, rest_ticks=k)
            err = float(np.max(np.abs(sim - rec)))
            if best is None or err < best[0]:
                best = (err, tilt_k)
            if err < 1e-6:
                break
        resim, tilt = best
        t = setpoint.t_s
        source = f"washout {washout.name} re-run on the vehicle samples"
    elif pose is not None:
        t = pose.t_s
        tilt = np.column_stack([pose.column("pitch"), pose.column("roll")])
        resim, source = None, "platform attitude (tilt and rotation cues together)"
    else:  # nothing to read it from
        return TiltCue("not available (no washout preset with the setpoints, no platform "
                       "pose)", np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)),
                       thresholds.tilt_rate_deg_s, None)
    m = (t >= window[0]) & (t <= window[1])
    t, tilt = t[m], tilt[m]
    rate = (np.degrees(np.diff(tilt, axis=0)) / np.diff(t)[:, None] if t.size > 1
            else np.zeros((0, 2)))
    return TiltCue(source, t[1:] if t.size > 1 else t, tilt[1:] if t.size > 1 else tilt,
                   rate, thresholds.tilt_rate_deg_s, resim)


# --- envelope and clipping -------------------------------------------------------------------
def envelope_use(pose: TimeSeries, window: tuple[float, float],
                 limits: AxisLimits = MPI_AXIS_LIMITS) -> tuple[EnvelopeUse, ...]:
    """Per DOF the largest position, speed and acceleration of the platform's pose over
    the window (speed and acceleration by central differences on its stamps), as shares of
    ``limits``."""
    m = (pose.t_s >= window[0]) & (pose.t_s <= window[1])
    t = pose.t_s[m]
    if t.size < 5:
        raise AnalysisError("too few platform poses in the window")
    out = []
    for j, dof in enumerate(DOFS):
        p = pose.column(dof)[m]
        v = np.gradient(p, t)
        a = np.gradient(v, t)
        pos = max(float(np.max(p)) / limits.pos_hi[j], float(np.min(p)) / limits.pos_lo[j])
        out.append(EnvelopeUse(dof, max(pos, 0.0), float(np.max(np.abs(v))) / limits.vel_max[j],
                               float(np.max(np.abs(a))) / limits.acc_max[j]))
    return tuple(out)


#: The counters that say the chain clipped: the emulator's envelope (its limiter) and the
#: washout's own (positions clipped into Table 1, tilt rate and angle limited, ticks whose
#: speed or acceleration went beyond Table 1).
CLIP_KEYS = {"emulator": ("limited_ticks", "envelope_breaches"),
             "cueing": ("position_clipped", "tilt_rate_limited", "tilt_angle_limited",
                        "velocity_beyond_envelope", "acceleration_beyond_envelope")}


def clipping(start: Mapping[str, Mapping], end: Mapping[str, Mapping]) -> dict:
    """The clipping counters at the window's start and end (``{"emulator": {...},
    "cueing": {...}}`` as the nodes' diagnostics give them) and their growth in between."""
    out: dict = {"at_start": {}, "at_end": {}, "in_window": {}}
    for node, keys in CLIP_KEYS.items():
        for k in keys:
            a = _num(start.get(node, {}).get(k, 0))
            b = _num(end.get(node, {}).get(k, a))
            name = f"{node}.{k}"
            out["at_start"][name], out["at_end"][name] = a, b
            out["in_window"][name] = b - a
        for k, v in end.get(node, {}).items():  # per DOF, where the node gives them
            if any(k.startswith(f"{key}_") for key in keys) and k not in keys:
                a = _num(start.get(node, {}).get(k, 0))
                out["in_window"][f"{node}.{k}"] = _num(v) - a
    return out


def _num(v) -> int:
    try:
        return int(float(v))
    except (TypeError, ValueError):
        return 0


def flight_summary(flight: TimeSeries | None) -> dict:
    """Range of each of the flight's figures over the recording (min, max)."""
    if flight is None or not len(flight):
        return {}
    return {f: [float(np.nanmin(flight.values[:, j])), float(np.nanmax(flight.values[:, j]))]
            for j, f in enumerate(flight.fields)}


# --- the whole -------------------------------------------------------------------------------
def cue_fidelity(vehicle: TimeSeries, cabin: TimeSeries, window: tuple[float, float], *,
                 pose: TimeSeries | None = None, setpoint: TimeSeries | None = None,
                 washout: WashoutConfig | None = None, counters_start: Mapping | None = None,
                 counters_end: Mapping | None = None, flight: TimeSeries | None = None,
                 thresholds: Thresholds = Thresholds(), grid_hz: float = 50.0,
                 limits: AxisLimits = MPI_AXIS_LIMITS, meta: Mapping | None = None
                 ) -> CueResult:
    """Every figure of the module docstring over ``window`` (s, stamps); AnalysisError when
    the window holds too little of either stream."""
    t0, t1 = float(window[0]), float(window[1])
    n = int(math.floor((t1 - t0) * grid_hz))
    if n < 48:
        raise AnalysisError(f"the window {t1 - t0:.2f} s is too short for the cue figures "
                            f"(at least {48 / grid_hz:.1f} s at {grid_hz:g} Hz)")
    for ts, what in ((vehicle, "vehicle"), (cabin, "cabin")):
        inside = np.count_nonzero((ts.t_s >= t0) & (ts.t_s < t1))
        if inside < 0.5 * n:
            raise AnalysisError(f"the {what}'s stream {ts.topic} holds {inside} samples in the "
                                f"window ({t1 - t0:.1f} s): too few")
    fields = [f for _, f, _ in CHANNELS]
    v = interval_means(vehicle, fields, t0, n, grid_hz)
    c = interval_means(cabin, fields, t0, n, grid_hz)
    v[:, 2] -= GRAVITY_M_S2
    c[:, 2] -= GRAVITY_M_S2
    chans = tuple(channel_cue(name, unit, v[:, j], c[:, j], thresholds.of(name), grid_hz)
                  for j, (name, _, unit) in enumerate(CHANNELS))
    tilt = tilt_cue((t0, t1), thresholds, washout=washout, vehicle=vehicle,
                    setpoint=setpoint, pose=pose)
    env = envelope_use(pose, (t0, t1), limits) if pose is not None else ()
    clip = clipping(counters_start or {}, counters_end or {})
    return CueResult((t0, t1), float(grid_hz), t0 + (np.arange(n) + 0.5) / grid_hz, v, c,
                     chans, tilt, env, clip, thresholds, flight, dict(meta or {}))
