"""Fitting and scoring a candidate: the least-squares engine of :mod:`stewart_emulator.core.lsq`
on the measurement's weighted residuals, 95 % intervals, an F-test and BIC.

For every candidate the host

1. fits its parameters jointly by weighted complex least squares on the measured channels
   (describing-function lines with their per-line standard errors, cross-axis lines,
   harmonics, DC), on a log axis where the parameter's ParamSpec says so;
2. gives 95 % intervals from the Jacobian at the optimum (scaled by the residual variance
   when the fit is worse than the measurement's noise);
3. scores it with an F-test against the baseline (it pays for each parameter it adds) and
   by BIC;
4. marks it significant only when the F-test rejects the baseline at ``P_SIGNIFICANT``, it
   removes at least ``MIN_FALL`` of the baseline error (a practical effect size), the
   fitted effect is physically plausible, and no parameter is pinned at a bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import optimize

from stewart_emulator.analysis.compare import misfit, weighted_residuals
from stewart_emulator.analysis.diagnosis.candidates import Candidate, Param
from stewart_emulator.analysis.diagnosis.problem import Problem
from stewart_emulator.core import lsq
from stewart_emulator.core.blocks import ParamSpec
from stewart_emulator.core.quantiles import f_sf

#: F-test p-value below which a candidate beats the measurement's uncertainty.
P_SIGNIFICANT = 1e-3
#: Smallest fraction of the baseline error a significant candidate must remove.
MIN_FALL = 0.25
#: Smallest absolute error fall of a significant candidate.
MIN_FALL_ABS = 0.004
#: A fitted value within this fraction of its axis from a finite bound is "at its bound".
AT_BOUND = 0.01


@dataclass(frozen=True)
class CandidateFit:
    """A fitted, scored candidate (one entry of ``candidates`` in ``diagnose --json``)."""

    candidate: Candidate
    params: dict
    ci95: dict
    error: float
    chi2: float
    n_params: int
    p_value: float
    bic: float
    significant: bool
    evidence: str
    dofs: tuple[str, ...]
    at_bound: tuple[str, ...] = ()
    plausible: bool = True

    def to_json(self) -> dict:
        c = self.candidate
        return {"effect": c.effect, "action": c.action, "dofs": list(self.dofs),
                "params": clean(c.report_params(self.params)),
                "ci95": {k: [_finite(v[0]), _finite(v[1])] for k, v in self.ci95.items()},
                "error": float(self.error), "significant": bool(self.significant),
                "p_value": float(self.p_value), "bic": float(self.bic),
                "plausible": bool(self.plausible), "at_bound": list(self.at_bound),
                "evidence": self.evidence}

    def summary_json(self) -> dict:
        """The short form used in ``verdict.alternatives``."""
        c = self.candidate
        return {"effect": c.effect, "action": c.action,
                "params": clean(c.report_params(self.params)), "error": float(self.error),
                "bic": float(self.bic), "evidence": self.evidence}


def _finite(v: float) -> float | None:
    """JSON has no infinity: an unbounded interval end is null."""
    return float(v) if math.isfinite(v) else None


def clean(d: dict) -> dict:
    return {k: (int(v) if float(v).is_integer() and k.endswith("order") else float(v))
            for k, v in d.items()}


def _to_z(spec: ParamSpec, v: float) -> float:
    return math.log(max(v, 1e-300)) if spec.log else v


def _from_z(spec: ParamSpec, z: float) -> float:
    return math.exp(min(max(z, -700.0), 700.0)) if spec.log else z


def _z_bounds(p: Param) -> tuple[float, float]:
    spec = p.spec
    lo, hi = lsq.log_axis(p.lo, p.hi) if spec.log else (p.lo, p.hi)
    eps = 1e-9 * max(1.0, abs(hi - lo)) if math.isfinite(hi - lo) else 1e-9
    return (lo + eps if math.isfinite(lo) else -1e9, hi - eps if math.isfinite(hi) else 1e9)


def _start_points(params: tuple[Param, ...]) -> list[np.ndarray]:
    grids = [[_to_z(p.spec, s) for s in p.starts] for p in params]
    pts = np.array(np.meshgrid(*grids, indexing="ij")).reshape(len(params), -1).T
    return [np.asarray(p, float) for p in pts]


def at_bound(params: tuple[Param, ...], values: dict) -> tuple[str, ...]:
    """Names of the parameters fitted at a finite bound of theirs (a fit that ran into its
    bound stands in for something else): within :data:`AT_BOUND` of the axis on a log axis,
    within that fraction of the bound's (or the value's) magnitude on a linear one."""
    out = []
    for p in params:
        v = values[p.name]
        for b in (p.lo, p.hi):
            if not math.isfinite(b):
                continue
            if p.spec.log and b > 0:
                near = abs(math.log(max(v, 1e-300) / b)) <= AT_BOUND
            else:
                near = abs(v - b) <= AT_BOUND * max(abs(b), abs(v)) or abs(v - b) < 1e-12
            if near:
                out.append(p.name)
                break
    return tuple(out)


@dataclass
class Setup:
    """A candidate's parameters, bounds, residual function and start points."""

    params: tuple
    lo: tuple
    hi: tuple
    values: Callable
    resid: Callable
    starts: list
    grid_cost: float = math.inf
    bracket: tuple[float, float] | None = None


def setup(problem: Problem, cand: Candidate) -> Setup | None:
    params = cand.params(problem)
    if not params:
        return None
    lo, hi = zip(*(_z_bounds(p) for p in params))

    def values(z):
        return {p.name: _from_z(p.spec, float(zi)) for p, zi in zip(params, z)}

    weights = problem.residual_weights()

    def resid(z):
        try:
            return weighted_residuals(problem.meas, cand.predict(problem, values(z)), weights)
        except (ValueError, FloatingPointError, ZeroDivisionError):
            return np.full(problem.meas.real_dof, 1e6)

    starts = [np.clip(z0, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
              for z0 in _start_points(params)]
    su = Setup(params, lo, hi, values, resid, starts)
    if cand.expensive:  # keep the best start of the grid only
        costs = [float(np.sum(resid(z0) ** 2)) for z0 in starts]
        i = int(np.argmin(costs))
        su.starts, su.grid_cost = [starts[i]], float(costs[i])
        su.bracket = _bracket(starts, i)
    return su


def _bracket(starts: list, i: int) -> tuple[float, float] | None:
    """For a one-parameter grid, the interval between the best start's neighbours."""
    if len(starts[0]) != 1 or len(starts) < 3:
        return None
    z = sorted(float(s[0]) for s in starts)
    k = z.index(float(starts[i][0]))
    return z[max(k - 1, 0)], z[min(k + 1, len(z) - 1)]


def _scalar_search(su: Setup, n_fine: int = 7) -> float:
    """Coarse-to-fine search of a rough one-parameter cost: a finer grid between the best
    coarse point's neighbours, then a bounded Brent search around its best point."""
    def cost(z: float) -> float:
        return float(np.sum(su.resid(np.array([z])) ** 2))

    a, b = su.bracket
    best_z, best_c = None, math.inf
    for _ in range(2):  # two levels of grid refinement
        grid = np.linspace(a, b, n_fine)
        costs = [cost(z) for z in grid]
        k = int(np.argmin(costs))
        if costs[k] < best_c:
            best_z, best_c = float(grid[k]), costs[k]
        a, b = grid[max(k - 1, 0)], grid[min(k + 1, n_fine - 1)]
    r = optimize.minimize_scalar(cost, bounds=(a, b), method="bounded",
                                 options={"xatol": 1e-4, "maxiter": 20})
    return float(r.x) if r.fun <= best_c else best_z


def fit_candidate(problem: Problem, cand: Candidate, base_chi2: float,
                  base_error: float, su: Setup | None = None,
                  polish: bool = True) -> CandidateFit | None:
    """Fit, bound and score one candidate; None when it cannot be evaluated.

    ``polish=False`` scores an expensive candidate at the best point of its start grid
    (one least-squares step, for the Jacobian) instead of iterating to the optimum.
    """
    su = su or setup(problem, cand)
    if su is None:
        return None
    nfev = (cand.polish_nfev if polish else 1) if cand.expensive else 400
    starts = su.starts
    if cand.expensive and polish and su.bracket is not None:
        # A simulated one-parameter cost is rough (ticks, knocks): search it without
        # derivatives between the best grid point's neighbours, then one step for the Jacobian.
        starts, nfev = [np.array([_scalar_search(su)])], 1
    res = lsq.fit(su.resid, starts, np.array(su.lo), np.array(su.hi), max_nfev=nfev,
                  diff_step=1e-3)
    if res is None:
        return None
    return score(problem, cand, su.params, res, su.values, base_chi2, base_error)


def score(problem: Problem, cand: Candidate, params: tuple, res: lsq.LsqResult,
          values: Callable, base_chi2: float, base_error: float) -> CandidateFit:
    """Intervals, F-test, BIC and significance of a fitted candidate."""
    vals = values(res.z)
    mf = misfit(problem.meas, cand.predict(problem, vals))
    n, k = problem.meas.real_dof, len(params)
    half = lsq.LsqResult(res.z, mf.chi2, res.jac, n, res.success).half_widths()
    ci = {p.name: ((_from_z(p.spec, res.z[i] - half[i]), _from_z(p.spec, res.z[i] + half[i]))
                   if math.isfinite(half[i]) else (-math.inf, math.inf))
          for i, p in enumerate(params)}
    p_value = f_test(base_chi2, mf.chi2, k, n)
    fall = base_error - mf.error
    ok = cand.plausible(problem, vals)
    pinned = at_bound(params, vals)
    # A fit pinned at a bound of its plausible region stands in for something else: it is
    # listed, never the verdict.
    sig = (p_value < P_SIGNIFICANT and fall >= MIN_FALL * base_error and fall >= MIN_FALL_ABS
           and ok and not pinned)
    bic = mf.chi2 + (k + cand.structure_cost) * math.log(max(n, 2))
    return CandidateFit(cand, vals, ci, mf.error, mf.chi2, k, p_value, bic, sig,
                        cand.evidence(problem, vals), tuple(cand.dofs(problem)), pinned, ok)


def f_test(chi2_simple: float, chi2_rich: float, k_extra: int, n: int,
           k_rich: int | None = None) -> float:
    """p-value of the F-test that ``k_extra`` more parameters lower chi-square from
    ``chi2_simple`` to ``chi2_rich`` by more than chance (``n`` residuals, ``k_rich`` the
    richer model's parameter count, default ``k_extra``)."""
    k_rich = k_extra if k_rich is None else k_rich
    dof = max(n - k_rich, 1)
    drop = max(chi2_simple - chi2_rich, 0.0)
    f_stat = (drop / max(k_extra, 1)) / max(chi2_rich / dof, 1e-300)
    return float(f_sf(f_stat, max(k_extra, 1), dof))
