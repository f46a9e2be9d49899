"""The paper's Table 4 procedure: simulate a model on the describing-function test signals in
every DOF and fit a first order plus delay ``1 / (t_b s + 1) e^{-tau s}`` per DOF.

``characterize_model(model, ...) -> Characterization``; ``Characterization.to_json()`` is the
``characterize --json`` document, ``.plot_bode()`` the paper's Fig. 5.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.describing import estimate_describing_function, line_coefficients
from stewart_emulator.analysis.fits import FirstOrderDelayFit, fit_first_order_delay
from stewart_emulator.analysis.types import DescribingFunction
from stewart_emulator.core.dofs import DOFS, dof_index
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.errors import AnalysisError


@dataclass(frozen=True)
class DofCharacterization:
    """Measured describing function and first-order-plus-delay fit of one DOF."""

    dof: str
    df: DescribingFunction
    fit: FirstOrderDelayFit
    cross_gain_max: float = 0.0  # largest response of another DOF per unit input (coupling)

    def to_dict(self) -> dict:
        d = self.fit.to_dict()
        d["max_gain_error_db"] = float(np.max(np.abs(20 * np.log10(
            self.df.gain / np.abs(self.fit.response(self.df.freq_hz))))))
        d["cross_gain_max"] = self.cross_gain_max
        return d


@dataclass(frozen=True)
class Characterization:
    """Per-DOF results of :func:`characterize_model`."""

    model_name: str
    dofs: dict[str, DofCharacterization] = field(default_factory=dict)
    rate_hz: float = 500.0
    signal: str = ""

    def to_json(self) -> dict:
        return {"model": self.model_name, "rate_hz": self.rate_hz, "signal": self.signal,
                "dofs": {d: c.to_dict() for d, c in self.dofs.items()}}

    def plot_bode(self, fig=None):
        """All DOFs' describing functions and fits in one Bode plot (paper Fig. 5)."""
        from stewart_emulator.analysis.report import Overlay, dense_freq, plot_bode

        dfs = [c.df for c in self.dofs.values()]
        ov = []
        for c in self.dofs.values():
            f = dense_freq(c.df.freq_hz)
            ov.append(Overlay(f"{c.dof} fit t_b {1e3 * c.fit.t_b_s:.2f} ms, "
                              f"τ {1e3 * c.fit.tau_s:.1f} ms", f, c.fit.response(f)))
        return plot_bode(dfs, ov, fig=fig, labels=[f"{d.dof}" for d in dfs],
                         title=f"{self.model_name}: describing functions per DOF")


def simulate_dof(model, dof: str, rate_hz: float = 500.0, **signal_kw):
    """Simulate ``model`` on the default multisine in ``dof``.

    Returns ``(t_s, u, y, signal)`` with setpoint ``u`` and output position ``y``, ``(n, 6)``.
    """
    sig = default_multisine(dof, **signal_kw)
    t = np.arange(0.0, sig.duration_s, 1.0 / rate_hz)
    u = sig.sample(t)
    v, a = sig.sample_rates(t)
    y, _, _ = model.simulate(t, u, v, a)
    return t, u, y, sig


def characterize_model(model, dofs: Sequence[str] = DOFS, rate_hz: float = 1000.0,
                       period_s: float = 10.0, n_periods: int = 3, lines: str = "combined",
                       scale: float = 1.0, gain: bool = True) -> Characterization:
    """Describing functions of ``model`` on the test signals and a Table 4 fit per DOF.

    Parameters
    ----------
    model : a :class:`~stewart_emulator.core.model.Model` (reduced or ``full_dynamics``).
    dofs : DOFs to excite, one at a time.
    rate_hz : simulation rate (Hz).  The default 1 kHz keeps the simulation's own
        discretisation out of the sub-millisecond heave t_b of the full model (measured on
        mpi_full.yaml: heave t_b 1.47 / 0.81 / 0.73 ms at 0.5 / 1 / 2 kHz).
    period_s, n_periods, lines, scale : passed to
        :func:`~stewart_emulator.core.signals.default_multisine`.
    gain : fit a static gain beside ``t_b`` and ``tau`` (see
        :func:`~stewart_emulator.analysis.fits.fit_first_order_delay`); reported as ``gain``.

    Raises
    ------
    AnalysisError : a DOF's response cannot be measured (e.g. the model does not move).
    """
    out: dict[str, DofCharacterization] = {}
    desc = ""
    for dof in dofs:
        j = dof_index(dof)
        t, u, y, sig = simulate_dof(model, dof, rate_hz, lines=lines, period_s=period_s,
                                    n_periods=n_periods, scale=scale)
        desc = sig.describe()
        if not np.all(np.isfinite(y)):
            raise AnalysisError(f"model {model.name}: the {dof} simulation diverged")
        df = estimate_describing_function((t, u[:, j]), (t, y[:, j]), dof,
                                          period_s=sig.period_s)
        cross = _cross_gain(t, u[:, j], y, j, df)
        out[dof] = DofCharacterization(dof, df, fit_first_order_delay(df, with_gain=gain),
                                       cross)
    return Characterization(model.name, out, rate_hz, desc)


def _cross_gain(t: np.ndarray, u: np.ndarray, y: np.ndarray, j: int,
                df: DescribingFunction) -> float:
    """Largest line response of the other DOFs relative to the driven one (m or rad per m or
    rad: a coupling indicator, zero for the decoupled reduced model)."""
    t0 = float(df.extra["t0_s"])
    cu = line_coefficients(t, u, df.freq_hz, t0, df.period_s, df.n_periods).mean(axis=0)
    worst = 0.0
    for k in range(6):
        if k == j:
            continue
        ck = line_coefficients(t, y[:, k], df.freq_hz, t0, df.period_s,
                               df.n_periods).mean(axis=0)
        worst = max(worst, float(np.max(np.abs(ck / cu))))
    return worst
