"""The search: fit every candidate, choose the verdict honestly, fit pairs, say what separates
look-alikes.

1. Every candidate of the library is fitted and scored (:mod:`.fitting`).
2. **Honest ambiguity.**  Significant candidates whose chi-square lies within :data:`CHI2_TIE`
   (scaled by the best fit's reduced chi-square) of the best explain the data alike.  Among them the verdict is the simplest physically plausible
   one: no parameter at its bound, one effect before two, a refit of a block the model has
   before a new block, fewer parameters, then the lower BIC.  The others are
   ``alternatives``, and :func:`discriminating_test` says which experiment separates them,
   from their own responses.
3. **Two effects at once.**  When even the best single candidate leaves the measurement
   unexplained (reduced chi-square above :data:`EXPLAINED_CHI2`), pairs of analytic
   candidates are fitted jointly; a pair that beats the best single by more than a tie is
   reported as the verdict (its first effect, with the pair's parameters: what
   ``--write-model`` writes) and ``next`` (the second), so that each round names one effect
   and both come out right.
4. Nonlinear candidates are offered only when the harmonics (a pooled F-test of the harmonic
   lines against their own noise) or the amplitude dependence between runs are significant.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from stewart_emulator.analysis.compare import FLOOR, misfit
from stewart_emulator.analysis.diagnosis.candidates import (CANDIDATE_FACTORIES,
                                                            PAIR_FACTORIES, Candidate, Pair,
                                                            Simulated, composes_after)
from stewart_emulator.analysis.diagnosis.fitting import (MIN_FALL, MIN_FALL_ABS, P_SIGNIFICANT,
                                                         CandidateFit, clean, f_test,
                                                         fit_candidate, setup)
from stewart_emulator.analysis.diagnosis.distortion import (  # noqa: F401  (re-exported)
    P_DISTORTION, intermodulation_bins, intermodulation_p_value, nonlinearity)
from stewart_emulator.analysis.diagnosis.problem import Problem
from stewart_emulator.analysis.measurement import Measurement
from stewart_emulator.core.model import Model
from stewart_emulator.core.quantiles import chi2_ppf

#: Reduced chi-square (line errors plus the modelling floor) up to which a model counts as
#: explaining the measurement.
EXPLAINED_CHI2 = 3.0
#: Pairs are tried when the best single candidate leaves a reduced chi-square above this
#: (the modelling floor keeps a right model near 0.1-1; a compromise standing in for two
#: effects leaves more).
PAIR_CHI2 = 1.5
#: Simulated (expensive) candidates polished to their optimum; the others are scored at the
#: best point of their start grid.
N_POLISH = 3
#: A pair must lower the BIC of the best single by more than this (over 6 is "strong"
#: evidence on Kass and Raftery's scale).
BIC_TIE = 6.0
#: Candidates whose chi-square exceeds the best's by at most this (times the best's reduced
#: chi-square) explain the data alike: the 95 % point of chi-square with two degrees of
#: freedom.
CHI2_TIE = 5.99
#: First members tried for pairs, and second members kept per first.
PAIR_FIRSTS = 4
PAIR_SECONDS = 3
#: Nonlinear effects (the best placement of each) that start pairs when distortion is seen.
PAIR_NONLINEAR = 4
#: Relative difference, in units of the measurement's relative noise, that a discriminating
#: test must expect.
DISCRIMINATE_SIGMAS = 3.0

Factory = Callable[[Problem], list[Candidate]]


# --- the result --------------------------------------------------------------------------


@dataclass(frozen=True)
class Diagnosis:
    """Result of :func:`diagnose` (the ``diagnose --json`` document)."""

    dof: str
    baseline_error: float
    baseline_reduced_chi2: float
    candidates: tuple[CandidateFit, ...]
    verdict: CandidateFit | None
    nonlinearity: dict
    model: Model = field(repr=False, default=None)
    alternatives: tuple[CandidateFit, ...] = ()
    discriminating_test: dict | None = None
    next: CandidateFit | None = None
    pair_error: float | None = None
    #: A small refit (or addition) that, fitted with the verdict, only absorbs the misfit of
    #: the verdict's shape: reported as the remaining misfit, not as an effect.
    remaining: CandidateFit | None = None
    remaining_error: float | None = None
    #: the baseline's reduced chi-square with the modelling floor (``Misfit.chi2_floor``)
    baseline_reduced_chi2_floor: float = math.nan

    def to_json(self) -> dict:
        v = self.verdict
        verdict = None
        if v is not None:
            verdict = {"effect": v.candidate.effect, "action": v.candidate.action,
                       "dofs": list(v.dofs),
                       "params": clean(v.candidate.report_params(v.params)),
                       "ci95": {k: [_finite(a), _finite(b)] for k, (a, b) in v.ci95.items()},
                       "error": float(v.error), "evidence": v.evidence,
                       "alternatives": [a.summary_json() for a in self.alternatives],
                       "discriminating_test": self.discriminating_test}
            if self.next is not None:
                nxt = self.next.summary_json()
                nxt["pair_error"] = float(self.pair_error)
                verdict["next"] = nxt
            if self.remaining is not None:
                rem = self.remaining.summary_json()
                rem["pair_error"] = float(self.remaining_error)
                verdict["remaining_misfit"] = rem
        doc_remaining = None
        if v is None and self.remaining is not None:
            doc_remaining = self.remaining.summary_json()
        return {"dof": self.dof, **({"remaining_misfit": doc_remaining} if doc_remaining
                                    else {}),
                "baseline": {"error": float(self.baseline_error),
                             "reduced_chi2": float(self.baseline_reduced_chi2),
                             "explained": self.explained},
                "verdict": verdict, "candidates": [c.to_json() for c in self.candidates],
                "nonlinearity": {k: (bool(x) if k == "detected" else float(x))
                                 for k, x in self.nonlinearity.items()},
                "statement": self.statement()}

    @property
    def explained(self) -> bool:
        """Whether the baseline explains the measurement: no significant candidate and a
        reduced chi-square at most ``EXPLAINED_CHI2``, within the measurement's uncertainty or
        within it and the 0.5 % modelling floor (``Misfit.chi2_floor``: a tolerance, not a
        statistic).  A null verdict on an unexplained measurement means no single effect of
        the library accounts for the misfit."""
        return bool(self.verdict is None and (
            self.baseline_reduced_chi2 <= EXPLAINED_CHI2
            or self.baseline_reduced_chi2_floor <= EXPLAINED_CHI2))

    def applied_model(self) -> Model:
        """The model with the verdict applied (the model itself when the verdict is null)."""
        if self.verdict is None:
            return self.model
        v = self.verdict
        return v.candidate.apply(self.model, v.params, self.dof)

    def statement(self) -> str:
        """The verdict in plain words (one paragraph)."""
        v = self.verdict
        if v is None:
            if self.explained:
                out = "The model explains the measurement within its uncertainty."
                if self.remaining is not None:
                    r = self.remaining
                    p3 = ", ".join(f"{k} {x:.4g}" for k, x in r.candidate.report_params(
                        r.params).items())
                    out += (f" Remaining misfit (not an effect): {r.candidate.action} "
                            f"{r.candidate.effect} ({p3}) would fine-tune it (error "
                            f"{self.baseline_error:.3g} -> {r.error:.3g}).")
                return out
            return (f"Unexplained: the model misfits (reduced chi-square "
                    f"{self.baseline_reduced_chi2:.3g}) but no single effect of the library "
                    f"fits.")
        params = ", ".join(f"{k} {x:.4g}" for k, x in v.candidate.report_params(
            v.params).items())
        out = (f"{v.candidate.action.capitalize()} {v.candidate.effect} ({params}): "
               f"{v.evidence}. Error {self.baseline_error:.3g} -> {v.error:.3g}.")
        if self.next is not None:
            p2 = ", ".join(f"{k} {x:.4g}" for k, x in self.next.candidate.report_params(
                self.next.params).items())
            out += (f" It is one of two effects fitted together: next, "
                    f"{self.next.candidate.action} {self.next.candidate.effect} ({p2}); the "
                    f"pair's error is {self.pair_error:.3g}.")
        if self.remaining is not None:
            r = self.remaining
            p3 = ", ".join(f"{k} {x:.4g}" for k, x in r.candidate.report_params(
                r.params).items())
            out += (f" Remaining misfit (not an effect): {r.candidate.action} "
                    f"{r.candidate.effect} ({p3}) fitted with it lowers the error only to "
                    f"{self.remaining_error:.3g}, less than an effect must remove; it absorbs "
                    f"the difference between the {v.candidate.effect}'s shape and the "
                    f"data's.")
        if self.alternatives:
            alts = "; ".join(f"{a.candidate.label()} (error {a.error:.3g})"
                             for a in self.alternatives)
            out += f" Alike to the data: {alts}."
            t = self.discriminating_test
            if t is not None:
                out += " " + t["text"]
        return out

    def summary(self) -> str:
        lines = [f"{self.dof}: baseline error {self.baseline_error:.4f} (reduced chi2 "
                 f"{self.baseline_reduced_chi2:.3g})",
                 "candidates (* significant, ! implausible or at a bound):"]
        for c in self.candidates[:6]:
            mark = "*" if c.significant else ("!" if (not c.plausible or c.at_bound) else " ")
            lines.append(f" {mark} {c.candidate.action:5s} {c.candidate.effect:16s} "
                         f"error {c.error:.4f}  BIC {c.bic:9.1f}  {c.evidence}")
        if self.verdict is None:
            head = ("none (the model explains the measurement)" if self.explained else
                    "none (unexplained: no single effect of the library fits)")
        else:
            head = f"{self.verdict.candidate.action} {self.verdict.candidate.effect}"
            if self.next is not None:
                head += f", then {self.next.candidate.action} {self.next.candidate.effect}"
        lines.append("verdict: " + head)
        lines.append(self.statement())
        return "\n".join(lines)


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


# --- choosing ----------------------------------------------------------------------------


def simplicity(fit: CandidateFit) -> tuple:
    """Sort key among look-alikes: no parameter at a bound, one effect before two, a refit
    before an addition, fewer parameters, then BIC."""
    c = fit.candidate
    return (bool(fit.at_bound), c.n_blocks, c.action != "refit", fit.n_params, fit.bic)


def ties(fits: Sequence[CandidateFit], n: int) -> list[CandidateFit]:
    """The significant ``fits`` that explain the data as well as the best one, simplest
    first: their chi-square exceeds the lowest by at most :data:`CHI2_TIE` times the best
    fit's reduced chi-square (at least one), i.e. the measurement cannot tell them apart."""
    sig = [f for f in fits if f.significant]
    if not sig:
        return []
    best = min(sig, key=lambda f: f.chi2)
    s2 = max(1.0, best.chi2 / max(n - best.n_params, 1))
    return sorted((f for f in sig if f.chi2 - best.chi2 <= CHI2_TIE * s2), key=simplicity)


def choose(fits: Sequence[CandidateFit], n: int) -> tuple[CandidateFit | None,
                                                           list[CandidateFit]]:
    """The verdict among significant ``fits`` and its look-alikes (module docstring, 2)."""
    alike = ties(fits, n)
    if not alike:
        return None, []
    return alike[0], alike[1:]


def _against_nested(fit: CandidateFit, fits: list, n: int) -> CandidateFit:
    """A candidate that extends a simpler one stays significant only if it beats it too."""
    if not fit.significant or fit.candidate.nests is None:
        return fit
    simpler = [f for f in fits if f.candidate.effect == fit.candidate.nests
               and f.candidate.action == "add"]
    if not simpler:
        return fit
    s = min(simpler, key=lambda f: f.chi2)
    k = max(fit.n_params - s.n_params, 1)
    if f_test(s.chi2, fit.chi2, k, n, fit.n_params) < P_SIGNIFICANT:
        return fit
    return dataclasses.replace(fit, significant=False)


def _refine_by_simulation(problem: Problem, verdict: CandidateFit, base) -> CandidateFit:
    """The verdict re-fitted on simulations of the written model, so that its parameters,
    intervals and error are those of the model ``--write-model`` writes (what ``compare``
    shows); the first fit is kept when the refinement does not improve it.  A written model
    that appends to the baseline (or changes its delays) is simulated by composition onto
    the baseline's simulation (:meth:`~.problem.Problem.states_of`), not whole."""
    sim = Simulated(verdict.candidate, verdict.params)
    first = dataclasses.replace(verdict, error=misfit(problem.meas, sim.predict(
        problem, verdict.params)).error)
    if problem.model.linear and not verdict.candidate.expensive:
        # A linear block on a linear chain: the analytic prediction is the simulation's
        # (both are exact, measurement.py), so the fit needs no re-run.
        return first
    refined = fit_candidate(problem, sim, base.chi2, base.error)
    if refined is None or not refined.significant or refined.error > first.error:
        return first
    return dataclasses.replace(refined, candidate=verdict.candidate)


def _written_model_falls(verdict: CandidateFit, base) -> bool:
    """Whether the written model's error (the verdict's, after the simulated refit) falls as
    much as significance asks of a fit."""
    fall = base.error - verdict.error
    return fall >= MIN_FALL * base.error and fall >= MIN_FALL_ABS


# --- pairs -------------------------------------------------------------------------------


def _same_target(a: Candidate, b: Candidate) -> bool:
    if a.action == "refit" and b.action == "refit":
        return getattr(a, "index", None) == getattr(b, "index", None)
    return a.action == b.action == "add" and a.effect == b.effect


def fit_pairs(problem: Problem, fits: Sequence[CandidateFit], base,
              factories: Sequence[Factory] = PAIR_FACTORIES) -> list[CandidateFit]:
    """Pairs fitted jointly, each significant against its own first member alone, best
    first (by the look-alike order among ties).

    The first member alone is a compromise between the two effects (a delay refit that also
    takes a low-pass's lag), so a second member need not improve on it by itself: after an
    analytic first, every composable second is fitted jointly with it, from the first's
    values and the second's own (its single fit, and its fit on top of the first); after an
    expensive (simulated) first only the :data:`PAIR_SECONDS` seconds that improve on it.
    """
    n = problem.meas.real_dof
    firsts = [f for f in fits if f.significant][:PAIR_FIRSTS]
    if nonlinearity(problem)["detected"]:
        # Distortion says a nonlinear element is there: the best of each nonlinear effect
        # starts a pair (up to PAIR_NONLINEAR of them) when it improves on the baseline at
        # all, even where linear stand-ins fit the lines better alone (a rate limit whose
        # delay is missing removes less than MIN_FALL of the error by itself).
        seen: set = set()
        for f in sorted((f for f in fits if f.candidate.expensive
                         and f.candidate.action == "add" and f.plausible and not f.at_bound
                         and f.p_value < P_SIGNIFICANT), key=lambda f: f.chi2):
            if f.candidate.effect in seen or len(seen) >= PAIR_NONLINEAR:
                continue
            seen.add(f.candidate.effect)
            if f not in firsts:
                firsts.append(dataclasses.replace(f, significant=True))
    seconds_pool = [c for fac in factories for c in fac(problem) if not c.expensive]
    singles = {_member_key(f.candidate): f for f in fits}
    pairs = []
    for f in firsts:
        sub = problem.with_base(f.candidate.predict(problem, f.params))
        seconds = []
        for c in seconds_pool:
            if _same_target(c, f.candidate) or not composes_after(f.candidate, c):
                continue
            s = fit_candidate(sub, c, f.chi2, f.error)
            if s is None or not s.plausible:
                continue
            if f.candidate.expensive and not s.p_value < P_SIGNIFICANT:
                continue
            seconds.append(s)
        seconds.sort(key=lambda s: s.bic)
        if f.candidate.expensive:
            seconds = seconds[:PAIR_SECONDS]
        for s in seconds:
            own = singles.get(_member_key(s.candidate))
            starts = {f"1:{k}": v for k, v in f.params.items()}
            for k, v in s.params.items():
                alt = own.params.get(k) if own is not None else None
                starts[f"2:{k}"] = (v,) if alt is None or alt == v else (v, alt)
            pc = fit_candidate(problem, Pair(f.candidate, s.candidate, starts), base.chi2,
                               base.error)
            if pc is None:
                continue
            ok = (f_test(f.chi2, pc.chi2, s.n_params, n, pc.n_params) < P_SIGNIFICANT
                  and pc.significant)
            pairs.append(dataclasses.replace(pc, significant=ok))
    pairs = _unique_pairs(pairs)
    alike = ties(pairs, n)
    return alike + sorted((p for p in pairs if p.significant and p not in alike),
                          key=lambda p: p.bic)


def _member_key(c: Candidate) -> tuple:
    # Delays commute and add up: a refit of either delay block of a chain is the same story.
    index = None if c.action == "refit" and c.effect == "delay" else getattr(c, "index", None)
    return (c.action, c.effect, index,
            tuple(sorted(getattr(c, "fixed", {}).items())), getattr(c, "at", None))


def _unique_pairs(pairs: list[CandidateFit]) -> list[CandidateFit]:
    """One fit per pair of effects, whichever member was tried first (the better fit)."""
    best: dict = {}
    for p in pairs:
        key = frozenset((_member_key(p.candidate.first), _member_key(p.candidate.second)))
        if key not in best or p.chi2 < best[key].chi2:
            best[key] = p
    return list(best.values())


def _split_pair(problem: Problem, pf: CandidateFit,
                singles: Sequence[CandidateFit] = ()) -> tuple[CandidateFit, CandidateFit]:
    """The pair's members as fits of their own, with the pair's parameters; the member that
    explains most leads: the lower error of its own single fit (``singles``), else of the
    pair's member alone; ties: the refit, then fewer parameters."""
    pair: Pair = pf.candidate
    a, b = pair._split(pf.params)
    ci_a = {k[2:]: v for k, v in pf.ci95.items() if k.startswith("1:")}
    ci_b = {k[2:]: v for k, v in pf.ci95.items() if k.startswith("2:")}
    members = []
    for cand, vals, ci in ((pair.first, a, ci_a), (pair.second, b, ci_b)):
        err = misfit(problem.meas, cand.predict(problem, vals)).error
        members.append(CandidateFit(cand, vals, ci, err, pf.chi2, len(vals), pf.p_value,
                                    pf.bic, True, cand.evidence(problem, vals),
                                    tuple(cand.dofs(problem))))
    own = {}
    for f in singles:
        key = _member_key(f.candidate)
        if key not in own or f.error < own[key]:
            own[key] = f.error

    def alone(m: CandidateFit) -> float:
        return min(own.get(_member_key(m.candidate), math.inf), m.error)

    members.sort(key=lambda m: (round(alone(m), 12), m.candidate.action != "refit",
                                m.n_params))
    return members[0], members[1]


def _single_of(fits: Sequence[CandidateFit], member: CandidateFit) -> CandidateFit | None:
    """The significant single fit of the same candidate as a pair's ``member``."""
    key = _member_key(member.candidate)
    own = [f for f in fits if f.significant and _member_key(f.candidate) == key]
    return min(own, key=lambda f: f.error) if own else None


def _adds_an_effect(lead_error: float, pair_error: float) -> bool:
    """Whether the pair's second member removes, beyond its lead alone, as much of the
    error as an effect must remove to be named (:data:`MIN_FALL` of the lead's error and
    :data:`MIN_FALL_ABS`): else it only absorbs the misfit of the lead's shape."""
    fall = lead_error - pair_error
    return fall >= MIN_FALL * lead_error and fall >= MIN_FALL_ABS


# --- what separates look-alikes ----------------------------------------------------------


def discriminating_test(problem: Problem, verdict_model: Model,
                        others: Sequence[tuple[str, Model]],
                        host: Model | None = None) -> dict | None:
    """The experiment that tells ``verdict_model`` from the look-alike models ``others``.

    Linear: their responses in the driven DOF on a wide grid, from a quarter of the lowest
    line up to what can be commanded (:func:`~.experiment.command_limits`: the recording's
    setpoint and output Nyquist frequencies and the ``host``'s band); the band around the
    largest relative difference, where the difference exceeds :data:`DISCRIMINATE_SIGMAS`
    times the measurement's relative noise, preferably outside the tested band.  A separable
    test carries ``signal``: a multisine from the lowest tested line to the band's top that
    the platform can perform (Table 1), the scenario ``diagnose --write-test`` writes.
    Nonlinear: their describing functions at the tested lines for inputs 0.25 to 4 times the
    tested amplitude.
    """
    from stewart_emulator.analysis.diagnosis.experiment import (command_limits, signal_json,
                                                                test_signal)
    from stewart_emulator.errors import SignalError

    if not others:
        return None
    dof = problem.dof
    lo, hi = problem.band_hz()
    limits = command_limits(problem, host)
    noise = max(problem.relative_noise(), FLOOR)
    label, other = others[0]
    if not (verdict_model.linear and other.linear):
        out = _amplitude_test(problem, verdict_model, other, label, noise)
        out["limits"] = limits.to_json()
        return out
    f_top = max(limits.max_hz, hi)
    f = np.geomspace(lo / 4.0, f_top, 600)
    hv = verdict_model.frequency_response(f, dof)
    ha = other.frequency_response(f, dof)
    d = np.abs(hv - ha) / np.maximum(np.maximum(np.abs(hv), np.abs(ha)), 1e-12)
    thr = DISCRIMINATE_SIGMAS * noise
    outside = (f < lo) | (f > hi)
    pick = np.flatnonzero(outside & (d > thr))
    if pick.size == 0:
        pick = np.flatnonzero(d > thr)
    if pick.size == 0:
        k = int(np.argmax(d))
        return {"kind": "band", "band_hz": [float(f[max(k - 20, 0)]),
                                            float(f[min(k + 20, f.size - 1)])],
                "expected_difference": float(d[k]), "noise": noise, "versus": label,
                "separable": False, "limits": limits.to_json(),
                "text": (f"No test that can be commanded (up to {f[-1]:.3g} Hz) separates "
                         f"them: their responses differ by at most {100 * d[k]:.2g} % (near "
                         f"{f[k]:.3g} Hz), within {DISCRIMINATE_SIGMAS:g}x the noise "
                         f"({100 * noise:.2g} %).")}
    # The first octave-pair where the difference shows: from the first frequency (outside
    # the tested band when possible) where it beats the threshold, up to four times that.
    i0 = int(pick[0])
    if f[i0] > hi:
        i0 = max(i0, int(np.searchsorted(f, hi * 1.05)))
    i0 = min(i0, f.size - 1)
    span = np.flatnonzero((f >= f[i0]) & (f <= 4.0 * f[i0]))
    k = int(span[np.argmax(d[span])])
    band = [float(f[i0]), float(f[span[-1]])]
    gain_db = float(20 * np.log10(np.abs(hv[k]) / max(np.abs(ha[k]), 1e-300)))
    phase_deg = float(np.degrees(np.angle(hv[k] / ha[k])))
    out = {"kind": "band", "band_hz": band, "expected_difference": float(d[k]),
           "at_hz": float(f[k]), "gain_db": gain_db, "phase_deg": phase_deg,
           "noise": noise, "versus": label, "separable": True, "limits": limits.to_json(),
           "text": (f"To tell it from {label}, excite {band[0]:.3g}-{band[1]:.3g} Hz: the two "
                    f"differ by {100 * d[k]:.2g} % at {f[k]:.3g} Hz ({gain_db:+.2f} dB, "
                    f"{phase_deg:+.1f} deg), against a noise of {100 * noise:.2g} % per "
                    f"line.")}
    try:
        period = float(problem.meas.runs[0].exc.period_s)
        out["signal"] = signal_json(test_signal(dof, lo, band[1], period_s=period))
    except SignalError:
        pass
    return out


def fits_within_noise(chi2: float, n: int, p: float = P_SIGNIFICANT) -> bool:
    """Whether a model's chi-square passes the goodness-of-fit test at ``p`` (the level at
    which a candidate is significant): at most the ``1 - p`` point of chi-square with ``n``
    degrees of freedom.  Needs the calibrated line covariance (docs/statistics.md: two
    periods or more, finite degrees of freedom on every channel); then a model that passes is
    not extended (the candidates' F-tests would only chase the noise and
    the previous round's rounding)."""
    return bool(chi2 <= float(chi2_ppf(1.0 - p, max(n, 1))))


def _beyond_the_band(fits: Sequence[CandidateFit], verdict: CandidateFit | None,
                     n: int) -> list[CandidateFit]:
    """Look-alikes the measurement cannot place: candidates that fit as well as the verdict
    (within the tie of :func:`ties`, and beating the baseline) but run into a bound of their
    plausible region, e.g. a mode just above the highest line.  They are never the verdict;
    they are what a test beyond the tested band can tell apart (at most two, best first)."""
    if verdict is None:
        return []
    s2 = max(1.0, verdict.chi2 / max(n - verdict.n_params, 1))
    out = [f for f in fits if not f.significant and f.at_bound and f.plausible
           and f.p_value < P_SIGNIFICANT and f.chi2 - verdict.chi2 <= CHI2_TIE * s2
           and f.candidate is not verdict.candidate]
    return sorted(out, key=lambda f: f.chi2)[:2]


def _alternative_model(model: Model, alt: CandidateFit, dof: str) -> Model | None:
    """The model an alternative (a single or a pair) writes, both members applied."""
    try:
        return alt.candidate.apply(model, alt.params, dof)
    except Exception:  # noqa: BLE001 - an alternative that cannot be written is kept as it is
        return None


def equivalent(a: Model, b: Model, dof: str, band_hz: tuple[float, float],
               rel: float = 1e-4) -> bool:
    """Whether two linear models are one story: the same response in ``dof``, within ``rel``
    (1e-4: no test could tell them apart), at every frequency from a tenth of the lowest line
    to twenty times the highest (e.g. a refit of either of two delay blocks in series, a new
    delay block beside a refit one, a resonance of damping 0.7071 and a second-order
    Butterworth low-pass at its frequency)."""
    if not (a.linear and b.linear):
        return False
    f = np.geomspace(band_hz[0] / 10.0, band_hz[1] * 20.0, 400)
    ha, hb = a.frequency_response(f, dof), b.frequency_response(f, dof)
    return bool(np.max(np.abs(ha - hb) / np.maximum(np.abs(ha), 1e-300)) <= rel)


def _amplitude_test(problem: Problem, vm: Model, other: Model, label: str,
                    noise: float) -> dict:
    dof = problem.dof
    f = np.concatenate([ch.freq_hz for ch in problem.meas.channels
                        if ch.kind == "main" and ch.run == 0])
    a0 = problem.amplitude
    best = None
    for scale in (0.25, 0.5, 2.0, 4.0):
        hv = vm.frequency_response(f, dof, amplitude=a0 * scale)
        ha = other.frequency_response(f, dof, amplitude=a0 * scale)
        d = float(np.max(np.abs(hv - ha) / np.maximum(np.abs(hv), 1e-12)))
        if best is None or d > best[1]:
            best = (scale, d)
    scale, d = best
    return {"kind": "amplitude", "amplitude_scale": scale,
            "amplitude": float(a0 * scale), "expected_difference": d, "noise": noise,
            "versus": label, "separable": bool(d > DISCRIMINATE_SIGMAS * noise),
            "text": (f"To tell it from {label}, repeat the test at {scale:g}x the amplitude: "
                     f"their describing functions differ there by {100 * d:.2g} % (noise "
                     f"{100 * noise:.2g} %).")}


# --- the diagnosis -----------------------------------------------------------------------


def fit_library(problem: Problem, base, factories: Sequence[Factory]) -> list[CandidateFit]:
    """Every candidate of ``factories`` fitted and scored, significant first by BIC."""
    fits, costly = [], []
    for factory in factories:
        for cand in factory(problem):
            if cand.expensive:
                su = setup(problem, cand)
                if su is not None:
                    costly.append((cand, su))
                continue
            fit = fit_candidate(problem, cand, base.chi2, base.error)
            if fit is not None:
                fits.append(fit)
    # Simulated candidates: polish only the most promising by their start-grid cost.
    costly.sort(key=lambda cs: cs[1].grid_cost)
    for i, (cand, su) in enumerate(costly):
        fit = fit_candidate(problem, cand, base.chi2, base.error, su, polish=i < N_POLISH)
        if fit is not None:
            fits.append(fit)
    fits = [_against_nested(f, fits, problem.meas.real_dof) for f in fits]
    fits.sort(key=lambda f: (not f.significant, f.bic))
    return fits


def diagnose(meas: Measurement, model: Model, factories: Sequence[Factory] | None = None,
             pairs: bool = True, lookahead: bool | None = None,
             host: Model | None = None) -> Diagnosis:
    """Fit and score every candidate of the library on ``meas`` against ``model``; choose
    the verdict (module docstring).  ``lookahead`` is the former name of ``pairs``; ``host``
    (the host motion system, when known) bounds the discriminating test's band."""
    if lookahead is not None:
        pairs = lookahead
    problem = Problem.build(meas, model)
    base = misfit(meas, problem.base_pred)
    fits = fit_library(problem, base, CANDIDATE_FACTORIES if factories is None else factories)
    remaining, remaining_error = None, None
    calibrated = all(math.isfinite(ch.sigma_dof) for ch in meas.channels)
    if calibrated and fits_within_noise(base.chi2, meas.real_dof):
        # The model already fits within the measurement's uncertainty (the goodness-of-fit
        # test at the significance level): a candidate then only fine-tunes it (the last
        # digits of a parameter the previous round wrote, or a block that stands in for
        # them); the best is reported as the remaining misfit, not as an effect.
        tuned = [f for f in fits if f.significant]
        if tuned:
            best = min(tuned, key=lambda f: f.chi2)
            remaining, remaining_error = best, best.error
            fits = [dataclasses.replace(f, significant=False) if f in tuned else f
                    for f in fits]
    verdict, alts = choose(fits, meas.real_dof)
    alts = alts + _beyond_the_band(fits, verdict, meas.real_dof)
    nxt, pair_error = None, None
    n = meas.real_dof
    if pairs and verdict is not None and verdict.chi2 / max(n - verdict.n_params, 1) \
            > PAIR_CHI2:
        found = fit_pairs(problem, fits, base)
        if found and min(p.bic for p in found) < verdict.bic - BIC_TIE:
            best = found[0]
            lead, trail = _split_pair(problem, best, fits)
            single = _single_of(fits, lead)
            if single is not None and not _adds_an_effect(single.error, best.error):
                # The second member only absorbs the lead's shape misfit: the lead alone is
                # the verdict, the rest is reported as the remaining misfit.
                remaining, remaining_error = trail, best.error
                verdict = single
                alts = [f for f in ties(fits, n) if f.candidate is not single.candidate][:3]
            else:
                # Written in the order that lowers the error most at each step: the member
                # that alone, with the pair's values, leaves the smaller error goes first (the
                # lead by its own single fit can be the one that removes little by itself --
                # "add resonance: 0.51 -> 0.48, then refit delay: -> 0.024").
                verdict, nxt = sorted((lead, trail), key=lambda m: round(m.error, 12))
                pair_error = best.error
                verdict = dataclasses.replace(verdict, evidence=(
                    f"{verdict.evidence}; with {nxt.candidate.label()} next, the pair "
                    f"explains the data (error {best.error:.3g})"))
                alts = [p for p in ties(found, n) if p is not best][:3]
    if verdict is not None:
        if nxt is None:
            # A pair's lead keeps the pair's values: refitted alone it would take the second
            # member's share too (a rate limit refitted without its delay), and the next round,
            # which fits the second on top of it, would find a compromise.
            verdict = _refine_by_simulation(problem, verdict, base)
        if nxt is None and not _written_model_falls(verdict, base):
            # The written model must show the fall the fit promised (an analytic shortcut
            # can flatter a candidate next to a time-varying block): else try the next one.
            rest = [f for f in fits if f.significant and f.candidate is not verdict.candidate]
            verdict, alts = None, []
            for f in sorted(rest, key=simplicity):
                f = _refine_by_simulation(problem, f, base)
                if _written_model_falls(f, base):
                    verdict = f
                    break
        if verdict is not None:
            fits = [verdict] + [f for f in fits if f.candidate is not verdict.candidate]
    test = None
    if verdict is not None and alts:
        vm = verdict.candidate.apply(model, verdict.params, meas.dof)
        if nxt is not None:
            vm = nxt.candidate.apply(vm, nxt.params, meas.dof)
        # Look-alikes that are the same model as the verdict are one story, not alternatives.
        others = []
        for a in alts:
            am = _alternative_model(model, a, meas.dof)
            if am is None or not equivalent(vm, am, meas.dof, problem.band_hz()):
                others.append((a, am))
        alts = [a for a, _ in others]
        if others and others[0][1] is not None:
            test = discriminating_test(problem, vm, [(others[0][0].candidate.label(),
                                                      others[0][1])], host)
    return Diagnosis(meas.dof, base.error, base.reduced_chi2, tuple(fits), verdict,
                     nonlinearity(problem), model, tuple(alts), test, nxt, pair_error,
                     remaining, remaining_error, base.reduced_chi2_floor)
