"""The paper's Table 4 procedure for the full model: fit ``e^{-tau s} / (t_b s + 1)`` per DOF.

The model (``full_dynamics`` after a 35 ms delay, no platform filter) is evaluated at the
describing-function lines of :mod:`stewart_emulator.core.signals` (0.1-7.1 Hz), either from its
linearisation or from a describing function measured on a simulation, and a first order plus
delay is fitted by least squares on the complex response.  Kept here, beside the model it
checks, so that the analysis package's own fits stay independent of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.effects.full_dynamics import FullDynamics
from stewart_emulator.core.signals import LINES_COMBINED

#: Table 4 of the paper: t_b (s) per DOF for the full model with a 35 ms delay.
PAPER_TABLE4_TB_S: dict[str, float] = {
    "surge": 0.00560, "sway": 0.00561, "heave": 0.00081,
    "roll": 0.01243, "pitch": 0.01242, "yaw": 0.01398}
PAPER_DELAY_S = 0.035
#: Describing-function lines (Hz): the two paper-like multisines together, 0.1-7.1 Hz.
FIT_FREQ_HZ: np.ndarray = np.array(LINES_COMBINED, dtype=float) / 10.0


@dataclass(frozen=True)
class FirstOrderDelayFit:
    """``H(s) = e^{-tau_s s} / (t_b_s s + 1)`` fitted to a response.

    Attributes
    ----------
    t_b_s : time constant (s).
    tau_s : delay (s).
    gain : static gain K (-); 1 when the fit holds it fixed.
    rms_error : RMS of the complex misfit relative to the data's magnitude (-).
    """

    t_b_s: float
    tau_s: float
    gain: float
    rms_error: float


def first_order_delay(freq_hz: np.ndarray, t_b_s: float, tau_s: float) -> np.ndarray:
    """``e^{-tau s} / (t_b s + 1)`` at ``s = 2 pi j freq_hz``."""
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    return np.exp(-s * tau_s) / (t_b_s * s + 1.0)


def fit_first_order_delay(freq_hz: np.ndarray, response: np.ndarray,
                          free_gain: bool = True) -> FirstOrderDelayFit:
    """Least-squares fit of ``K e^{-tau s} / (t_b s + 1)`` to a complex ``response`` (m,).

    The residual is the complex difference relative to ``|response|`` at each line, so gain
    and phase count alike at every frequency.  With ``free_gain`` (default) the static gain
    ``K`` is fitted too: it absorbs the small low-frequency gain excess (about ``1 + a t_b``,
    ``a = Kp / Kd = 0.29 rad/s``) that the PD loop's slow pole-zero pair leaves between 0.1 and
    7.1 Hz; without it that excess, not the roll-off, decides ``t_b`` in heave (see
    docs/full_model.md).
    """
    f = np.asarray(freq_hz, dtype=float)
    h = np.asarray(response, dtype=complex)
    scale = np.abs(h)

    def residual(x: np.ndarray) -> np.ndarray:
        k = x[2] if free_gain else 1.0
        e = (k * first_order_delay(f, x[0], x[1]) - h) / scale
        return np.concatenate([e.real, e.imag])

    phase = -np.unwrap(np.angle(h))
    tau0 = float(np.polyfit(2 * np.pi * f, phase, 1)[0])
    x0, lo, hi = [0.005, max(tau0 - 0.005, 0.0), 1.0], [0.0, 0.0, 0.5], [1.0, 1.0, 2.0]
    n = 3 if free_gain else 2
    sol = optimize.least_squares(residual, x0=x0[:n], bounds=(lo[:n], hi[:n]),
                                 xtol=1e-15, ftol=1e-15, gtol=1e-15)
    rms = float(np.sqrt(np.mean(sol.fun**2) * 2))
    gain = float(sol.x[2]) if free_gain else 1.0
    return FirstOrderDelayFit(float(sol.x[0]), float(sol.x[1]), gain, rms)


def table4(block: FullDynamics | None = None, delay_s: float = PAPER_DELAY_S,
           freq_hz: np.ndarray = FIT_FREQ_HZ,
           free_gain: bool = True) -> dict[str, FirstOrderDelayFit]:
    """Table 4 from the block's small-signal response with a pure delay ``delay_s`` (s)."""
    block = FullDynamics() if block is None else block
    delay = np.exp(-2j * np.pi * freq_hz * delay_s)
    return {dof: fit_first_order_delay(
        freq_hz, block.frequency_response(freq_hz, dof=dof) * delay, free_gain)
        for dof in DOFS}


def table4_errors(fits: dict[str, FirstOrderDelayFit]) -> dict[str, float]:
    """Relative error of each fitted t_b against the paper's Table 4 (-)."""
    return {d: fits[d].t_b_s / PAPER_TABLE4_TB_S[d] - 1.0 for d in DOFS}
