"""A structural mode with unity DC gain."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import LinearBlock, ParamSpec


class Resonance(LinearBlock):
    """``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` with ``wn = 2 pi freq_hz``, ``zeta = damping``."""

    effect = "resonance"
    summary = "unity-DC-gain second-order mode (structural or hydraulic resonance)"
    PARAMS = {
        "freq_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=1000.0, log=True, guess=6.0,
                             doc="natural frequency"),
        "damping": ParamSpec("-", lo=0.0, lo_open=True, hi=10.0, log=True, guess=0.3,
                             doc="damping ratio"),
    }

    def state_space(self):
        wn = 2 * np.pi * self.freq_hz
        a = np.array([[0.0, 1.0], [-wn * wn, -2 * self.damping * wn]])
        return a, np.array([0.0, wn * wn]), np.array([1.0, 0.0]), 0.0

    def transfer(self, s):
        wn = 2 * np.pi * self.freq_hz
        return wn * wn / (s * s + 2 * self.damping * wn * s + wn * wn)
