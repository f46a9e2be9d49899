"""Washout high-pass (motion-cueing style) of order 1 or 2."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import LinearBlock, ParamSpec
from stewart_emulator.errors import ConfigError

BUTTERWORTH_DAMPING = 1.0 / np.sqrt(2.0)


class Washout(LinearBlock):
    """Order 1: ``s / (s + wc)``; order 2: Butterworth ``s^2 / (s^2 + sqrt(2) wc s + wc^2)``,
    ``wc = 2 pi fc_hz``.  Either is 3 dB down at ``fc_hz`` and has zero DC gain."""

    effect = "washout"
    summary = "washout high-pass (order 1, or 2 = Butterworth)"
    PARAMS = {
        "fc_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=100.0, log=True, guess=0.1,
                           doc="-3 dB cut-off"),
        "order": ParamSpec("-", lo=1, hi=2, integer=True, doc="1 or 2"),
    }
    DEFAULTS = {"order": 1}

    offer = "linear"
    CORNERS = ("fc_hz",)

    def evidence(self, ctx):
        return (f"low lines attenuated with phase lead, fading above {self.fc_hz:.3f} Hz: "
                f"a washout high-pass")

    def _validate(self) -> None:
        if self.order not in (1, 2):
            raise ConfigError("washout.order must be 1 or 2")

    def state_space(self):
        # H = 1 - G with G the complementary low-pass; states are those of G.
        wc = 2 * np.pi * self.fc_hz
        if self.order == 1:
            return np.array([[-wc]]), np.array([wc]), np.array([-1.0]), 1.0
        z = BUTTERWORTH_DAMPING
        a = np.array([[0.0, 1.0], [-wc * wc, -2 * z * wc]])
        return a, np.array([0.0, 1.0]), np.array([-wc * wc, -2 * z * wc]), 1.0

    def transfer(self, s):
        wc = 2 * np.pi * self.fc_hz
        if self.order == 1:
            return s / (s + wc)
        return s * s / (s * s + 2 * BUTTERWORTH_DAMPING * wc * s + wc * wc)

    def dc_gain(self) -> float:
        return 0.0
