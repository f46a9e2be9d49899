"""Backlash (mechanical play): the play operator."""

from __future__ import annotations

import math

import numpy as np

from stewart_emulator.core.effects.jit import njit
from stewart_emulator.core.blocks import Block, BlockState, ParamSpec


def play_step(y: float, x: float, half_width: float) -> float:
    """One step of the play operator: ``y`` moves only when ``x`` leaves ``y +- half_width``."""
    if x - y > half_width:
        return x - half_width
    if y - x > half_width:
        return x + half_width
    return y


@njit
def _play_column(pos, vel, half_width):
    """:func:`play_step` over a column: output position, and rate (the input's while engaged,
    zero inside the gap)."""
    n = pos.shape[0]
    y, v = np.empty(n), np.empty(n)
    yk = pos[0]
    for i in range(n):
        x = pos[i]
        if x - yk > half_width:
            y_new = x - half_width
        elif yk - x > half_width:
            y_new = x + half_width
        else:
            y_new = yk
        v[i] = vel[i] if y_new != yk else 0.0
        yk = y_new
        y[i] = yk
    return y, v


class BacklashState(BlockState):
    """Output follows the input only after the play is taken up; the rate is the input's
    while engaged and zero inside the gap; the acceleration is the rate's change per tick (so
    an IMU sees the knock of every engagement)."""

    def __init__(self, half_width: float, dt_s: float, pos0: np.ndarray) -> None:
        self.half_width, self.dt_s = half_width, dt_s
        self.y = np.asarray(pos0, dtype=float).copy()
        self.v = np.zeros_like(self.y)

    def step(self, pos, vel, acc):
        y_new = np.clip(self.y, pos - self.half_width, pos + self.half_width)
        engaged = y_new != self.y
        self.y = y_new
        v = np.where(engaged, vel, 0.0)
        a = (v - self.v) / self.dt_s
        self.v = v
        return self.y.copy(), v, a

    def output(self):
        return self.y.copy()

    def adopt(self, other):
        if isinstance(other, BacklashState) and other.y.shape == self.y.shape:
            self.y = other.y.copy()


class Backlash(Block):
    """Play of total width ``width`` (m or rad) between input and output.

    Analytic describing function (Slotine & Li, 5.3) for ``A sin(wt)``, ``beta = width/(2A)``::

        N = [pi/2 + asin(1 - 2 beta) + 2 (1 - 2 beta) sqrt(beta (1 - beta))] / pi
            - j 4 beta (1 - beta) / pi          (0 for A <= width / 2)

    It depends on the amplitude only, not on frequency.
    """

    effect = "backlash"
    linear = False
    summary = "backlash / mechanical play"
    PARAMS = {"width": ParamSpec("m or rad", lo=0.0, hi=1.0, guess=0.002,
                                 doc="total width of the play")}

    offer = "nonlinear"

    @classmethod
    def diagnosis_starts(cls, ctx):
        return {"width": tuple(ctx.amplitude * np.geomspace(0.01, 1.0, 25))}

    def evidence(self, ctx):
        return (f"amplitude-dependent gain loss and lag with flat-topped odd harmonics: play "
                f"of {self.width:.4g}")

    def new_state(self, dt_s, pos0):
        return BacklashState(0.5 * self.width, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        """Batch run of :class:`BacklashState`'s rule, per column (compiled)."""
        y, v = np.empty(pos.shape), np.empty(pos.shape)
        for j in range(pos.shape[1]):
            y[:, j], v[:, j] = _play_column(np.ascontiguousarray(pos[:, j], dtype=float),
                                            np.ascontiguousarray(vel[:, j], dtype=float),
                                            0.5 * float(self.width))
        return y, v, np.diff(v, axis=0, prepend=np.zeros((1, v.shape[1]))) / dt_s

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        f = np.asarray(freq_hz, dtype=float)
        if amplitude is None:
            return np.ones(f.shape, dtype=complex)
        amp = np.broadcast_to(np.asarray(amplitude, dtype=float), f.shape)
        return np.vectorize(lambda a: backlash_df(a, self.width), otypes=[complex])(amp)


def backlash_df(amplitude: float, width: float) -> complex:
    """Analytic describing function of a play of total ``width`` at input ``amplitude``."""
    if width <= 0:
        return 1.0 + 0j
    beta = 0.5 * width / amplitude if amplitude > 0 else math.inf
    if beta >= 1.0:
        return 0j
    re = (math.pi / 2 + math.asin(1 - 2 * beta)
          + 2 * (1 - 2 * beta) * math.sqrt(beta * (1 - beta))) / math.pi
    return complex(re, -4 * beta * (1 - beta) / math.pi)
