"""The paper's Table 4 procedure: simulate a model on the describing-function test signals in
every DOF and fit a first order plus delay ``1 / (t_b s + 1) e^{-tau s}`` per DOF.

``characterize_model(model, ...) -> Characterization``; ``Characterization.to_json()`` is the
``characterize --json`` document, ``.plot_bode()`` the paper's Fig. 5.

**Convergence in the simulation rate.**  ``Model.simulate`` holds the blocks' inputs first-order
between samples; on a sampled sinusoid that hold has the gain ``sinc^2(pi f dt)``, i.e. a gain
deficit ``(pi f dt)^2 / 3`` that reads as extra lag: a first-order lag's own deficit is
``(w t_b)^2 / 2``, so the fitted ``t_b^2`` grows by ``(2/3)(pi dt)^2``-ish, linearly in ``dt^2``.
For the full model's sub-millisecond heave ``t_b`` that is most of the estimate (1.04 / 0.77 /
0.68 / 0.66 ms at 0.5 / 1 / 2 / 4 kHz).  Each DOF is therefore simulated at two rates ``r`` and
``2 r`` and ``t_b^2`` is extrapolated to ``dt -> 0`` (Richardson, order 2):
``t_b^2 = (4 t_b(2r)^2 - t_b(r)^2) / 3``.  The result says per DOF the rates, the ``t_b`` at each,
the extrapolated value (reported as ``t_b_s``) and the Richardson correction relative to the
finer rate; ``converged`` is True when the correction is below 2 %, i.e. the finer rate alone
would already do.  (Checked: the extrapolations from (0.5, 1) and (1, 2) kHz agree within 2 %,
test_characterize.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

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
    t_b_by_rate_s: tuple[tuple[float, float], ...] = ()  # ((rate_hz, t_b_s), ...) coarse first

    @property
    def t_b_extrapolated_s(self) -> float:
        """``t_b`` extrapolated to ``dt -> 0`` from the two finest rates (Richardson on
        ``t_b^2``, order 2); the fit's own value with one rate or a non-positive result."""
        if len(self.t_b_by_rate_s) < 2:
            return self.fit.t_b_s
        (r1, t1), (r2, t2) = self.t_b_by_rate_s[-2:]
        q = (r2 / r1) ** 2
        t2sq = (q * t2 * t2 - t1 * t1) / (q - 1.0)
        return float(np.sqrt(t2sq)) if t2sq > 0 else self.fit.t_b_s

    @property
    def correction_pct(self) -> float:
        """Richardson correction relative to the finest rate's ``t_b`` (%)."""
        t_fine = self.t_b_by_rate_s[-1][1] if self.t_b_by_rate_s else self.fit.t_b_s
        if t_fine <= 0:
            return 0.0
        return float(100.0 * (self.t_b_extrapolated_s - t_fine) / t_fine)

    def to_dict(self) -> dict:
        d = self.fit.to_dict()
        if len(self.t_b_by_rate_s) >= 2:
            t_fine = self.t_b_by_rate_s[-1][1]
            shift = self.t_b_extrapolated_s - t_fine  # the interval moves with the estimate
            d["t_b_s"] = self.t_b_extrapolated_s
            d["t_b_ci95"] = [max(0.0, v + shift) for v in self.fit.t_b_ci95]
            d["t_b_method"] = "richardson_dt2"
            d["t_b_by_rate_s"] = {f"{r:g}": t for r, t in self.t_b_by_rate_s}
            d["t_b_correction_pct"] = self.correction_pct
            d["converged"] = bool(abs(self.correction_pct) < 2.0)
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
    rates_hz: tuple[float, ...] = ()

    def to_json(self) -> dict:
        doc = {"model": self.model_name, "rate_hz": self.rate_hz, "signal": self.signal,
               "dofs": {d: c.to_dict() for d, c in self.dofs.items()}}
        if len(self.rates_hz) >= 2:
            doc["rates_hz"] = list(self.rates_hz)
            doc["convergence"] = (
                "t_b_s is t_b^2 extrapolated to dt -> 0 from the two rates (Richardson, order 2:"
                " the first-order hold's gain deficit (pi f dt)^2/3); tau_s and the fit "
                "quality are those at the finer rate; converged: correction below 2 %")
        return doc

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
                       scale: float = 1.0, gain: bool = True,
                       rates_hz: Sequence[float] | None = None,
                       progress: Callable[[str], None] | None = None) -> Characterization:
    """Describing functions of ``model`` on the test signals and a Table 4 fit per DOF.

    Parameters
    ----------
    model : a :class:`~stewart_emulator.core.model.Model` (reduced or ``full_dynamics``).
    dofs : DOFs to excite, one at a time.
    rate_hz : simulation rate (Hz) when ``rates_hz`` is not given (one rate, no extrapolation).
    period_s, n_periods, lines, scale : passed to
        :func:`~stewart_emulator.core.signals.default_multisine`.
    gain : fit a static gain beside ``t_b`` and ``tau`` (see
        :func:`~stewart_emulator.analysis.fits.fit_first_order_delay`); reported as ``gain``.
    rates_hz : simulation rates, coarse to fine (e.g. ``(1000, 2000)``): every DOF is simulated
        at each, and ``t_b`` is extrapolated to ``dt -> 0`` from the two finest (module
        docstring); the describing function, ``tau`` and the fit are the finest rate's.
    progress : called with a short note after each simulation (the CLI's progress line).

    Raises
    ------
    AnalysisError : a DOF's response cannot be measured (e.g. the model does not move).
    """
    rates = tuple(float(r) for r in rates_hz) if rates_hz else (float(rate_hz),)
    out: dict[str, DofCharacterization] = {}
    desc = ""
    for dof in dofs:
        by_rate = []
        for rate in rates:
            df, fit, cross, desc = _one(model, dof, rate, period_s, n_periods, lines, scale,
                                        gain)
            by_rate.append((rate, fit.t_b_s))
            if progress is not None:
                progress(f"{dof} at {rate:g} Hz: t_b {1e3 * fit.t_b_s:.3f} ms")
        out[dof] = DofCharacterization(dof, df, fit, cross,
                                       tuple(by_rate) if len(rates) > 1 else ())
    return Characterization(model.name, out, rates[-1], desc, rates if len(rates) > 1 else ())


def _one(model, dof: str, rate_hz: float, period_s: float, n_periods: int, lines: str,
         scale: float, gain: bool):
    """Simulate, measure and fit one DOF at one rate."""
    j = dof_index(dof)
    t, u, y, sig = simulate_dof(model, dof, rate_hz, lines=lines, period_s=period_s,
                                n_periods=n_periods, scale=scale)
    if not np.all(np.isfinite(y)):
        raise AnalysisError(f"model {model.name}: the {dof} simulation diverged")
    df = estimate_describing_function((t, u[:, j]), (t, y[:, j]), dof, period_s=sig.period_s)
    cross = _cross_gain(t, u[:, j], y, j, df)
    return df, fit_first_order_delay(df, with_gain=gain), cross, sig.describe()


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
