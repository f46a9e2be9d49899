"""Sensor or processing low-pass of order 1 or 2."""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import LinearBlock, ParamSpec
from stewart_emulator.errors import ConfigError

BUTTERWORTH_DAMPING = 1.0 / np.sqrt(2.0)


class Lowpass(LinearBlock):
    """Order 1: ``wc / (s + wc)``.  Order 2: Butterworth ``wc^2 / (s^2 + sqrt(2) wc s + wc^2)``.
    Either is 3 dB down at ``fc_hz``."""

    effect = "lowpass"
    summary = "sensor or processing low-pass (order 1, or 2 = Butterworth)"
    PARAMS = {
        "fc_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=1000.0, log=True, guess=5.0,
                           doc="-3 dB cut-off"),
        "order": ParamSpec("-", lo=1, hi=2, integer=True, doc="1 or 2"),
    }
    DEFAULTS = {"order": 1}

    offer = "linear"
    CORNERS = ("fc_hz",)

    def evidence(self, ctx):
        return (f"extra roll-off and phase lag rising towards {self.fc_hz:.2f} Hz: an "
                f"unmodelled low-pass")

    def _validate(self) -> None:
        if self.order not in (1, 2):
            raise ConfigError("lowpass.order must be 1 or 2")

    def state_space(self):
        wc = 2 * np.pi * self.fc_hz
        if self.order == 1:
            return np.array([[-wc]]), np.array([wc]), np.array([1.0]), 0.0
        z = BUTTERWORTH_DAMPING
        a = np.array([[0.0, 1.0], [-wc * wc, -2 * z * wc]])
        return a, np.array([0.0, wc * wc]), np.array([1.0, 0.0]), 0.0

    def transfer(self, s):
        wc = 2 * np.pi * self.fc_hz
        if self.order == 1:
            return wc / (s + wc)
        return wc * wc / (s * s + 2 * BUTTERWORTH_DAMPING * wc * s + wc * wc)
