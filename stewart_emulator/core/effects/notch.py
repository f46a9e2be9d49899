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

from stewart_emulator.core.blocks import Block, BlockState, LinearBlock, ParamSpec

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
        return NotchState(self.section, dt_s, np.asarray(pos0, dtype=float))

    def simulate(self, dt_s, pos, vel, acc):
        """Batch: the real-time step (cubic-Hermite input) over the samples, so that offline
        simulations and the emulator agree."""
        st = self.new_state(dt_s, pos[0])
        out = [np.empty_like(pos, dtype=float) for _ in range(3)]
        for i in range(pos.shape[0]):
            out[0][i], out[1][i], out[2][i] = st.step(pos[i], vel[i], acc[i])
        return out[0], out[1], out[2]


def hermite_matrices(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ``x' = A x + B u`` for an input that is the cubic Hermite
    interpolant of its values and rates at the ends of the step.

    Returns ``(Phi, G)`` with ``x(dt) = Phi x0 + G @ [u0, v0, 2 c2, 6 c3]`` where
    ``u(t) = u0 + v0 t + c2 t^2 + c3 t^3`` (see :class:`NotchState`).
    """
    from scipy.linalg import expm  # here, not with the module (as core.blocks.foh_matrices)

    n = a.shape[0]
    m = np.zeros((n + 4, n + 4))
    m[:n, :n] = a
    m[:n, n] = b
    for i in range(3):  # the input as a chain of integrators: w_i' = w_{i+1}
        m[n + i, n + i + 1] = 1.0
    e = expm(m * dt_s)
    return e[:n, :n], e[:n, n:]


class NotchState(BlockState):
    """State of a :class:`Notch`, stepped with a cubic-Hermite input (values and rates at both
    ends of the step).

    The state is ``[z, z']`` of :class:`NotchSection`; a new state starts at its first input
    in steady motion (``z = u - lag v``, ``z' = v``), so a notch added at run time does not
    kick.  A first-order hold would leave the state an ``O(h^2)`` error that the fast poles amplify
    in the acceleration output (1.3 % at h = 2.5 ms for poles at 17 Hz: the pose and the
    acceleration the IMU sees would disagree); with the rates the error is ``O(h^4)``.
    """

    def __init__(self, section: "NotchSection", dt_s: float, pos0: np.ndarray) -> None:
        a, b, c, d = section.state_space()
        wp = 2 * np.pi * section.pole_freq_hz
        self._ramp_lag_s = 2 * section.pole_damping / wp  # the pole pair's lag on a ramp
        self._fresh = True
        self.phi, self.g = hermite_matrices(a, b, dt_s)
        self.h = dt_s
        self.rows = np.stack([c, c @ a, c @ a @ a])
        self.r_u = np.array([d, float(c @ b), float(c @ a @ b)])[:, None]
        self.d, self.cb = d, float(c @ b)
        k = pos0.shape[0]
        self.u = np.asarray(pos0, dtype=float).copy()
        self.v = np.zeros(k)
        self.x = np.outer(section.steady_state(), self.u)

    def step(self, pos, vel, acc):
        if self._fresh:  # start in steady motion with the first input (no kick)
            self._fresh = False
            self.x = np.stack([pos - self._ramp_lag_s * vel, np.array(vel, dtype=float)])
            self.u, self.v = np.array(pos, dtype=float), np.array(vel, dtype=float)
            return self._outputs(pos, vel, acc)
        h, u0, v0 = self.h, self.u, self.v
        c2 = (3.0 * (pos - u0) / h - 2.0 * v0 - vel) / h
        c3 = (2.0 * (u0 - pos) / h + v0 + vel) / (h * h)
        w = np.stack([u0, v0, 2.0 * c2, 6.0 * c3])
        self.x = self.phi @ self.x + self.g @ w
        self.u, self.v = np.array(pos, dtype=float), np.array(vel, dtype=float)
        return self._outputs(pos, vel, acc)

    def _outputs(self, pos, vel, acc):
        out = self.rows @ self.x + self.r_u * pos
        out[1] += self.d * vel
        out[2] += self.cb * vel + self.d * acc
        return out[0], out[1], out[2]

    def output(self):
        return self.rows[0] @ self.x + self.d * self.u

    def adopt(self, other: BlockState) -> None:
        if isinstance(other, NotchState) and other.x.shape == self.x.shape:
            self.x, self.u, self.v = other.x.copy(), other.u.copy(), other.v.copy()
            self._fresh = other._fresh
