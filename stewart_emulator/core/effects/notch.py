"""A bounded inverse of a second-order mode: zeros on the mode, poles at a higher frequency.

``N(s) = (wp / wz)^2 (s^2 + 2 zeta_z wz s + wz^2) / (s^2 + 2 zeta_p wp s + wp^2)`` with
``wz = 2 pi freq_hz``, ``zeta_z = damping`` (the mode to cancel) and ``wp = 2 pi pole_freq_hz``,
``zeta_p = pole_damping`` (the well damped replacement).  Unity DC gain; the gain tends to
``(wp / wz)^2`` at high frequency, which bounds it (``compensate`` keeps it <= +6 dB).  Stable
and causal for ``pole_damping > 0``; placed after a strictly proper block (the platform filter)
its acceleration output is exact.

It is a compensator, not a physical effect of a platform: :class:`Notch` is a plain
:class:`~stewart_emulator.core.blocks.Block` (no ``state_space`` attribute on the class), so the
diagnosis does not offer it as a missing effect; its realisation is :class:`NotchSection`.
"""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import Block, LinearBlock, ParamSpec

_PARAMS = {
    "freq_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=1000.0, log=True, guess=12.0,
                         doc="natural frequency of the zeros (the mode cancelled)"),
    "damping": ParamSpec("-", lo=0.0, hi=10.0, guess=0.2,
                         doc="damping ratio of the zeros (the mode's damping)"),
    "pole_freq_hz": ParamSpec("Hz", lo=0.0, lo_open=True, hi=1000.0, log=True, guess=17.0,
                              doc="natural frequency of the poles"),
    "pole_damping": ParamSpec("-", lo=0.0, lo_open=True, hi=10.0, guess=0.7,
                              doc="damping ratio of the poles (> 0: stable)"),
}


class NotchSection(LinearBlock):
    """The linear realisation of :class:`Notch` (same parameters; not registered).

    State: the output ``z`` of the unity-DC pole pair ``wp^2 / (s^2 + 2 zeta_p wp s + wp^2)``
    and its rate; ``y = D u + (1 - D) z + c1 z'`` with ``D = (wp / wz)^2`` and
    ``c1 = D (2 zeta_z wz - 2 zeta_p wp) / wp^2``.
    """

    effect = "notch"
    PARAMS = _PARAMS

    def _coefficients(self) -> tuple[float, float, float, float, float]:
        wz = 2 * np.pi * self.freq_hz
        wp = 2 * np.pi * self.pole_freq_hz
        d = (wp / wz) ** 2
        c1 = d * (2 * self.damping * wz - 2 * self.pole_damping * wp) / (wp * wp)
        return wz, wp, d, 1.0 - d, c1

    def state_space(self):
        _, wp, d, c0, c1 = self._coefficients()
        a = np.array([[0.0, 1.0], [-wp * wp, -2 * self.pole_damping * wp]])
        return a, np.array([0.0, wp * wp]), np.array([c0, c1]), d

    def transfer(self, s):
        wz, wp, d, _, _ = self._coefficients()
        return d * (s * s + 2 * self.damping * wz * s + wz * wz) / (
            s * s + 2 * self.pole_damping * wp * s + wp * wp)


class Notch(Block):
    """``(wp/wz)^2 (s^2 + 2 zeta_z wz s + wz^2) / (s^2 + 2 zeta_p wp s + wp^2)`` (module
    docstring); a host mode's bounded, stable, causal inverse."""

    effect = "notch"
    linear = True
    summary = "second-order section: zeros on a mode, damped poles above it (mode inverse)"
    PARAMS = _PARAMS

    @property
    def section(self) -> NotchSection:
        """The linear realisation (state space and analytic transfer)."""
        return NotchSection(dofs=self.dofs, **self.params)

    def transfer(self, s: np.ndarray) -> np.ndarray:
        """Analytic transfer function at complex ``s`` (rad/s)."""
        return self.section.transfer(s)

    def frequency_response(self, freq_hz, amplitude=None, dof=None):
        return self.section.frequency_response(freq_hz)

    def dc_gain(self) -> float:
        return 1.0

    def high_frequency_gain(self) -> float:
        """``(wp / wz)^2``, the limit of ``|N|`` at high frequency (-)."""
        return (self.pole_freq_hz / self.freq_hz) ** 2

    def peak_gain(self, max_freq_hz: float | None = None) -> float:
        """Largest ``|N(j w)|`` over frequency (-), from a dense grid and the asymptote."""
        top = max_freq_hz or 100.0 * max(self.freq_hz, self.pole_freq_hz)
        f = np.geomspace(1e-3 * self.freq_hz, top, 4000)
        return float(max(np.abs(self.frequency_response(f)).max(),
                         self.high_frequency_gain()))

    @property
    def lag_s(self) -> float:
        """Low-frequency group delay (s): ``2 zeta_p / wp - 2 zeta_z / wz`` (may be < 0)."""
        return (2 * self.pole_damping / (2 * np.pi * self.pole_freq_hz)
                - 2 * self.damping / (2 * np.pi * self.freq_hz))

    def new_state(self, dt_s, pos0):
        return self.section.new_state(dt_s, pos0)

    def simulate(self, dt_s, pos, vel, acc):
        return self.section.simulate(dt_s, pos, vel, acc)
