"""Pure transport delay ``exp(-tau s)``."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import DelayLike, ParamSpec


class Delay(DelayLike):
    """``e^(-tau s)``.  In a chain every delay is pulled to the input (a delay commutes with
    every time-invariant block) and realised by interpolating the input at ``t - tau``, so a
    delay that is not a whole number of ticks is exact, never rounded."""

    effect = "delay"
    summary = "pure transport delay"
    PARAMS = {"tau_s": ParamSpec("s", lo=0.0, hi=10.0, guess=0.02, doc="delay")}

    offer = "linear"

    def evidence(self, ctx):
        extra = self.tau_s - (ctx.old.tau_s if ctx.old is not None else 0.0)
        return (f"phase lag grows linearly with frequency: {1e3 * extra:+.1f} ms of "
                f"unmodelled delay")

    @property
    def delay_s(self) -> float:
        return self.tau_s

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        return np.exp(-2j * np.pi * np.asarray(freq_hz, dtype=float) * self.tau_s)
