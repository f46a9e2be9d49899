"""Actuator velocity saturation."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.effects.jit import njit
from stewart_emulator.core.blocks import Block, BlockState, ParamSpec


@njit
def _rate_limit_column(pos, vel, acc, dt_s, max_rate):
    """One column of :class:`RateLimitState` steps: ``(pos, vel, acc)`` of the output."""
    n = pos.shape[0]
    y, v, a = np.empty(n), np.empty(n), np.empty(n)
    step = max_rate * dt_s
    yk, vk = pos[0], 0.0
    for i in range(n):
        d = pos[i] - yk
        dy = step if d > step else (-step if d < -step else d)
        v_new = dy / dt_s
        ak = (v_new - vk) / dt_s
        yk += dy
        vk = v_new
        free = abs(pos[i] - yk) < 1e-12
        y[i] = yk
        v[i] = vel[i] if free else v_new
        a[i] = acc[i] if free else ak
    return y, v, a


class RateLimitState(BlockState):
    def __init__(self, max_rate: float, dt_s: float, pos0: np.ndarray) -> None:
        self.max_step = max_rate * dt_s
        self.dt_s = dt_s
        self.y = pos0.astype(float).copy()
        self.v = np.zeros_like(self.y)

    def step(self, pos, vel, acc):
        dy = np.clip(pos - self.y, -self.max_step, self.max_step)
        v_new = dy / self.dt_s
        a = (v_new - self.v) / self.dt_s
        self.y = self.y + dy
        self.v = v_new
        free = np.abs(pos - self.y) < 1e-12
        # Where the limit is not active the input's own rates pass through unchanged.
        return self.y.copy(), np.where(free, vel, v_new), np.where(free, acc, a)

    def output(self):
        return self.y.copy()

    def adopt(self, other):
        if isinstance(other, RateLimitState) and other.y.shape == self.y.shape:
            self.y, self.v = other.y.copy(), other.v.copy()


class RateLimit(Block):
    """The output follows the input but never faster than ``max_rate`` (m/s or rad/s).

    Describing function for a sinusoid ``A sin(wt)``: linear while ``A w <= max_rate``; beyond,
    the output becomes a triangle-like wave whose fundamental is found numerically
    (:func:`rate_limit_df`).
    """

    effect = "rate_limit"
    linear = False
    summary = "actuator velocity saturation"
    PARAMS = {"max_rate": ParamSpec("m/s or rad/s", lo=0.0, lo_open=True, hi=100.0, log=True,
                                    guess=0.3, doc="largest output rate")}

    offer = "nonlinear"

    @classmethod
    def diagnosis_starts(cls, ctx):
        return {"max_rate": tuple(ctx.peak_speed * np.geomspace(0.05, 0.95, 25))}

    def evidence(self, ctx):
        return (f"gain drops at the fast lines and odd harmonics appear: output rate "
                f"saturates at {self.max_rate:.4g}")

    def new_state(self, dt_s, pos0):
        return RateLimitState(self.max_rate, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        """Batch run of :class:`RateLimitState`'s rule, per column (compiled)."""
        out = [np.empty(pos.shape) for _ in range(3)]
        for j in range(pos.shape[1]):
            y, v, a = _rate_limit_column(np.ascontiguousarray(pos[:, j], dtype=float),
                                         np.ascontiguousarray(vel[:, j], dtype=float),
                                         np.ascontiguousarray(acc[:, j], dtype=float),
                                         float(dt_s), float(self.max_rate))
            out[0][:, j], out[1][:, j], out[2][:, j] = y, v, a
        return tuple(out)

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        f = np.asarray(freq_hz, dtype=float)
        if amplitude is None:
            return np.ones_like(f, dtype=complex)
        amp = np.broadcast_to(np.asarray(amplitude, dtype=float), f.shape)
        return np.array([rate_limit_df(fi, ai, self.max_rate) for fi, ai in zip(f.ravel(), amp.ravel())]
                        ).reshape(f.shape)


def rate_limit_df(freq_hz: float, amplitude: float, max_rate: float, n: int = 2048) -> complex:
    """Describing function of a rate limiter for ``amplitude * sin(2 pi f t)`` (numerical:
    simulate to the periodic steady state and take the fundamental)."""
    w = 2 * np.pi * freq_hz
    if amplitude * w <= max_rate or amplitude == 0:
        return 1.0 + 0j
    t = np.arange(4 * n) / n / freq_hz
    u = amplitude * np.sin(w * t)
    y = np.empty_like(u)
    step = max_rate / (n * freq_hz)
    yk = 0.0
    for i, ui in enumerate(u):
        yk += min(max(ui - yk, -step), step)
        y[i] = yk
    last = y[-n:]
    ph = np.exp(-1j * w * t[-n:])
    c = 2 * np.mean(last * ph)
    return complex(c / (-1j * amplitude))
