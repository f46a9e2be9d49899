"""Sample-and-hold (zero-order hold) of a slower stage in the signal path."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import Block, BlockState, ParamSpec


class SampleHoldState(BlockState):
    """Holds position, velocity and acceleration sampled at the instants of
    :func:`sample_instants` (input interpolated linearly within the tick)."""

    def __init__(self, period_s: float, dt_s: float, pos0: np.ndarray) -> None:
        self.period_s, self.dt_s = period_s, dt_s
        self.t_s = 0.0
        self.prev = None
        self.next_s = -0.5 * dt_s
        self.held = (pos0.copy(), np.zeros_like(pos0), np.zeros_like(pos0))

    def step(self, pos, vel, acc):
        now = (pos, vel, acc)
        while self.next_s <= self.t_s + 1e-12 * self.dt_s:
            if self.prev is None:
                self.held = tuple(x.copy() for x in now)
            else:
                w = (self.next_s - (self.t_s - self.dt_s)) / self.dt_s
                self.held = tuple(p + w * (x - p) for p, x in zip(self.prev, now))
            self.next_s += self.period_s
        self.prev = tuple(x.copy() for x in now)
        self.t_s += self.dt_s
        return tuple(h.copy() for h in self.held)

    def output(self):
        return self.held[0].copy()

    def adopt(self, other):
        if isinstance(other, SampleHoldState) and other.held[0].shape == self.held[0].shape:
            self.held, self.t_s, self.next_s = other.held, other.t_s, other.next_s
            self.prev = other.prev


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

    offer = "linear"
    offline_signature = True
    chain_position = "input"

    def evidence(self, ctx):
        return (f"sinc-shaped droop with half a period of lag: a sample-and-hold every "
                f"{1e3 * self.period_s:.1f} ms")

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        f = np.asarray(freq_hz, dtype=float)
        return np.sinc(f * self.period_s) * np.exp(-1j * np.pi * f * self.period_s)

    def new_state(self, dt_s, pos0):
        return SampleHoldState(self.period_s, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        n = pos.shape[0]
        t = np.arange(n) * dt_s
        s_t = sample_instants(n, dt_s, self.period_s)
        return tuple(np.stack([np.interp(s_t, t, x[:, j]) for j in range(x.shape[1])], axis=1)
                     for x in (pos, vel, acc))


def sample_instants(n: int, dt_s: float, period_s: float) -> np.ndarray:
    """Instant (s, from the first tick) whose input each of ``n`` ticks holds.

    Samples are taken at ``m * period_s - dt_s / 2``: offset by half a tick, the ages of the
    held values seen at the ticks spread evenly over ``(0, period_s)``, so the sampled output
    has the continuous hold's response ``sinc(f T) e^(-j pi f T)`` for any ``dt_s``, whether
    or not the period is a whole number of ticks.  The input is interpolated linearly.
    """
    t = np.arange(n) * dt_s
    m = np.floor((t + 0.5 * dt_s) / period_s + 1e-12)
    return np.maximum(m * period_s - 0.5 * dt_s, 0.0)
