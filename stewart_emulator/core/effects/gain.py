"""Static gain: a scale or calibration error."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import LinearBlock, ParamSpec


class Gain(LinearBlock):
    """``H(s) = k``."""

    effect = "gain"
    summary = "static gain (scale or calibration error)"
    PARAMS = {"k": ParamSpec("-", lo=-100.0, hi=100.0, guess=1.0, doc="gain")}

    offer = "linear"

    def evidence(self, ctx):
        return (f"magnitude off by a constant factor {self.k:.3f} at every line, phase "
                f"unchanged")

    def state_space(self):
        return np.zeros((0, 0)), np.zeros(0), np.zeros(0), self.k

    def transfer(self, s):
        return self.k * np.ones_like(np.asarray(s, dtype=complex))

    def dc_gain(self) -> float:
        return self.k
