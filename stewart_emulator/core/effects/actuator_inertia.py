"""Actuator inertia: leg mass added to a PD-servoed platform lowers its mode."""

from __future__ import annotations

import math

import numpy as np

from stewart_emulator.core.blocks import LinearBlock, ParamSpec


class ActuatorInertia(LinearBlock):
    """A PD position servo ``(2 zeta wn s + wn^2) / ((1 + mu) s^2 + 2 zeta wn s + wn^2)``.

    ``wn = 2 pi freq_hz`` and ``zeta = damping`` describe the servo with the cabin mass alone;
    ``mu = mass_ratio`` is the actuators' moving mass over the cabin's.  The mode moves down to
    ``freq_hz / sqrt(1 + mu)`` with damping ``zeta / sqrt(1 + mu)``; the PD zero keeps the
    roll-off at one order (unlike ``resonance``).  Unity DC gain.
    """

    effect = "actuator_inertia"
    summary = "added actuator mass lowering a PD-servo mode"
    PARAMS = {
        "freq_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=200.0, log=True, guess=8.0,
                             doc="servo mode without actuator mass"),
        "damping": ParamSpec("-", lo=0.0, lo_open=True, hi=10.0, log=True, guess=0.5,
                             doc="servo damping ratio without actuator mass"),
        "mass_ratio": ParamSpec("-", lo=0.0, hi=100.0, guess=0.3,
                                doc="actuator moving mass over cabin mass"),
    }

    offer = "linear"
    CORNERS = ("freq_hz",)

    @classmethod
    def diagnosis_starts(cls, ctx):
        return {"freq_hz": (5.0, 10.0), "damping": (0.5,), "mass_ratio": (0.3, 1.0)}

    def evidence(self, ctx):
        low = self.freq_hz / math.sqrt(1 + self.mass_ratio)
        return (f"a mode lowered to {low:.2f} Hz with first-order roll-off: actuator mass "
                f"ratio {self.mass_ratio:.2f} on a {self.freq_hz:.2f} Hz servo")

    def lowered_mode_hz(self) -> float:
        """Natural frequency of the loaded servo (Hz)."""
        return self.freq_hz / math.sqrt(1.0 + self.mass_ratio)

    def state_space(self):
        wn = 2 * np.pi * self.freq_hz
        m = 1.0 + self.mass_ratio
        k, c = wn * wn / m, 2 * self.damping * wn / m
        # Controllable canonical form of (c s + k) / (s^2 + c s + k).
        a = np.array([[0.0, 1.0], [-k, -c]])
        return a, np.array([0.0, 1.0]), np.array([k, c]), 0.0

    def transfer(self, s):
        wn = 2 * np.pi * self.freq_hz
        num = 2 * self.damping * wn * s + wn * wn
        return num / ((1.0 + self.mass_ratio) * s * s + num)
