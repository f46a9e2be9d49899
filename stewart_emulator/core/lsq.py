"""The one least-squares-with-intervals engine: multi-start bounded fits and 95 % intervals.

Used by the describing-function fits (:mod:`stewart_emulator.analysis.fits`) and the
diagnosis (:mod:`stewart_emulator.analysis.diagnosis.fitting`).  A fit works on a parameter
vector ``z`` (the diagnosis puts log-scaled parameters on a log axis first) with box bounds;
its intervals come from the Jacobian at the optimum, scaled by the reduced chi-square when the
fit is worse than the residuals' own weights say (a model error widens them, never narrows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np
from scipy import optimize

from stewart_emulator.core.quantiles import norm_ppf, t_ppf

Residual = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class LsqResult:
    """The best of several bounded least-squares runs.

    Attributes
    ----------
    z : (k,) parameters at the optimum.
    chi2 : sum of squared residuals there (``2 * cost`` of scipy).
    jac : (n, k) Jacobian of the residuals there.
    n : number of residuals.
    success : the optimiser's own verdict.
    """

    z: np.ndarray
    chi2: float
    jac: np.ndarray
    n: int
    success: bool

    @property
    def dof(self) -> int:
        return max(self.n - self.z.shape[0], 1)

    @property
    def reduced_chi2(self) -> float:
        return self.chi2 / self.dof

    def covariance(self) -> np.ndarray:
        """Covariance of ``z``: ``(J^T J)^+`` times max(1, reduced chi-square)."""
        j = np.asarray(self.jac, dtype=float)
        try:
            return np.linalg.pinv(j.T @ j) * max(1.0, self.reduced_chi2)
        except np.linalg.LinAlgError:
            k = self.z.shape[0]
            return np.full((k, k), np.inf)

    def half_widths(self, confidence: float = 0.95, student: bool = False) -> np.ndarray:
        """Half widths of the ``confidence`` intervals of ``z`` (normal quantile, or
        Student's t with the fit's degrees of freedom)."""
        q = (float(t_ppf(0.5 + confidence / 2, self.dof)) if student
             else float(norm_ppf(0.5 + confidence / 2)))
        d = np.diag(self.covariance())
        return np.where(np.isfinite(d), q * np.sqrt(np.maximum(d, 0.0)), np.inf)


def fit(residual: Residual, starts: Iterable[np.ndarray], lo: np.ndarray, hi: np.ndarray, *,
        max_nfev: int | None = None, diff_step: float | None = None,
        x_scale: str | float = 1.0) -> LsqResult | None:
    """Bounded least squares of ``residual`` from each start; the best run, or None when no
    start could be evaluated."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    best = None
    for z0 in starts:
        try:
            r = optimize.least_squares(residual, np.clip(np.asarray(z0, float), lo, hi),
                                       bounds=(lo, hi), x_scale=x_scale, max_nfev=max_nfev,
                                       diff_step=diff_step, method="trf")
        except ValueError:
            continue
        if best is None or r.cost < best.cost:
            best = r
    if best is None:
        return None
    return LsqResult(best.x.copy(), 2.0 * float(best.cost), np.asarray(best.jac, float),
                     int(best.fun.shape[0]), bool(best.success))


def log_axis(lo: float, hi: float) -> tuple[float, float]:
    """Bounds of a positive parameter on a log axis (open ends at 1e-9 and 1e9)."""
    return (math.log(lo) if lo > 0 else math.log(1e-9),
            math.log(hi) if math.isfinite(hi) else math.log(1e9))
