"""Rate-independent hysteresis (Dahl-type): a smooth loop of fixed width around the input."""

from __future__ import annotations

import math

import numpy as np

from stewart_emulator.core.effects.jit import njit
from stewart_emulator.core.blocks import Block, BlockState, ParamSpec

#: Input travel over which the loop state ``s`` turns over, as a fraction of ``width``.
TRANSITION_FRACTION = 0.05


def dahl_step(s: float, dx: float, transition: float) -> float:
    """Advance the loop state ``s`` in [-1, 1] by an input increment ``dx`` (exact solution of
    ``ds/dx = (sign(dx) - s) / transition`` over the increment)."""
    if dx == 0.0:
        return s
    target = 1.0 if dx > 0 else -1.0
    return target + (s - target) * math.exp(-abs(dx) / transition)


@njit
def _dahl_column(pos, transition):
    """:func:`dahl_step` over a column of input positions: the loop state per sample."""
    n = pos.shape[0]
    out = np.empty(n)
    s, xk = 0.0, pos[0]
    for i in range(n):
        dx = pos[i] - xk
        if dx != 0.0:
            target = 1.0 if dx > 0 else -1.0
            s = target + (s - target) * math.exp(-abs(dx) / transition)
        xk = pos[i]
        out[i] = s
    return out


class HysteresisState(BlockState):
    """State ``s`` per DOF; output ``x - (width/2) s``."""

    def __init__(self, width: float, dt_s: float, pos0: np.ndarray) -> None:
        self.half_width = 0.5 * width
        self.transition = max(TRANSITION_FRACTION * width, 1e-12)
        self.dt_s = dt_s
        self.x = np.asarray(pos0, dtype=float).copy()
        self.s = np.zeros_like(self.x)
        self.v = np.zeros_like(self.x)

    def step(self, pos, vel, acc):
        dx = pos - self.x
        target = np.sign(dx)
        decay = np.exp(-np.abs(dx) / self.transition)
        s_new = np.where(dx == 0, self.s, target + (self.s - target) * decay)
        v = vel - self.half_width * (s_new - self.s) / self.dt_s
        self.s = s_new
        self.x = pos.copy()
        a = (v - self.v) / self.dt_s
        self.v = v
        return self.output(), v, a

    def output(self):
        return self.x - self.half_width * self.s

    def adopt(self, other):
        if isinstance(other, HysteresisState) and other.s.shape == self.s.shape:
            self.x, self.s = other.x.copy(), other.s.copy()


class Hysteresis(Block):
    """``y = x - (width/2) s`` with a Dahl loop state ``s`` that turns to ``sign(dx)`` within a
    short input travel (``TRANSITION_FRACTION * width``): the output lags the input by half the
    loop width on every stroke, at any speed.  Unlike backlash the output never stops.

    Analytic describing function for ``A sin(wt)`` in the sharp-loop limit (``s = sign(dx)``)::

        N = 1 - j 2 width / (pi A)

    a phase lag and a gain slightly above one that shrink as ``1/A``; the numerical fallback
    (:func:`~stewart_emulator.core.effects.numeric_df.numeric_df`) covers small amplitudes.
    Output rates follow the loop: ``x' - (width/2) ds/dt`` with ``ds`` the loop state's change
    over the tick, small while the loop turns over after a reversal, the input's rate once it
    has (an IMU sees the loop through them); acceleration is the rate's change per tick.
    """

    effect = "hysteresis"
    linear = False
    summary = "rate-independent hysteresis loop (Dahl type)"
    PARAMS = {"width": ParamSpec("m or rad", lo=0.0, hi=1.0, guess=0.002,
                                 doc="loop width at large amplitude")}

    offer = "nonlinear"

    @classmethod
    def diagnosis_starts(cls, ctx):
        return {"width": tuple(ctx.amplitude * np.geomspace(0.01, 1.0, 25))}

    def evidence(self, ctx):
        return (f"a lag that shrinks with amplitude and slightly raised gain: hysteresis loop "
                f"of {self.width:.4g}")

    def new_state(self, dt_s, pos0):
        return HysteresisState(self.width, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        """Batch run of :class:`HysteresisState`'s rule, per column (compiled)."""
        h = 0.5 * self.width
        tr = max(TRANSITION_FRACTION * self.width, 1e-12)
        s_all = np.empty(pos.shape)
        for j in range(pos.shape[1]):
            s_all[:, j] = _dahl_column(np.ascontiguousarray(pos[:, j], dtype=float), tr)
        y = pos - h * s_all
        v = vel - h * np.diff(s_all, axis=0, prepend=s_all[:1]) / dt_s
        a = np.vstack([np.zeros((1, v.shape[1])), np.diff(v, axis=0) / dt_s])
        return y, v, a

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        f = np.asarray(freq_hz, dtype=float)
        if amplitude is None:
            return np.ones(f.shape, dtype=complex)
        amp = np.broadcast_to(np.asarray(amplitude, dtype=float), f.shape)
        return np.vectorize(lambda a: hysteresis_df(a, self.width), otypes=[complex])(amp)


def hysteresis_df(amplitude: float, width: float) -> complex:
    """Sharp-loop describing function ``1 - j 2 width / (pi A)`` (amplitude ``A`` > 0)."""
    if amplitude <= 0:
        return 1.0 + 0j
    return complex(1.0, -2.0 * width / (math.pi * amplitude))
