"""Result records of the analysis shared by analyse, compare, diagnose and the report."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class DescribingFunction:
    """Measured describing function of one DOF at the excited lines.

    Attributes
    ----------
    dof : DOF name.
    freq_hz : (m,) excited line frequencies (Hz).
    response : (m,) complex mean response, output over input in the same derivative domain.
    per_period : (p, m) complex response of each whole period used (p >= 1).
    gain_ci95 : (m, 2) 95% interval of |response|.
    phase_ci95_deg : (m, 2) 95% interval of the phase (deg, unwrapped along frequency).
    coherence : (m,) in [0, 1].
    input_amplitude : (m,) position amplitude of the input at each line (m or rad).
    noise_ratio : AGARD-AR-144 noise ratio: output power at non-excited lines over total.
    nonexcited_power : power at non-excited lines up to the highest excited line's harmonics
        (output, acceleration domain: (m/s^2)^2 or (rad/s^2)^2; also as a field below).
    domain : derivative domain of the ratio ("position", "velocity", "acceleration").
    period_s : length of one period of the test signal (s).
    extra : method details (see :func:`stewart_emulator.analysis.describing.
        estimate_describing_function`).
    gain_se : (m,) standard error of the gain (same unit as the gain), or None.
    phase_se_deg : (m,) standard error of the phase (deg), or None.
    ci_dof : degrees of freedom of the Student t behind the intervals (inf: normal).
    response_se_floor : (m,) standard error of |response| implied by the output noise at the
        neighbouring non-excited lines (independent of the period-to-period scatter), or None.
    confidence : level of the intervals (0.95).
    """

    dof: str
    freq_hz: np.ndarray
    response: np.ndarray
    per_period: np.ndarray
    gain_ci95: np.ndarray
    phase_ci95_deg: np.ndarray
    coherence: np.ndarray
    input_amplitude: np.ndarray
    noise_ratio: float
    domain: str = "position"
    period_s: float = 0.0
    extra: dict = field(default_factory=dict)
    gain_se: np.ndarray | None = None
    phase_se_deg: np.ndarray | None = None
    ci_dof: float = float("inf")
    nonexcited_power: float = 0.0
    response_se_floor: np.ndarray | None = None
    confidence: float = 0.95

    @property
    def gain(self) -> np.ndarray:
        return np.abs(self.response)

    @property
    def phase_deg(self) -> np.ndarray:
        return np.degrees(np.unwrap(np.angle(self.response)))

    @property
    def n_periods(self) -> int:
        return int(self.per_period.shape[0])
