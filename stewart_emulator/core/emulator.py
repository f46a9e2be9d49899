"""The real-time emulation core: setpoint stream in, emulated platform motion out.

Pure numpy, driven by times passed in (the node's clock), so it is deterministic and testable
without ROS.  The model runs on a fixed grid ``t_k = t0 + k / rate_hz``: :meth:`Emulator.advance_to`
integrates every tick up to the given time, so a late timer callback (a VM stall) loses no
model time and does not shift the delay.

The model's input is the setpoint stream interpolated linearly between stamps.  All delays are
realised by evaluating it at ``t - tau`` (exact for any tau); the other blocks step on an internal
sub-step of at most ``max_substep_s`` with an exact first-order-hold discretisation.  Where
``t - tau`` lies beyond the newest setpoint, the newest value is held (counted as an underrun).

Safety (:mod:`stewart_emulator.core.safety`): every setpoint passes a :class:`SetpointGuard`;
every tick's model output passes a :class:`Limiter` that keeps it inside the envelope (Table 1
of the emulated platform, its legs, the host's limits), unchanged while it is feasible; a
:class:`Watchdog` fades the output to neutral when the setpoints stop and blends back when they
return; a model change is cross-faded over ``model_ramp_s``.

Operation (:mod:`stewart_emulator.core.safety.motion_base`, optional: :meth:`Emulator.
attach_motion_base`): outside the *engaged* state the output is the motion base's own (settled,
rising, parking, an emergency stop), the model is not stepped and setpoints are refused
(``rejected_not_engaged``); the model restarts at rest at neutral when the rise ends.  A
handover to another commander (:meth:`Emulator.hand_over`) cross-fades the model's *input*
from the old commander's last setpoint to the new stream over ``model_ramp_s``, with the
quintic weight of a model change.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from stewart_emulator.core.effects.delay import lagrange_sample, lagrange_samples
from stewart_emulator.core.effects.jit import prepare as prepare_kernels
from stewart_emulator.core.model import Model, ModelStepper
from stewart_emulator.core.safety import (
    Envelope, Limiter, SafetyConfig, SetpointGuard, Watchdog, smoothstep5)
from stewart_emulator.core.safety.motion_base import MotionBase, MotionBaseConfig
from stewart_emulator.errors import ConfigError, StewartError


class SetpointBuffer:
    """Recent setpoints ``(t_s, pose (6,))``, strictly increasing in time.

    Keeps at least ``horizon_s`` of history (enough for the largest delay).
    """

    def __init__(self, horizon_s: float = 2.0, capacity: int = 4096, width: int = 6) -> None:
        self.horizon_s = horizon_s
        self._t = np.empty(capacity)
        self._x = np.empty((capacity, width))
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def latest_t_s(self) -> float | None:
        return float(self._t[self._n - 1]) if self._n else None

    def latest(self) -> np.ndarray | None:
        return self._x[self._n - 1].copy() if self._n else None

    def push(self, t_s: float, pose: np.ndarray) -> bool:
        """Append a setpoint; returns False (and keeps nothing) if ``t_s`` is not newer."""
        if self._n and t_s <= self._t[self._n - 1]:
            return False
        if self._n == self._t.shape[0]:
            self._trim(t_s)
        self._t[self._n] = t_s
        self._x[self._n] = pose
        self._n += 1
        return True

    def clear(self) -> None:
        self._n = 0

    def _trim(self, now_s: float) -> None:
        keep_from = int(np.searchsorted(self._t[: self._n], now_s - self.horizon_s))
        keep_from = max(1, min(keep_from, self._n - 2)) if self._n > 2 else 0
        if keep_from == 0 or self._n - keep_from > self._t.shape[0] // 2:
            keep_from = self._n // 2
        m = self._n - keep_from
        self._t[:m] = self._t[keep_from: self._n]
        self._x[:m] = self._x[keep_from: self._n]
        self._n = m

    @staticmethod
    def _sample_one(tq: float, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Value and slope at ``tq`` by causal cubic Lagrange interpolation of the stamps
        around it (:func:`~stewart_emulator.core.effects.delay.lagrange_sample`: the same
        fractional delay as the batch model, exact for e^(-s tau) in the band; held, slope
        0, beyond the newest setpoint)."""
        return lagrange_sample(t, x, tq)

    def sample_scalar(self, tq: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """Like :meth:`sample` with one time for all six DOFs (the common, fast case)."""
        n = self._n
        if n == 0:  # no setpoint yet: the rest pose, and nothing held (no underrun)
            return np.zeros(self._x.shape[1]), np.zeros(self._x.shape[1]), False
        held = tq > self._t[n - 1]
        return self._sample_one(tq, self._t[:n], self._x[:n]) + (held,)

    def sample(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Per-column interpolated value and slope at times ``t_s`` (one per column).

        Returns ``(pos, vel, held)``; ``held`` is True when a time lay beyond the newest
        setpoint and its value was held.
        """
        t_s = np.asarray(t_s, dtype=float)
        return self.sample_groups(*tau_groups(t_s - t_s[0], base=t_s[0]))

    def sample_groups(self, times_s: Sequence[float], cols: Sequence[np.ndarray]
                      ) -> tuple[np.ndarray, np.ndarray, bool]:
        """Value and slope of column set ``cols[g]`` at time ``times_s[g]``, every ``g``;
        ``cols`` are boolean masks that partition the columns (:func:`tau_groups`).

        The real-time path for per-DOF delays: one interpolation per distinct time over the
        few stamps around it (no copy of the history), the columns picked afterwards.
        """
        n, width = self._n, self._x.shape[1]
        if n == 0:  # no setpoint yet: the rest pose, and nothing held (no underrun)
            return np.zeros(width), np.zeros(width), False
        t, x = self._t[:n], self._x[:n]
        times = [float(tq) for tq in times_s]
        (pos, vel), *rest = lagrange_samples(t, x, times)
        # fresh arrays: the first group's columns are right already
        for (p, v), c in zip(rest, cols[1:]):
            np.copyto(pos, p, where=c)
            np.copyto(vel, v, where=c)
        return pos, vel, bool(max(times) > t[-1])


def tau_groups(tau_s: np.ndarray, base: float = 0.0) -> tuple[list[float], list[np.ndarray]]:
    """Columns grouped by equal delay: ``([base + tau per group], [column mask per group])``."""
    taus = sorted(set(float(v) for v in tau_s))
    return [base + v for v in taus], [np.asarray(tau_s) == v for v in taus]


def input_ready_until(now_s: float, covered_s: float, max_wait_s: float,
                      wait_from_s: float = -math.inf) -> float:
    """How far a real-time model may step at ``now_s`` when its input is known up to
    ``covered_s``: to ``covered_s`` while the input is late by at most ``max_wait_s`` (a
    stall: the input is on its way, and waiting keeps it exact), and to ``now_s`` once it is
    missing for longer (an outage, or no input yet: there is nothing to wait for, so the
    output stays on time, holding the newest input, and the watchdog fades it).  The wait is
    counted from ``wait_from_s`` when that is later than ``covered_s``: the input's time
    moved on by the model's own stalls since (:class:`InputWait`).  Callers bound the result
    by ``now_s``."""
    if covered_s == -math.inf:
        return now_s
    return now_s if max(covered_s, wait_from_s) < now_s - max_wait_s else covered_s


class InputWait:
    """The wait for late input of one real-time model (:func:`input_ready_until`), counting
    only the time the model runs.  A gap between its calls (those with a tick due) longer
    than two periods and 1 ms (a timer's jitter) means its process did not run -- the
    machine frozen, the input's sender with it, whose backlog arrives after the model's own
    timer has fired -- and that gap is not counted as waiting, unless the input was missing
    for longer than ``max_wait_s`` already when it began (an outage declared stays one).
    So the output is held back at most ``max_wait_s`` of the model's running time per
    silence of its input.

    Parameters
    ----------
    max_wait_s : how long the input may be late while the model runs.
    period_s : the model's tick period (s).
    """

    def __init__(self, max_wait_s: float, period_s: float) -> None:
        self.max_wait_s = float(max_wait_s)
        self.stall_after_s = 2.0 * float(period_s) + 1e-3
        #: where the wait counts from: the input's time moved on by the stalls since
        self.wait_from_s = -math.inf
        #: the longest time (s) between two calls: the model's own longest stall
        self.max_gap_s = 0.0
        #: when (s) that longest gap ended
        self.max_gap_end_s = math.nan
        self.stalls = 0
        #: the longest time (s) between two calls since the input last arrived
        self.gap_since_input_s = 0.0
        self._last_s: float | None = None

    @property
    def last_call_s(self) -> float:
        """The clock (s) of the latest call (nan before the first)."""
        return math.nan if self._last_s is None else self._last_s

    def input_arrived(self) -> None:
        """New input arrived (for :attr:`gap_since_input_s`)."""
        self.gap_since_input_s = 0.0

    def ready_until(self, now_s: float, covered_s: float) -> float:
        """:func:`input_ready_until` at ``now_s`` for input covered up to ``covered_s``."""
        last = self._last_s
        if last is not None and now_s < last:  # the clock went back (a restart, sim time)
            self.wait_from_s, last = -math.inf, None
        if last is not None:
            gap = now_s - last
            self.gap_since_input_s = max(self.gap_since_input_s, gap)
            if gap > self.max_gap_s:
                self.max_gap_s, self.max_gap_end_s = gap, now_s
            if gap > self.stall_after_s:
                self.stalls += 1
                ref = max(covered_s, self.wait_from_s)
                if ref >= last - self.max_wait_s:  # still waiting (or not) as it began
                    self.wait_from_s = ref + gap
        self._last_s = now_s
        return input_ready_until(now_s, covered_s, self.max_wait_s, self.wait_from_s)


@dataclass(frozen=True)
class TickOutput:
    """One emulated sample: stamp (s), pose (m, rad), velocity, acceleration (6,)."""

    t_s: float
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


@dataclass
class EmulatorStats:
    """Counters of the emulator; the safety counters live in :meth:`Emulator.safety_stats`."""

    ticks: int = 0
    #: ticks computed more than one tick period after their stamp (a late timer, a stall)
    late_ticks: int = 0
    late_callbacks: int = 0
    max_catchup_ticks: int = 0
    underruns: int = 0
    resyncs: int = 0
    model_errors: int = 0
    model_changes: int = 0
    extra: dict = field(default_factory=dict)


class _ModelRamp:
    """Cross-fade from an old stepper to a new one over ``ramp_s`` (quintic weight, so the
    blended position, velocity and acceleration stay continuous)."""

    def __init__(self, old: ModelStepper, ramp_s: float) -> None:
        self.old = old
        self.ramp_s = ramp_s
        self.elapsed_s = 0.0

    def blend(self, h_s: float, new: tuple, u, v, zeros) -> tuple:
        po, vo, ao = self.old.step(u, v, zeros)
        pn, vn, an = new
        self.elapsed_s += h_s
        w, dw, ddw = smoothstep5(self.elapsed_s / self.ramp_s)
        dw, ddw = dw / self.ramp_s, ddw / self.ramp_s**2
        dp, dv = pn - po, vn - vo
        return (po + w * dp, vo + w * dv + dw * dp,
                ao + w * (an - ao) + 2 * dw * dv + ddw * dp)

    @property
    def done(self) -> bool:
        return self.elapsed_s >= self.ramp_s - 1e-12


class Emulator:
    """Runs a :class:`Model` in real time on a fixed tick grid.

    Parameters
    ----------
    model : the chain to emulate.
    rate_hz : tick rate of the output.
    max_substep_s : largest internal integration step (the FOH error at the highest line stays
        below 0.01 dB with the default 2.5 ms).
    max_catchup_s : a gap longer than this (e.g. a suspended process) is not integrated tick by
        tick; the grid restarts at the new time (counted in ``stats.resyncs``).
    delay_slew : largest rate of change of the effective delay (s/s) when a model change alters
        tau, so the sampled input time never jumps.
    max_input_wait_s : a tick whose input (``t - tau``) lies beyond the newest setpoint waits
        for it up to this long behind the clock (a stalled process catches up with exact
        inputs), counting only the time the emulator runs (a stall of its own, the machine
        frozen, is not counted: :class:`InputWait`, ``input_wait``).  Input missing for
        longer is an outage, not a stall: the ticks run on time again, holding the newest
        value, and the watchdog fades them to neutral (:func:`input_ready_until`).  The
        default 0.25 s covers the stalls measured on the 2-core VMs (a bare sleep loop:
        30-55 ms a dozen times in 20 s; the pipeline's executor: up to 170 ms).
    """

    def __init__(self, model: Model, rate_hz: float = 500.0, max_substep_s: float = 0.0025,
                 max_catchup_s: float = 2.0, delay_slew: float = 0.5,
                 max_input_wait_s: float = 0.25, safety: SafetyConfig | None = None) -> None:
        if not (1.0 <= rate_hz <= 10000.0):
            raise ConfigError(f"rate_hz must be in [1, 10000], got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        self.substeps = max(1, int(np.ceil(self.dt_s / max_substep_s - 1e-9)))
        self.h_s = self.dt_s / self.substeps
        self.max_catchup_s = max_catchup_s
        self.max_input_wait_s = max_input_wait_s
        self.input_wait = InputWait(max_input_wait_s, self.dt_s)
        self._arrived_s: float | None = None  # the clock when the newest setpoint arrived
        self._trips_seen = 0
        #: (no setpoint for s, own gap s) at each of the latest watchdog trips
        self.trip_evidence: list[tuple[float, float]] = []
        self.delay_slew = delay_slew
        self.buffer = SetpointBuffer(horizon_s=max(2.0, float(model.delay_s().max()) + 1.0))
        self.stats = EmulatorStats()
        self.model = model
        prepare_kernels()  # numba imported now, not at a tick (core/effects/jit.py)
        self._stepper = ModelStepper(model, self.h_s)
        self._tau = model.delay_s()
        self._tau_target = self._tau.copy()
        self._update_tau_flags()
        self._t0: float | None = None
        self._k = 0
        self._last = TickOutput(0.0, np.zeros(6), np.zeros(6), np.zeros(6))
        self._zeros = np.zeros(6)
        self._ramp: _ModelRamp | None = None
        self._pending: Model | None = None
        self._now_s: float | None = None
        #: the operator's states (None: always engaged, as an offline simulation is)
        self.motion: MotionBase | None = None
        #: a handover's input cross-fade: [input time it starts (None until the new
        #: commander's first setpoint), the old input held, ramp (s)]
        self._handover: list | None = None
        self.set_safety(safety or SafetyConfig())

    def attach_motion_base(self, cfg: MotionBaseConfig = MotionBaseConfig()) -> MotionBase:
        """Give the emulator a motion base's states (unconfigured, settled, at rest): the
        output is the settled pose until it is configured and engaged."""
        self.motion = MotionBase(self.safety.envelope.limits, self.dt_s, cfg)
        self.limiter.reset(self.motion.settled)
        self.guard.rejected.setdefault("not_engaged", 0)
        return self.motion

    def park(self) -> None:
        """Park from engaging or engaged (raises ``Refused`` otherwise)."""
        p, v, _ = self.limiter.state
        self.motion.park(p, v)
        self._handover = None

    def estop(self, reason: str = "") -> bool:
        """Emergency stop from any state (False: one is already under way or latched)."""
        p, v, _ = self.limiter.state
        self._handover = None
        return self.motion.estop(p, v, reason)

    def hand_over(self, now_s: float) -> None:
        """Another commander from now on: the model's input holds the newest setpoint (the
        old commander's) until the new commander's first one, then fades into the new stream
        over ``model_ramp_s``.  The new stream gets a buffer of its own: interpolating across
        the two streams would put the step between them into the input's slope."""
        ramp = self.safety.model_ramp_s
        latest = self.buffer.latest()
        if ramp <= 0 or latest is None:
            self._handover = None
            return
        self._handover = [None, latest, ramp]  # its start: the new stream's first stamp
        self.buffer = SetpointBuffer(horizon_s=self.buffer.horizon_s)

    def _restart_model(self) -> None:
        """The rise has ended at neutral: the model starts at rest there, with no input."""
        self._stepper = ModelStepper(self.model, self.h_s)
        self._ramp, self._pending, self._handover = None, None, None
        self._tau = self._tau_target.copy()
        self._update_tau_flags()
        self.buffer.clear()
        trips, times = self.watchdog.trips, self.watchdog.trip_times_s
        self.watchdog = Watchdog(self.safety.watchdog)
        self.watchdog.trips, self.watchdog.trip_times_s = trips, times

    def set_safety(self, safety: SafetyConfig) -> None:
        """Use new safety limits; the output state (and the counters) carry over, so a
        tighter envelope is approached smoothly by the tracker."""
        old = getattr(self, "limiter", None)
        self.safety = safety
        self.envelope = Envelope(safety.envelope)
        self.limiter = Limiter(self.envelope, self.dt_s)
        self.guard = SetpointGuard(safety.guard, safety.envelope.limits,
                                   safety.envelope.platform) if old is None \
            else self._retarget_guard(safety)
        self.watchdog = Watchdog(safety.watchdog) if old is None else self._retarget_dog(safety)
        if old is not None:
            self.limiter.adopt(old)
        motion = getattr(self, "motion", None)
        if motion is not None:
            motion.cfg.check_inside(safety.envelope.limits)
            motion.limits = safety.envelope.limits

    def _retarget_guard(self, safety: SafetyConfig) -> SetpointGuard:
        self.guard.cfg = safety.guard
        self.guard.set_limits(safety.envelope.limits)
        return self.guard

    def _retarget_dog(self, safety: SafetyConfig) -> Watchdog:
        self.watchdog.cfg = safety.watchdog
        return self.watchdog

    # -- configuration --------------------------------------------------------------------
    def set_model(self, model: Model) -> None:
        """Switch model at run time without a jump: compatible block states are kept, the
        output is cross-faded from the old model to the new over ``safety.model_ramp_s`` and
        a changed delay is slewed at ``delay_slew``.  A change during a ramp waits for it."""
        if self._ramp is not None:
            self._pending = model
            return
        self.stats.model_changes += 1
        if self.safety.model_ramp_s > 0 and self._t0 is not None:
            new = copy.deepcopy(self._stepper)
            new.set_model(model)
            self._ramp = _ModelRamp(self._stepper, self.safety.model_ramp_s)
            self._stepper = new
        else:
            self._stepper.set_model(model)
        self._tau_target = model.delay_s()
        self._update_tau_flags()
        self.buffer.horizon_s = max(2.0, float(self._tau_target.max()) + 1.0)
        self.model = model

    # -- time -----------------------------------------------------------------------------
    def start(self, t0_s: float) -> None:
        """Put the first tick at ``t0_s``."""
        self._t0 = float(t0_s)
        self._k = 0

    @property
    def started(self) -> bool:
        return self._t0 is not None

    @property
    def model_time_s(self) -> float:
        """Stamp of the last computed tick (s)."""
        return self._last.t_s

    @property
    def next_tick_s(self) -> float:
        if self._t0 is None:
            raise ConfigError("emulator not started")
        return self._t0 + self._k * self.dt_s

    def push_setpoint(self, t_s: float, pose: np.ndarray, quat_norm: float = 1.0,
                      now_s: float | None = None) -> bool:
        """Add a setpoint (stamp in s, pose (6,)) through the :class:`SetpointGuard`.

        ``quat_norm`` is the norm of the message's quaternion; ``now_s`` its receive time
        (enables the future/stale stamp and burst checks).  Returns False when the setpoint
        was rejected (the reason is counted in ``guard.rejected``); a limited setpoint is
        pushed in its limited form and counted in ``guard.limited``.
        """
        if self.motion is not None and not self.motion.engaged:
            self.refuse("not_engaged")
            return False
        try:
            t = float(t_s)
        except (TypeError, ValueError):
            t = float("nan")
        res = self.guard.check(t, np.asarray(pose, dtype=float), quat_norm, now_s)
        if res.accepted:
            self.input_wait.input_arrived()
            if now_s is not None:
                self._arrived_s = now_s
        for tp, xp in res.points:
            self.buffer.push(tp, xp)
        if self._handover is not None and self._handover[0] is None and len(self.buffer):
            self._handover[0] = float(self.buffer._t[0])
        return res.accepted

    def refuse(self, reason: str) -> None:
        """Count a setpoint refused before the guard saw it (``rejected_<reason>``)."""
        self.guard.rejected[reason] = self.guard.rejected.get(reason, 0) + 1

    def advance_to(self, now_s: float) -> list[TickOutput]:
        """Compute every tick with stamp <= ``now_s`` whose input has arrived (or has been
        waited for ``max_input_wait_s``); returns them in order."""
        if self._t0 is None:
            self.start(now_s)
        due = math.floor((now_s - self._t0) / self.dt_s + 1e-9) - self._k + 1
        if due <= 0:
            return []
        if due * self.dt_s > self.max_catchup_s:
            # too far behind to catch up: go on from the newest grid point, the grid's phase
            # kept (a node's grid lies on its timer's calls, node_base.timer_call_s)
            self.stats.resyncs += 1
            self.start(self._t0 + (self._k + due - 1) * self.dt_s)
            due = 1
        due = min(due, self._ticks_with_input(now_s, due))
        if due > 1:
            self.stats.late_callbacks += 1
            self.stats.max_catchup_ticks = max(self.stats.max_catchup_ticks, due)
        first = self._t0 + self._k * self.dt_s
        self.stats.late_ticks += sum(1 for i in range(due)
                                     if now_s - (first + i * self.dt_s) > self.dt_s + 1e-9)
        return [self._tick() for _ in range(due)]

    def _ticks_with_input(self, now_s: float, due: int) -> int:
        """How many of the ``due`` ticks may run now: those whose input time is covered by
        the setpoints received, plus those that have waited ``max_input_wait_s``."""
        latest = self.buffer.latest_t_s
        tau_min = self._tau_min
        first = self._t0 + self._k * self.dt_s
        limit = self.input_wait.ready_until(
            now_s, -math.inf if latest is None else latest + tau_min)
        return max(0, min(due, math.floor((limit - first) / self.dt_s + 1e-9) + 1))

    def _tick(self) -> TickOutput:
        t_end = self._t0 + self._k * self.dt_s
        motion = self.motion
        if motion is not None and not motion.engaged:
            return self._motion_tick(t_end, motion)
        try:
            pos, vel, acc = self._model_tick(t_end)
        except (StewartError, ArithmeticError, ValueError, np.linalg.LinAlgError):
            pos = vel = acc = np.full(6, np.nan)
            self._recover_model()
        fade = self.watchdog.update(t_end - self._tau_min, self.buffer.latest_t_s)
        if self.watchdog.trips != self._trips_seen:
            self._note_trip()
        if fade:
            pos = vel = acc = self._zeros
        pos, vel, acc = self.limiter.step(pos, vel, acc, force_track=fade)
        if motion is not None:
            motion.follow(pos, vel, acc)
        self._k += 1
        self.stats.ticks += 1
        self._last = TickOutput(t_end, pos, vel, acc)
        return self._last

    def _note_trip(self) -> None:
        """What the watchdog's newest trip is read from: how long no setpoint had arrived
        when the tick that tripped ran (the commander silent, or its messages held up), and
        the longest the emulator itself had not run since the newest setpoint (its own
        stall)."""
        self._trips_seen = self.watchdog.trips
        # the tick runs inside the call input_wait has just seen (advance_to)
        now = self.input_wait.last_call_s
        silent = (now - self._arrived_s) if self._arrived_s is not None else math.nan
        self.trip_evidence = (self.trip_evidence + [
            (silent, self.input_wait.gap_since_input_s)])[-Watchdog.KEEP_TRIPS:]

    def _motion_tick(self, t_end: float, motion: MotionBase) -> TickOutput:
        """A tick outside the engaged state: the motion base's profile, through the limiter
        (which passes it unchanged: it stays inside the envelope by construction)."""
        pos, vel, acc = motion.step()
        pos, vel, acc = self.limiter.step(pos, vel, acc)
        if motion.engaged:
            self._restart_model()
        self._k += 1
        self.stats.ticks += 1
        self._last = TickOutput(t_end, pos, vel, acc)
        return self._last

    def _model_tick(self, t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        for i in range(self.substeps, 0, -1):
            t = t_end - (i - 1) * self.h_s
            if self._slewing:
                self._slew_tau()
            if self._tau_uniform:
                u, v, held = self.buffer.sample_scalar(t - self._tau0)
            else:
                u, v, held = self.buffer.sample_groups(
                    [t - tau for tau in self._group_taus], self._group_cols)
            if held:
                self.stats.underruns += 1
            if self._handover is not None:
                u, v = self._blend_input(t - self._tau_min, u, v)
            out = self._stepper.step(u, v, self._zeros)
            if self._ramp is not None:
                out = self._ramp.blend(self.h_s, out, u, v, self._zeros)
        if self._ramp is not None and self._ramp.done:
            self._ramp = None
            if self._pending is not None:
                pending, self._pending = self._pending, None
                self.set_model(pending)
        return out

    def _blend_input(self, t_in: float, u: np.ndarray, v: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """A handover's input: the old commander's last setpoint faded into the new stream
        (quintic weight over the ramp, from the input time the handover happened)."""
        t0, hold, ramp = self._handover
        if t0 is None or t_in <= t0:  # the new stream has not begun: the old input held
            return hold, self._zeros
        x = (t_in - t0) / ramp
        if x >= 1.0:
            self._handover = None
            return u, v
        w, dw, _ = smoothstep5(x)
        d = u - hold
        return hold + w * d, w * v + (dw / ramp) * d

    def _recover_model(self) -> None:
        """The model raised or diverged: count it and restart it at rest at the output."""
        self.stats.model_errors += 1
        self._ramp = None
        self._stepper = ModelStepper(self.model, self.h_s, pos0=self.limiter.state[0])

    def safety_stats(self) -> dict[str, float | int | str]:
        """Flat counters of the safety layer (limiter, guard, watchdog)."""
        ls, g, w = self.limiter.stats, self.guard, self.watchdog
        out: dict[str, float | int | str] = {
            "limited_ticks": ls.limited_ticks, "limit_engagements": ls.engagements,
            "limiting_now": int(self.limiter.tracking), "envelope_breaches": ls.breaches,
            "converging_ticks": ls.converging_ticks,
            "leg_check": "kinematics" if self.envelope.leg_check else "off",
            "setpoints_accepted": g.accepted,
            "watchdog_trips": w.trips, "watchdog_active": int(w.active),
            # setpoint time (s) at which each of the latest trips found the input missing
            "watchdog_trip_times_s": ",".join(f"{t:.3f}" for t in w.trip_times_s),
            # for each: no setpoint had arrived for (ms), the emulator's longest own gap since
            "watchdog_trip_silence_ms": ",".join(f"{1e3 * a:.0f}"
                                                 for a, _ in self.trip_evidence),
            "watchdog_trip_own_gap_ms": ",".join(f"{1e3 * b:.0f}"
                                                 for _, b in self.trip_evidence),
            "starved_s": round(w.starved_s, 4) if w.armed else 0.0,
            "model_errors": self.stats.model_errors, "model_ramping": int(self._ramp is not None)}
        out.update({f"limited_{k}": v for k, v in sorted(ls.by_reason.items())})
        out.update({f"breach_{k}": v for k, v in sorted(ls.breach_reasons.items())})
        out.update({f"rejected_{k}": v for k, v in g.rejected.items()})
        out.update({f"setpoint_{k}": v for k, v in g.limited.items()})
        return out

    def _slew_tau(self) -> None:
        step = self.delay_slew * self.h_s
        self._tau = self._tau + np.clip(self._tau_target - self._tau, -step, step)
        self._update_tau_flags()

    def _update_tau_flags(self) -> None:
        self._slewing = not np.array_equal(self._tau, self._tau_target)
        self._tau_uniform = bool(np.all(self._tau == self._tau[0]))
        self._tau0 = float(self._tau[0])
        self._tau_min = float(self._tau.min())
        self._group_taus, self._group_cols = tau_groups(self._tau)
