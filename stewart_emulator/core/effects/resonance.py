"""A structural mode with unity DC gain."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import LinearBlock, ParamSpec


#: A second-order mode damped more than this has no magnitude peak.
PEAK_DAMPING = 1.0 / np.sqrt(2.0)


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

    offer = "linear"
    #: a structure has more than one mode: a chain with one (the SRS preset's 14 Hz) may
    #: still miss another
    repeatable = True
    CORNERS = ("freq_hz",)

    @classmethod
    def diagnosis_starts(cls, ctx):
        return {"freq_hz": (3.0, 6.0, 10.0), "damping": (0.15, 0.5)}

    @classmethod
    def diagnosis_bounds(cls, ctx):
        return {**super().diagnosis_bounds(ctx), "damping": (0.01, PEAK_DAMPING)}

    def plausible(self, ctx):
        """In band, and damped lightly enough to have a magnitude peak (a mode above 1/sqrt(2)
        damping is a low-pass)."""
        return super().plausible(ctx) and self.damping < PEAK_DAMPING

    def evidence(self, ctx):
        return (f"magnitude peak and extra phase drop near {self.freq_hz:.2f} Hz "
                f"(damping {self.damping:.2f})")

    def state_space(self):
        wn = 2 * np.pi * self.freq_hz
        a = np.array([[0.0, 1.0], [-wn * wn, -2 * self.damping * wn]])
        return a, np.array([0.0, wn * wn]), np.array([1.0, 0.0]), 0.0

    def transfer(self, s):
        wn = 2 * np.pi * self.freq_hz
        return wn * wn / (s * s + 2 * self.damping * wn * s + wn * wn)
