"""The manufacturer's platform filter of the MPI Stewart platform (paper Eq. 1)."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import LinearBlock, ParamSpec


class PlatformFilter(LinearBlock):
    """``H(s) = 1 / (1 + s / (2 pi fb))**2``: a critically damped double pole at ``fb_hz``."""

    effect = "platform_filter"
    summary = "critically damped second-order low-pass of the MPI platform, Eq. 1"
    PARAMS = {"fb_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=1000.0, log=True, guess=5.0,
                                 doc="break frequency")}

    offer = "linear"
    CORNERS = ("fb_hz",)

    def evidence(self, ctx):
        return f"magnitude and phase roll off like a double pole at {self.fb_hz:.2f} Hz"

    def state_space(self):
        wb = 2 * np.pi * self.fb_hz
        a = np.array([[0.0, 1.0], [-wb * wb, -2.0 * wb]])
        b = np.array([0.0, wb * wb])
        return a, b, np.array([1.0, 0.0]), 0.0

    def transfer(self, s):
        return 1.0 / (1.0 + s / (2 * np.pi * self.fb_hz)) ** 2
