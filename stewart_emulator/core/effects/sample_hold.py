"""Sample-and-hold (zero-order hold) of a slower stage in the signal path."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import Block, BlockState, ParamSpec


class SampleHoldState(BlockState):
    """Holds position, velocity and acceleration sampled every ``period_s``."""

    def __init__(self, period_s: float, dt_s: float, pos0: np.ndarray) -> None:
        self.period_s = period_s
        self.dt_s = dt_s
        self.t_s = 0.0
        self.next_s = 0.0
        self.held = (pos0.copy(), np.zeros_like(pos0), np.zeros_like(pos0))

    def step(self, pos, vel, acc):
        if self.t_s >= self.next_s - 1e-9 * self.period_s:
            self.held = (pos.copy(), vel.copy(), acc.copy())
            self.next_s = (np.floor(self.t_s / self.period_s + 1e-9) + 1.0) * self.period_s
        self.t_s += self.dt_s
        return tuple(h.copy() for h in self.held)

    def output(self):
        return self.held[0].copy()

    def adopt(self, other):
        if isinstance(other, SampleHoldState) and other.held[0].shape == self.held[0].shape:
            self.held, self.t_s, self.next_s = other.held, other.t_s, other.next_s


class SampleHold(Block):
    """Samples its input every ``period_s`` and holds it (zero-order hold).

    Frequency response of the hold: ``(1 - e^(-sT)) / (sT) = sinc(f T) e^(-j pi f T)``, a
    magnitude droop plus half a period of delay.  The block is periodically time-varying, so
    the response holds for lines well below the Nyquist frequency ``1 / (2 T)``.
    """

    effect = "sample_hold"
    linear = True
    summary = "sample-and-hold (ZOH: sinc droop and half-period delay)"
    PARAMS = {"period_s": ParamSpec("s", lo=0.0, lo_open=True, hi=1.0, log=True, guess=0.02,
                                    doc="sample period")}

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        f = np.asarray(freq_hz, dtype=float)
        return np.sinc(f * self.period_s) * np.exp(-1j * np.pi * f * self.period_s)

    def new_state(self, dt_s, pos0):
        return SampleHoldState(self.period_s, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        idx = hold_indices(pos.shape[0], dt_s, self.period_s)
        return pos[idx], vel[idx], acc[idx]


def hold_indices(n: int, dt_s: float, period_s: float) -> np.ndarray:
    """Index of the sample each of ``n`` ticks holds: the first tick at or after the latest
    multiple of ``period_s`` (same rule as :class:`SampleHoldState`)."""
    t = np.arange(n) * dt_s
    bins = np.floor(t / period_s + 1e-9).astype(int)
    first = np.r_[True, bins[1:] != bins[:-1]]
    return np.maximum.accumulate(np.where(first, np.arange(n), 0))
