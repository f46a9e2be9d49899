"""The motion base's operator states: parked, engaging, engaged, parking, emergency stop.

A motion base rests *settled* (actuators retracted) when it is off, rises to *neutral* when it
is engaged, follows its commander while engaged, goes back to settled when it is parked, and
on an emergency stop brakes to rest from wherever it is and then settles, refusing to engage
again until the stop is reset.  :class:`MotionBase` is that machine, pure and driven by ticks
(the emulator's, ``core/emulator.py``); it makes the output of every state but *engaged*
(where the model's output is used), always rest to rest or braking, inside the per-DOF
limits it is given (Table 1 of the emulated platform intersected with the host's):

- **rise / lower** (engage, park, the settle after a stop): a quintic rest-to-rest profile
  ``p0 + d s(t/T)``, ``s = 10 x^3 - 15 x^4 + 6 x^5``, peak speed ``1.875 |d| / T`` and peak
  acceleration ``5.7735 |d| / T^2``; ``T`` is the least time that keeps every DOF within
  ``speed_frac`` of its speed limit and ``acc_frac`` of its acceleration limit.
- **brake** (park or stop from a moving pose): every DOF decelerates at a constant rate so
  that all stop together along the path's tangent, the DOF that needs longest at
  ``brake_frac`` (park) or ``estop_frac`` (emergency stop) of its acceleration limit.

States (``state``): ``unconfigured``, ``parked``, ``engaging``, ``engaged``, ``parking``,
``estop`` (its ``phase``: ``braking``, ``settling``, ``latched``).  A request that is not
valid from the state it finds raises :class:`Refused` with the reason, and changes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stewart_emulator.core.safety.limits import AxisLimits
from stewart_emulator.errors import ConfigError, StewartError

STATES = ("unconfigured", "parked", "engaging", "engaged", "parking", "estop")
#: Quintic rest-to-rest profile: peak of s' and of |s''| over x in [0, 1].
QUINTIC_PEAK_VEL = 1.875
QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)


class Refused(StewartError):
    """A request not valid in the motion base's state (the message says why)."""


@dataclass(frozen=True)
class MotionBaseConfig:
    """How the motion base moves between its states.

    Attributes
    ----------
    settled : the settled pose relative to neutral (6,) (m, rad): actuators retracted.  The
        default is 0.22 m below neutral: the emulated platform's legs 0.19 m in (of a
        0.225 m half stroke), inside the envelope's heave range (-0.25 m).
    speed_frac, acc_frac : part of each DOF's speed and acceleration limit a rise or a
        lowering may use.
    brake_frac : part of the acceleration limit a park's braking uses.
    estop_frac : part of the acceleration limit an emergency stop's braking uses.
    """

    settled: tuple[float, ...] = (0.0, 0.0, -0.22, 0.0, 0.0, 0.0)
    speed_frac: float = 0.5
    acc_frac: float = 0.5
    brake_frac: float = 0.5
    estop_frac: float = 0.9

    def __post_init__(self) -> None:
        s = np.asarray(self.settled, dtype=float)
        if s.shape != (6,) or not np.all(np.isfinite(s)):
            raise ConfigError(f"settled pose needs six finite values, got {list(self.settled)}")
        for name in ("speed_frac", "acc_frac", "brake_frac", "estop_frac"):
            v = float(getattr(self, name))
            if not 0.0 < v <= 1.0:
                raise ConfigError(f"{name} must be in (0, 1], got {v}")

    def check_inside(self, limits: AxisLimits) -> None:
        """Raises ConfigError when the settled pose lies outside ``limits``."""
        s = np.asarray(self.settled, dtype=float)
        lo, hi = np.asarray(limits.pos_lo), np.asarray(limits.pos_hi)
        bad = [i for i in range(6) if not lo[i] < s[i] < hi[i]]
        if bad:
            raise ConfigError(f"settled pose {s.tolist()} outside the envelope in DOF {bad[0]} "
                              f"({lo[bad[0]]:g} .. {hi[bad[0]]:g})")


def rest_to_rest_time(d: np.ndarray, limits: AxisLimits, speed_frac: float,
                      acc_frac: float) -> float:
    """Least duration (s) of a quintic move by ``d`` (6,) within the fractions of ``limits``."""
    d = np.abs(np.asarray(d, dtype=float))
    if not np.any(d > 0):
        return 0.0
    t_v = QUINTIC_PEAK_VEL * d / (speed_frac * np.asarray(limits.vel_max))
    t_a = np.sqrt(QUINTIC_PEAK_ACC * d / (acc_frac * np.asarray(limits.acc_max)))
    return float(max(np.max(t_v), np.max(t_a)))


class _Quintic:
    def __init__(self, p0: np.ndarray, p1: np.ndarray, duration_s: float) -> None:
        self.p0, self.d, self.T = p0.copy(), p1 - p0, max(duration_s, 1e-9)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        x = min(max(t / self.T, 0.0), 1.0)
        s = x**3 * (10 - 15 * x + 6 * x * x)
        ds = 30 * x * x * (1 - x) ** 2 / self.T
        dds = 60 * x * (1 - x) * (1 - 2 * x) / self.T**2
        return self.p0 + self.d * s, self.d * ds, self.d * dds, x >= 1.0


class _Brake:
    """Constant deceleration of every DOF, all stopping together at ``T``."""

    def __init__(self, p0: np.ndarray, v0: np.ndarray, limits: AxisLimits, frac: float) -> None:
        a_max = frac * np.asarray(limits.acc_max)
        self.T = float(np.max(np.abs(v0) / a_max)) if np.any(v0 != 0) else 0.0
        self.p0, self.v0 = p0.copy(), v0.copy()
        self.a = -v0 / self.T if self.T > 0 else np.zeros(6)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        t = min(max(t, 0.0), self.T)
        done = t >= self.T
        return (self.p0 + self.v0 * t + 0.5 * self.a * t * t, self.v0 + self.a * t,
                np.zeros(6) if done else self.a.copy(), done)


class MotionBase:
    """The operator's state machine and the output of its moving states.

    Parameters
    ----------
    limits : per-DOF limits the profiles keep to (the envelope's).
    dt_s : tick interval (s).
    cfg : the settled pose and the fractions of the limits each kind of move uses.
    """

    def __init__(self, limits: AxisLimits, dt_s: float,
                 cfg: MotionBaseConfig = MotionBaseConfig()) -> None:
        cfg.check_inside(limits)
        self.limits, self.dt_s, self.cfg = limits, float(dt_s), cfg
        self.settled = np.asarray(cfg.settled, dtype=float)
        self.state = "unconfigured"
        self.phase = ""
        self.latched = False
        self.estop_reason = ""
        self._move = None  # the profile being followed (_Quintic or _Brake)
        self._after: list = []  # what follows the move: ("lower",) or ("state", name)
        self._t = 0.0
        self._p, self._v, self._a = self.settled.copy(), np.zeros(6), np.zeros(6)
        #: what the moves did: per state, its duration (s) and peak |v|, |a| per DOF
        self.log: list[dict] = []
        self._peak_v = np.zeros(6)
        self._peak_a = np.zeros(6)
        self._t_state = 0.0
        self.transitions = 0

    # -- requests -------------------------------------------------------------------------
    @property
    def engaged(self) -> bool:
        return self.state == "engaged"

    @property
    def at_rest(self) -> bool:
        return self._move is None

    def describe(self) -> str:
        """``engaged``, ``estop: braking``, ..."""
        return f"{self.state}: {self.phase}" if self.phase else self.state

    def configure(self) -> None:
        if self.state != "unconfigured":
            raise Refused(f"configure: already configured ({self.describe()})")
        self._enter("parked")

    def cleanup(self) -> None:
        if self.state != "parked" or not self.at_rest:
            raise Refused(f"cleanup needs the platform parked and at rest ({self.describe()})")
        self._enter("unconfigured")

    def engage(self) -> None:
        """From parked at rest: rise from settled to neutral, then follow the commander."""
        if self.latched:
            raise Refused("engage refused: the emergency stop is latched"
                          + (f" ({self.estop_reason})" if self.estop_reason else "")
                          + "; reset it first")
        if self.state != "parked":
            raise Refused(f"engage needs the platform parked ({self.describe()})")
        if not self.at_rest:
            raise Refused(f"engage refused: the platform is still moving ({self.describe()})")
        self._enter("engaging")
        self._start_move(_Quintic(self._p, np.zeros(6), self._rise_time(-self._p)),
                         [("state", "engaged")])

    def park(self, p: np.ndarray | None = None, v: np.ndarray | None = None) -> None:
        """From engaging or engaged: brake from the output ``(p, v)`` (the motion's own when
        not given), then lower to settled."""
        if self.state not in ("engaging", "engaged"):
            raise Refused(f"park needs the platform engaging or engaged ({self.describe()})")
        p, v = self._from(p, v)
        self._enter("parking")
        self._brake_then_lower(p, v, self.cfg.brake_frac, "parked")

    def estop(self, p: np.ndarray | None = None, v: np.ndarray | None = None,
              reason: str = "") -> bool:
        """From any state: brake to rest within ``estop_frac`` of the acceleration limits,
        then lower to settled, and latch.  Returns False when already stopping or latched
        (nothing changes: a second press)."""
        if self.state == "estop":
            return False
        p, v = self._from(p, v)
        self.latched = True
        self.estop_reason = reason
        if self.state == "unconfigured":  # nothing moves: already settled
            self._enter("estop", "latched")
            return True
        self._enter("estop", "braking")
        self._brake_then_lower(p, v, self.cfg.estop_frac, "estop", phase="latched")
        return True

    def reset(self) -> None:
        """Clear a latched emergency stop once the platform is settled and at rest: parked."""
        if not self.latched:
            raise Refused("reset: no emergency stop is latched")
        if self.state == "estop" and not (self.phase == "latched" and self.at_rest):
            raise Refused(f"reset refused: the platform is still moving ({self.describe()})")
        self.latched = False
        self.estop_reason = ""
        self._enter("parked")

    # -- ticks ----------------------------------------------------------------------------
    def step(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The output of one tick in every state but engaged (position, velocity,
        acceleration (6,) each)."""
        if self._move is not None:
            self._t += self.dt_s
            p, v, a, done = self._move.at(self._t)
            self._p, self._v, self._a = p, v, a
            if done:
                self._next()
        else:
            self._v, self._a = np.zeros(6), np.zeros(6)
        self._peak_v = np.maximum(self._peak_v, np.abs(self._v))
        self._peak_a = np.maximum(self._peak_a, np.abs(self._a))
        self._t_state += self.dt_s
        return self._p.copy(), self._v.copy(), self._a.copy()

    def follow(self, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """Engaged: the output the model made this tick (where a park or a stop starts)."""
        self._p, self._v, self._a = p, v, a
        self._t_state += self.dt_s

    # -- internals ------------------------------------------------------------------------
    def _from(self, p, v) -> tuple[np.ndarray, np.ndarray]:
        return (self._p.copy() if p is None else np.asarray(p, dtype=float).copy(),
                self._v.copy() if v is None else np.asarray(v, dtype=float).copy())

    def _rise_time(self, d: np.ndarray) -> float:
        return rest_to_rest_time(d, self.limits, self.cfg.speed_frac, self.cfg.acc_frac)

    def _brake_then_lower(self, p, v, frac: float, state: str, phase: str = "") -> None:
        self._p, self._v = p, v
        self._start_move(_Brake(p, v, self.limits, frac), [("lower", state, phase)])

    def _start_move(self, move, after: list) -> None:
        self._move, self._after, self._t = move, after, 0.0

    def _next(self) -> None:
        """The move is done: what follows it."""
        self._move = None
        self._v, self._a = np.zeros(6), np.zeros(6)
        while self._after:
            kind, *rest = self._after.pop(0)
            if kind == "state":
                self._enter(*rest)
            elif kind == "lower":
                state, phase = rest
                if self.state == "estop":
                    self._enter("estop", "settling")
                T = self._rise_time(self.settled - self._p)
                if T > 0:
                    self._start_move(_Quintic(self._p, self.settled, T),
                                     [("state", state, phase)])
                    return
                self._enter(state, phase)

    def _enter(self, state: str, phase: str = "") -> None:
        """Go to ``state`` (and its ``phase``), closing the log entry of the one left: how
        long it lasted and the peak speed and acceleration per DOF its output reached
        (None while engaged: the model's output, not a profile)."""
        if self.log or self._t_state:
            moving = self.state != "engaged"
            self.log.append({"state": self.describe(), "duration_s": round(self._t_state, 4),
                             "peak_vel": self._peak_v.tolist() if moving else None,
                             "peak_acc": self._peak_a.tolist() if moving else None})
            self.log = self.log[-32:]
        self.state, self.phase = state, phase
        self._t_state = 0.0
        self._peak_v, self._peak_a = np.zeros(6), np.zeros(6)
        self.transitions += 1
