"""Which physical effect is missing from a model: pluggable candidates, fitted and scored.

Each hypothesis is a :class:`Candidate` (PySINDy style: one small base class, the host never
special-cases a concrete one).  A candidate either *adds* an effect block to the model or
*refits* a parameter of a block the model already has.  For every candidate the host

1. fits its parameters jointly by weighted complex least squares on the measured channels
   (describing-function lines with their per-line standard errors, cross-axis lines,
   harmonics, DC; :mod:`stewart_emulator.analysis.compare`), on a log scale where the
   parameter's :class:`~stewart_emulator.core.blocks.ParamSpec` says so;
2. gives 95 % intervals from the Jacobian at the optimum (scaled by the residual variance
   when the fit is worse than the measurement's noise);
3. scores it with an F-test against the baseline (it pays for each parameter it adds) and
   ranks by BIC;
4. marks it significant only when the F-test rejects the baseline at ``P_SIGNIFICANT`` *and*
   it removes at least ``MIN_FALL`` of the baseline error (a practical effect size).

The verdict is the best significant candidate, or None when nothing beats the measurement's
uncertainty.  Linear candidates predict analytically (their response times the simulated
baseline); nonlinear ones (rate limit, backlash, hysteresis, friction) run the block in the
time domain on the simulated baseline output and are reduced like the measurement, so the
harmonics and the amplitude dependence they cause are part of the fit.

Candidate generators live in :data:`CANDIDATE_FACTORIES`: adding one = one class + one entry.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy import optimize, stats

from stewart_emulator.analysis.compare import misfit, weighted_residuals
from stewart_emulator.analysis.measurement import (Measurement, channel_value, predict_channels,
                                                   sensed_outputs, simulate_outputs,
                                                   simulate_states)
from stewart_emulator.core.blocks import Block, ParamSpec
from stewart_emulator.core.dofs import DOFS, dof_index, is_rotation
from stewart_emulator.core.effects.coupling import CrossBlock
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import EFFECTS

#: F-test p-value below which a candidate beats the measurement's uncertainty.
P_SIGNIFICANT = 1e-3
#: Smallest fraction of the baseline error a significant candidate must remove.
MIN_FALL = 0.25
#: Smallest absolute error fall of a significant candidate.
MIN_FALL_ABS = 0.004
#: Harmonic-channel chi-square p-value below which distortion counts as detected.
P_DISTORTION = 1e-4
#: Reduced chi-square of the baseline (line errors plus the modelling floor) up to which the
#: model counts as explaining the measurement.
EXPLAINED_CHI2 = 3.0
#: Simulated (expensive) candidates polished to their optimum; the others are scored at the
#: best point of their start grid.
N_POLISH = 3


# --- the problem -----------------------------------------------------------------------------


@dataclass
class Problem:
    """A model against a measurement, with the baseline prediction cached."""

    meas: Measurement
    model: Model
    base_outputs: list = field(default_factory=list)
    base_pred: list = field(default_factory=list)
    base_states: list = field(default_factory=list)
    nonlin: dict | None = None

    @classmethod
    def build(cls, meas: Measurement, model: Model) -> "Problem":
        states = [simulate_states(model, r) for r in meas.runs]
        outs = [sensed_outputs(r, st) for r, st in zip(meas.runs, states)]
        j = dof_index(meas.dof)
        main = [tuple(x[:, j] for x in st) for st in states]
        return cls(meas, model, outs, predict_channels(meas, outs), main)

    @property
    def dof(self) -> str:
        return self.meas.dof

    def output_domain(self, dof: str) -> str | None:
        run = self.meas.runs[0]
        return run.out[dof][2] if dof in run.out else None

    def measured_dofs(self) -> tuple[str, ...]:
        return tuple(d for d in DOFS if d in self.meas.runs[0].out)

    def replace_main(self, main_outputs: Sequence[tuple]) -> list[np.ndarray]:
        """Channel values with the driven DOF's simulated output replaced per run."""
        pred = []
        for ch, base in zip(self.meas.channels, self.base_pred):
            if ch.out_dof != self.dof:
                pred.append(base)
                continue
            outs = dict(self.base_outputs[ch.run])
            outs[self.dof] = main_outputs[ch.run]
            pred.append(channel_value(self.meas, ch, outs))
        return pred

    def resimulate(self, model: Model) -> list[np.ndarray]:
        return predict_channels(self.meas, [simulate_outputs(model, r) for r in self.meas.runs])


# --- candidates ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    """A fitted parameter: name, spec (bounds, log scale) and starting values."""

    name: str
    spec: ParamSpec
    starts: tuple[float, ...]


class Candidate:
    """One hypothesis about what the model misses.  Subclasses give the five methods."""

    effect: str = ""
    action: str = "add"
    #: Effect of a simpler candidate this one extends (it must beat that one too).
    nests: str | None = None
    #: Each prediction runs a simulation: the host polishes only the best start point.
    expensive: bool = False
    #: Least-squares evaluations when an expensive candidate is polished.
    polish_nfev: int = 10

    def params(self, problem: Problem) -> tuple[Param, ...]:
        """The parameters to fit, with starting values."""
        raise NotImplementedError

    def predict(self, problem: Problem, values: dict) -> list[np.ndarray]:
        """Channel values (aligned with ``problem.meas.channels``) under this hypothesis."""
        raise NotImplementedError

    def apply(self, model: Model, values: dict, dof: str) -> Model:
        """``model`` with the hypothesis applied (what ``--write-model`` writes)."""
        raise NotImplementedError

    def evidence(self, problem: Problem, values: dict) -> str:
        """One sentence of evidence for the fitted hypothesis."""
        raise NotImplementedError

    def report_params(self, values: dict) -> dict:
        """Parameters shown in the JSON (defaults to the fitted ones)."""
        return dict(values)

    def plausible(self, problem: Problem, values: dict) -> bool:
        """Whether the fitted values show the effect's own signature in the measured band
        (a candidate that only mimics another one there is never the verdict)."""
        return True

    @property
    def structure_cost(self) -> int:
        """Extra BIC parameters for changing the model's structure (adding a block)."""
        return 1 if self.action == "add" else 0

    def dofs(self, problem: Problem) -> list[str]:
        return [problem.dof]


def _block_starts(spec: ParamSpec, guess: float | None = None) -> tuple[float, ...]:
    g = guess if guess is not None else (spec.guess if spec.guess is not None else 1.0)
    if spec.log:
        return tuple(v for v in (g / 4, g, g * 4) if spec.lo < v < spec.hi) or (g,)
    return (g,)


class AddLinear(Candidate):
    """Append a linear single-DOF block at the end of the driven DOF's chain."""

    def __init__(self, cls: type[Block], fixed: dict | None = None,
                 starts: dict | None = None) -> None:
        self.cls, self.effect = cls, cls.effect
        self.fixed = dict(fixed or {})
        self.start_values = dict(starts or {})

    def params(self, problem):
        return tuple(Param(n, s, self.start_values.get(n) or _block_starts(s))
                     for n, s in self.cls.PARAMS.items() if n not in self.fixed)

    def block(self, values: dict, dof: str) -> Block:
        return self.cls(dofs=[dof], **{**self.fixed, **values})

    def predict(self, problem, values):
        b = self.block(values, problem.dof)
        pred = []
        for ch, base in zip(problem.meas.channels, problem.base_pred):
            pred.append(base * b.frequency_response(ch.freq_hz) if ch.out_dof == problem.dof
                        else base)
        return pred

    def apply(self, model, values, dof):
        return model.with_block(self.block(values, dof))

    def report_params(self, values):
        return {**self.fixed, **values}

    def plausible(self, problem, values):
        return _in_band(problem, values) and values.get("damping", 0.0) < PEAK_DAMPING \
            if self.effect == "resonance" else _in_band(problem, values)

    def evidence(self, problem, values):
        return EVIDENCE.get(self.effect, _generic_evidence)(problem, self, values)


#: A resonance above this damping ratio has no magnitude peak (it is a low-pass).
PEAK_DAMPING = 1.0 / math.sqrt(2.0)
#: Corner frequencies must lie within [lowest line / BAND, highest line * BAND] to be seen.
BAND = 2.5
CORNER_PARAMS = ("freq_hz", "fc_hz", "fb_hz")


def _in_band(problem: Problem, values: dict) -> bool:
    """Every corner frequency of ``values`` lies where the measured lines can show it."""
    f = np.concatenate([ch.freq_hz for ch in problem.meas.channels if ch.kind == "main"])
    lo, hi = float(f.min()) / BAND, float(f.max()) * BAND
    return all(lo <= values[n] <= hi for n in CORNER_PARAMS if n in values)


class Refit(Candidate):
    """Re-estimate the parameters of block ``index`` of the model for the driven DOF."""

    action = "refit"

    def __init__(self, index: int, block: Block, names: tuple[str, ...]) -> None:
        self.index, self.old, self.effect, self.names = index, block, block.effect, names
        self._pre: list | None = None  # simulated chain before a nonlinear block, per run
        self._pre_key: int | None = None

    def params(self, problem):
        return tuple(Param(n, self.old.PARAMS[n], self._starts(n)) for n in self.names)

    def _starts(self, name: str) -> tuple[float, ...]:
        spec, now = self.old.PARAMS[name], getattr(self.old, name)
        if self.old.linear or not spec.log:
            return _block_starts(spec, now)
        # A simulated refit keeps only its best start: give it a wide grid to choose from.
        return tuple(v for v in now * np.geomspace(0.1, 3.0, 9) if spec.lo < v < spec.hi)

    def new_block(self, values: dict, dof: str) -> Block:
        return self.old.with_dofs([dof]).with_params(**values)

    @property
    def expensive(self) -> bool:  # type: ignore[override]
        return not self.old.linear or isinstance(self.old, CrossBlock)

    def predict(self, problem, values):
        new = self.new_block(values, problem.dof)
        if not self.old.linear and self._split(problem) is not None:
            return self._predict_nonlinear(problem, new)
        if not (self.old.linear and not isinstance(self.old, CrossBlock)):
            return problem.resimulate(self.apply(problem.model, values, problem.dof))
        pred = []
        for ch, base in zip(problem.meas.channels, problem.base_pred):
            if ch.out_dof != problem.dof:
                pred.append(base)
                continue
            old = self.old.frequency_response(ch.freq_hz, dof=problem.dof)
            ratio = np.where(np.abs(old) > 1e-12, new.frequency_response(
                ch.freq_hz, dof=problem.dof) / np.where(np.abs(old) > 1e-12, old, 1.0), 1.0)
            pred.append(base * ratio)
        return pred

    def apply(self, model, values, dof):
        return _split_replace(model, self.index, self.new_block(values, dof), dof)

    def _split(self, problem) -> tuple[Model, list[Block]] | None:
        """The chain before this block (with every delay) and the linear blocks after it,
        when the blocks after it are all linear single-DOF (else None)."""
        blocks = problem.model.blocks
        after = [b for b in blocks[self.index + 1:] if problem.dof in b.dofs and not b.delay_s]
        if any(not b.linear or isinstance(b, CrossBlock) for b in after):
            return None
        delays = [b for b in blocks[self.index + 1:] if b.delay_s]
        return Model("pre", tuple(blocks[:self.index]) + tuple(delays)), after

    def _predict_nonlinear(self, problem, new: Block) -> list[np.ndarray]:
        pre, after = self._split(problem)
        key = id(problem)
        if self._pre_key != key:
            j = dof_index(problem.dof)
            self._pre = [tuple(x[:, j] for x in simulate_states(pre, r))
                         for r in problem.meas.runs]
            self._pre_key = key
        mains = [_sensed(run, problem.dof, _through(new, run.sim_dt_s, states))
                 for run, states in zip(problem.meas.runs, self._pre)]
        pred = problem.replace_main(mains)
        for i, ch in enumerate(problem.meas.channels):
            if ch.out_dof == problem.dof:
                for b in after:
                    pred[i] = pred[i] * b.frequency_response(ch.freq_hz, dof=problem.dof)
        return pred

    def evidence(self, problem, values):
        olds = ", ".join(f"{n} {getattr(self.old, n):.4g}" for n in values)
        news = ", ".join(f"{n} {v:.4g}" for n, v in values.items())
        lead = EVIDENCE.get(self.effect)
        head = lead(problem, self, values) if lead else f"the {self.effect} block is mis-set"
        return f"{head}: {news} fits, not {olds}"


def _split_replace(model: Model, index: int, new: Block, dof: str) -> Model:
    """Replace block ``index`` for ``dof`` only (the block keeps its other DOFs)."""
    old = model.blocks[index]
    others = [d for d in old.dofs if d != dof]
    if isinstance(old, CrossBlock) or not others:
        return model.replace_block(index, new)
    return model.replace_block(index, old.with_dofs(others)).with_block(new, index + 1)


class AddBias(Candidate):
    """A constant offset of the driven DOF's output (shows in the DC line only)."""

    effect = "bias"

    def params(self, problem):
        spec = EFFECTS["bias"].PARAMS["offset_m"]
        return (Param("offset_m", spec, (self._start(problem),)),)

    def _start(self, problem):
        for ch, base in zip(problem.meas.channels, problem.base_pred):
            if ch.kind == "dc":
                return float((ch.measured - base).real[0])
        return 0.0

    def predict(self, problem, values):
        return [base + values["offset_m"] if ch.kind == "dc" else base
                for ch, base in zip(problem.meas.channels, problem.base_pred)]

    def apply(self, model, values, dof):
        return model.with_block(EFFECTS["bias"](dofs=[dof], **values))

    def evidence(self, problem, values):
        unit = "mrad" if is_rotation(problem.dof) else "mm"
        return (f"the output's mean sits {1e3 * values['offset_m']:+.2f} {unit} from the "
                f"model's at every period while the lines agree: a static bias or sag")


class AddCross(Candidate):
    """A two-DOF mixing block from the driven DOF into measured DOF ``to``."""

    def __init__(self, cls: type[CrossBlock], to: str) -> None:
        self.cls, self.effect, self.to = cls, cls.effect, to
        self.name = next(iter(cls.PARAMS))

    def params(self, problem):
        spec = self.cls.PARAMS[self.name]
        return (Param(self.name, spec, (self._start(problem),)),)

    def _start(self, problem):
        num = den = 0.0
        for ch, base in zip(problem.meas.channels, problem.base_pred):
            if ch.kind == "cross" and ch.out_dof == self.to:
                main = self._main(problem, ch.run)
                num += float(np.sum(np.real(np.conj(main) * (ch.measured - base))))
                den += float(np.sum(np.abs(main) ** 2))
        k = num / den if den > 0 else 0.0
        return math.asin(max(min(k, 0.49), -0.49)) if self.name == "angle_rad" else k

    def _main(self, problem, run):
        for ch, base in zip(problem.meas.channels, problem.base_pred):
            if ch.kind == "main" and ch.run == run:
                return base
        raise KeyError(run)

    def block(self, values, dof):
        return self.cls(dofs=[dof, self.to], **values)

    def dofs(self, problem):
        return [problem.dof, self.to]

    def predict(self, problem, values):
        b = self.block(values, problem.dof)
        pred = []
        for ch, base in zip(problem.meas.channels, problem.base_pred):
            if ch.kind == "cross" and ch.out_dof == self.to:
                pred.append(base + b.cross_response(ch.freq_hz, problem.dof, self.to)
                            * self._main(problem, ch.run))
            elif ch.out_dof == problem.dof:
                pred.append(base * b.frequency_response(ch.freq_hz, dof=problem.dof))
            else:
                pred.append(base)
        return pred

    def apply(self, model, values, dof):
        return model.with_block(self.block(values, dof))

    def evidence(self, problem, values):
        return EVIDENCE.get(self.effect, _generic_evidence)(problem, self, values)


class AddNonlinear(Candidate):
    """A nonlinear single-DOF block, run in the time domain.

    ``at="output"`` appends it to the chain (it acts on the simulated baseline output);
    ``at="input"`` puts it first (on the setpoint, before a linear chain whose analytic
    response then carries its output to the measured lines).
    """

    expensive = True

    def __init__(self, cls: type[Block], starts: Callable[[Problem], dict],
                 fixed_from: Callable[[Problem], dict] | None = None,
                 at: str = "output") -> None:
        self.cls, self.effect, self.at = cls, cls.effect, at
        self.nests = "resonance" if cls.effect == "friction" else None
        self.start_fn, self.fixed_fn = starts, fixed_from
        self._fixed: dict = {}

    def params(self, problem):
        self._fixed = self.fixed_fn(problem) if self.fixed_fn else {}
        starts = self.start_fn(problem)
        return tuple(Param(n, self.cls.PARAMS[n], tuple(starts[n])) for n in starts)

    def block(self, values, dof):
        return self.cls(dofs=[dof], **{**self._fixed, **values})

    def predict(self, problem, values):
        b = self.block(values, problem.dof)
        if self.at == "input":
            return self._predict_at_input(problem, b)
        mains = [_sensed(run, problem.dof, _through(b, run.sim_dt_s, states))
                 for run, states in zip(problem.meas.runs, problem.base_states)]
        return problem.replace_main(mains)

    def _predict_at_input(self, problem, b: Block) -> list[np.ndarray]:
        j = dof_index(problem.dof)
        outs = [{problem.dof: _sensed(r, problem.dof, _through(
            b, r.sim_dt_s, (r.sim_u[:, j], r.sim_v[:, j], r.sim_a[:, j])))}
            for r in problem.meas.runs]
        pred = []
        for ch, base in zip(problem.meas.channels, problem.base_pred):
            if ch.out_dof != problem.dof:
                pred.append(base)
                continue
            h = problem.model.frequency_response(ch.freq_hz, problem.dof)
            pred.append(channel_value(problem.meas, ch, outs[ch.run]) * h)
        return pred

    def apply(self, model, values, dof):
        return model.with_block(self.block(values, dof), 0 if self.at == "input" else None)

    def report_params(self, values):
        return {**self._fixed, **values}

    def evidence(self, problem, values):
        where = " (at the chain's input)" if self.at == "input" else ""
        return EVIDENCE.get(self.effect, _generic_evidence)(problem, self, values) + where


def _sensed(run, dof: str, states: tuple) -> tuple:
    """One DOF's simulated ``(pos, vel, acc)`` as its output reads it: ``(t_s, x, domain)``."""
    t_o, _, dom = run.out[dof]
    return t_o, run.sense(dof, *states), dom


def _through(block: Block, dt_s: float, states: tuple) -> tuple[np.ndarray, ...]:
    """Run ``block`` on simulated ``(pos, vel, acc)`` of one DOF (on the simulation grid);
    return its ``(pos, vel, acc)``."""
    pos, vel, acc = states
    out = block.simulate(dt_s, pos[:, None], vel[:, None], acc[:, None])
    return tuple(x[:, 0] for x in out)


# --- the candidate library -------------------------------------------------------------------


def _input_speed(problem: Problem) -> float:
    run = problem.meas.runs[0]
    u = run.u[:, dof_index(problem.dof)]
    return float(np.max(np.abs(np.gradient(u, run.dt_s))))


def _rate_limit_starts(problem):
    v = _input_speed(problem)
    return {"max_rate": tuple(v * np.geomspace(0.05, 0.95, 9))}


def _play_starts(problem):
    a = problem.meas.runs[0].amplitude
    return {"width": tuple(a * np.geomspace(0.01, 1.0, 9))}


def _friction_fixed(problem):
    return {"damping": 0.7}


def _friction_starts(problem):
    a = problem.meas.runs[0].amplitude
    return {"freq_hz": (6.0,),
            "coulomb": tuple(a * (2 * math.pi * 6.0) ** 2 * np.geomspace(0.01, 0.5, 4))}


def linear_factory(problem: Problem) -> list[Candidate]:
    """Add every linear single-DOF effect the driven DOF's chain does not have yet."""
    have = {b.effect for b in problem.model.blocks_for(problem.dof)}
    out: list[Candidate] = []
    for name, cls in EFFECTS.items():
        if name in have or not cls.linear or issubclass(cls, CrossBlock) or name == "bias":
            continue
        if not hasattr(cls, "state_space") and name not in ("delay", "sample_hold"):
            continue
        if "order" in cls.PARAMS:
            out.extend(AddLinear(cls, {"order": o}) for o in (1, 2))
        elif name == "resonance":
            out.append(AddLinear(cls, starts={"freq_hz": (3.0, 6.0, 10.0),
                                              "damping": (0.15, 0.5)}))
        elif name == "actuator_inertia":
            out.append(AddLinear(cls, starts={"freq_hz": (5.0, 10.0), "damping": (0.5,),
                                              "mass_ratio": (0.3, 1.0)}))
        else:
            out.append(AddLinear(cls))
    return out


def refit_factory(problem: Problem) -> list[Candidate]:
    """Re-estimate each parameterised block of the driven DOF's chain."""
    out: list[Candidate] = []
    for i, b in enumerate(problem.model.blocks):
        if problem.dof not in b.dofs or isinstance(b, CrossBlock):
            continue
        names = tuple(n for n, s in b.PARAMS.items() if not s.integer)
        if names and b.effect != "full_dynamics":
            out.append(Refit(i, b, names))
    return out


def bias_factory(problem: Problem) -> list[Candidate]:
    have = any(b.effect == "bias" for b in problem.model.blocks_for(problem.dof))
    has_dc = any(ch.kind == "dc" for ch in problem.meas.channels)
    return [AddBias()] if has_dc and not have else []


def cross_factory(problem: Problem) -> list[Candidate]:
    """Coupling on pose outputs; on rate/acceleration (IMU) outputs misalignment for same-kind
    pairs, lever arm for rotation -> translation, coupling for translation -> rotation."""
    out: list[Candidate] = []
    for to in problem.measured_dofs():
        if to == problem.dof:
            continue
        same = is_rotation(to) == is_rotation(problem.dof)
        sensor = problem.output_domain(to) != "position"
        if not sensor or (not same and not is_rotation(problem.dof)):
            name = "coupling"
        elif same:
            name = "misalignment"
        else:
            name = "lever_arm"
        if name in EFFECTS:
            out.append(AddCross(EFFECTS[name], to))
    return out


def nonlinear_factory(problem: Problem) -> list[Candidate]:
    """Nonlinear effects, offered only when distortion or amplitude dependence is seen."""
    if not nonlinearity(problem)["detected"]:
        return []
    have = {b.effect for b in problem.model.blocks_for(problem.dof)}
    table = {"rate_limit": (_rate_limit_starts, None), "backlash": (_play_starts, None),
             "hysteresis": (_play_starts, None),
             "friction": (_friction_starts, _friction_fixed)}
    chain = problem.model.blocks_for(problem.dof)
    places = ("output", "input") if all(
        b.linear and not isinstance(b, CrossBlock) for b in chain) else ("output",)
    return [AddNonlinear(EFFECTS[n], s, f, at) for n, (s, f) in table.items()
            if n in EFFECTS and n not in have for at in places]


#: The candidate library: each entry makes candidates for a problem.
CANDIDATE_FACTORIES: list[Callable[[Problem], list[Candidate]]] = [
    refit_factory, linear_factory, bias_factory, cross_factory, nonlinear_factory]
#: what the lookahead tries as the second of two effects (see :func:`_lookahead`)
LOOKAHEAD_FACTORIES: list[Callable[[Problem], list[Candidate]]] = [refit_factory, linear_factory]


# --- evidence sentences ----------------------------------------------------------------------


def _generic_evidence(problem, cand, values):
    cls = EFFECTS.get(cand.effect)
    what = cls.summary if cls is not None else cand.effect
    vals = ", ".join(f"{k} = {v:.4g}" for k, v in values.items())
    return f"the residual has the shape of {what} ({vals})"


def _ev_delay(problem, cand, values):
    old = getattr(cand, "old", None)
    extra = values["tau_s"] - (old.tau_s if old is not None else 0.0)
    return (f"phase lag grows linearly with frequency: {1e3 * extra:+.1f} ms of unmodelled "
            f"delay")


def _ev_gain(problem, cand, values):
    return f"magnitude off by a constant factor {values['k']:.3f} at every line, phase unchanged"


def _ev_platform_filter(problem, cand, values):
    return (f"magnitude and phase roll off like a double pole at {values['fb_hz']:.2f} Hz")


def _ev_lowpass(problem, cand, values):
    return (f"extra roll-off and phase lag rising towards {values['fc_hz']:.2f} Hz: an "
            f"unmodelled low-pass")


def _ev_resonance(problem, cand, values):
    return (f"magnitude peak and extra phase drop near {values['freq_hz']:.2f} Hz "
            f"(damping {values['damping']:.2f})")


def _ev_washout(problem, cand, values):
    return (f"low lines attenuated with phase lead, fading above {values['fc_hz']:.3f} Hz: "
            f"a washout high-pass")


def _ev_sample_hold(problem, cand, values):
    return (f"sinc-shaped droop with half a period of lag: a sample-and-hold every "
            f"{1e3 * values['period_s']:.1f} ms")


def _ev_actuator_inertia(problem, cand, values):
    low = values["freq_hz"] / math.sqrt(1 + values["mass_ratio"])
    return (f"a mode lowered to {low:.2f} Hz with first-order roll-off: actuator mass ratio "
            f"{values['mass_ratio']:.2f} on a {values['freq_hz']:.2f} Hz servo")


def _ev_coupling(problem, cand, values):
    return (f"{cand.to} responds at the {problem.dof} lines with {values['k']:.4g} of the "
            f"driven response: cross-axis coupling")


def _ev_misalignment(problem, cand, values):
    return (f"{cand.to} reads {math.sin(values['angle_rad']):.4f} of {problem.dof}: sensor axes "
            f"turned by {math.degrees(values['angle_rad']):.2f} deg")


def _ev_lever_arm(problem, cand, values):
    return (f"{cand.to} acceleration follows {problem.dof} angular acceleration: IMU lever arm "
            f"{values['r_m']:.3f} m")


def _ev_rate_limit(problem, cand, values):
    return (f"gain drops at the fast lines and odd harmonics appear: output rate saturates at "
            f"{values['max_rate']:.4g}")


def _ev_backlash(problem, cand, values):
    return (f"amplitude-dependent gain loss and lag with flat-topped odd harmonics: play of "
            f"{values['width']:.4g}")


def _ev_hysteresis(problem, cand, values):
    return (f"a lag that shrinks with amplitude and slightly raised gain: hysteresis loop of "
            f"{values['width']:.4g}")


def _ev_friction(problem, cand, values):
    return (f"small-amplitude lines stick and odd harmonics appear: Coulomb friction "
            f"{values['coulomb']:.3g} on a {values.get('freq_hz', 0):.2f} Hz servo")


EVIDENCE: dict[str, Callable] = {
    "delay": _ev_delay, "gain": _ev_gain, "platform_filter": _ev_platform_filter,
    "lowpass": _ev_lowpass, "resonance": _ev_resonance, "washout": _ev_washout,
    "sample_hold": _ev_sample_hold, "actuator_inertia": _ev_actuator_inertia,
    "coupling": _ev_coupling, "misalignment": _ev_misalignment, "lever_arm": _ev_lever_arm,
    "rate_limit": _ev_rate_limit, "backlash": _ev_backlash, "hysteresis": _ev_hysteresis,
    "friction": _ev_friction}


# --- fitting and scoring ---------------------------------------------------------------------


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

    def to_json(self) -> dict:
        c = self.candidate
        return {"effect": c.effect, "action": c.action, "dofs": list(self.dofs),
                "params": _clean(c.report_params(self.params)),
                "ci95": {k: [_finite(v[0]), _finite(v[1])] for k, v in self.ci95.items()},
                "error": float(self.error), "significant": bool(self.significant),
                "p_value": float(self.p_value), "bic": float(self.bic),
                "evidence": self.evidence}


def _finite(v: float) -> float | None:
    """JSON has no infinity: an unbounded interval end is null."""
    return float(v) if math.isfinite(v) else None


def _clean(d: dict) -> dict:
    return {k: (int(v) if float(v).is_integer() and k == "order" else float(v))
            for k, v in d.items()}


def _to_z(spec: ParamSpec, v: float) -> float:
    return math.log(max(v, 1e-300)) if spec.log else v


def _from_z(spec: ParamSpec, z: float) -> float:
    return math.exp(min(max(z, -700.0), 700.0)) if spec.log else z


def _z_bounds(spec: ParamSpec) -> tuple[float, float]:
    lo, hi = spec.lo, spec.hi
    if spec.log:
        lo = math.log(lo) if lo > 0 else math.log(1e-9)
        hi = math.log(hi) if math.isfinite(hi) else math.log(1e9)
    eps = 1e-9 * max(1.0, abs(hi - lo)) if math.isfinite(hi - lo) else 1e-9
    return (lo + eps if math.isfinite(lo) else -1e9, hi - eps if math.isfinite(hi) else 1e9)


def _start_points(params: tuple[Param, ...]) -> list[np.ndarray]:
    grids = [[_to_z(p.spec, s) for s in p.starts] for p in params]
    pts = np.array(np.meshgrid(*grids, indexing="ij")).reshape(len(params), -1).T
    return [np.asarray(p, float) for p in pts]


@dataclass
class _Setup:
    """A candidate's parameters, bounds, residual function and start points."""

    params: tuple
    lo: tuple
    hi: tuple
    values: Callable
    resid: Callable
    starts: list
    grid_cost: float = math.inf
    bracket: tuple[float, float] | None = None


def _setup(problem: Problem, cand: Candidate) -> _Setup | None:
    params = cand.params(problem)
    if not params:
        return None
    lo, hi = zip(*(_z_bounds(p.spec) for p in params))

    def values(z):
        return {p.name: _from_z(p.spec, float(zi)) for p, zi in zip(params, z)}

    def resid(z):
        try:
            return weighted_residuals(problem.meas, cand.predict(problem, values(z)))
        except (ValueError, FloatingPointError, ZeroDivisionError):
            return np.full(problem.meas.real_dof, 1e6)

    starts = [np.clip(z0, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
              for z0 in _start_points(params)]
    su = _Setup(params, lo, hi, values, resid, starts)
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


def _scalar_search(su: _Setup, n_fine: int = 7) -> float:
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
                  base_error: float, setup: _Setup | None = None,
                  polish: bool = True) -> CandidateFit | None:
    """Fit, bound and score one candidate; None when it cannot be evaluated.

    ``polish=False`` scores an expensive candidate at the best point of its start grid
    (one least-squares step, for the Jacobian) instead of iterating to the optimum.
    """
    su = setup or _setup(problem, cand)
    if su is None:
        return None
    nfev = (cand.polish_nfev if polish else 1) if cand.expensive else 400
    starts = su.starts
    if cand.expensive and polish and su.bracket is not None:
        # A simulated one-parameter cost is rough (ticks, knocks): search it without
        # derivatives between the best grid point's neighbours, then one step for the Jacobian.
        starts, nfev = [np.array([_scalar_search(su)])], 1
    best = None
    for z0 in starts:
        try:
            res = optimize.least_squares(su.resid, z0, bounds=(su.lo, su.hi), x_scale=1.0,
                                         max_nfev=nfev, diff_step=1e-3)
        except ValueError:
            continue
        if best is None or res.cost < best.cost:
            best = res
    if best is None:
        return None
    return _score(problem, cand, su.params, best, su.values, base_chi2, base_error)


def _score(problem, cand, params, res, values, base_chi2, base_error) -> CandidateFit:
    vals = values(res.x)
    pred = cand.predict(problem, vals)
    mf = misfit(problem.meas, pred)
    n, k = problem.meas.real_dof, len(params)
    scale = max(1.0, mf.chi2 / max(n - k, 1))
    ci = _intervals(params, res, scale)
    drop = max(base_chi2 - mf.chi2, 0.0)
    f_stat = (drop / k) / max(mf.chi2 / max(n - k, 1), 1e-300)
    p_value = float(stats.f.sf(f_stat, k, max(n - k, 1)))
    fall = base_error - mf.error
    sig = (p_value < P_SIGNIFICANT and fall >= MIN_FALL * base_error and fall >= MIN_FALL_ABS
           and cand.plausible(problem, vals))
    bic = mf.chi2 + (k + cand.structure_cost) * math.log(max(n, 2))
    return CandidateFit(cand, vals, ci, mf.error, mf.chi2, k, p_value, bic, sig,
                        cand.evidence(problem, vals), tuple(cand.dofs(problem)))


def _intervals(params, res, scale) -> dict:
    j = np.asarray(res.jac, dtype=float)
    try:
        cov = np.linalg.pinv(j.T @ j) * scale
    except np.linalg.LinAlgError:
        cov = np.full((len(params), len(params)), np.inf)
    out = {}
    for i, p in enumerate(params):
        half = 1.96 * math.sqrt(max(cov[i, i], 0.0)) if np.isfinite(cov[i, i]) else math.inf
        z = float(res.x[i])
        lo, hi = _from_z(p.spec, z - half), _from_z(p.spec, z + half)
        out[p.name] = (lo, hi) if math.isfinite(half) else (-math.inf, math.inf)
    return out


class _Simulated(Candidate):
    """A fitted candidate re-fitted with the whole written model simulated (transients of
    slow blocks, interactions with nonlinear ones), starting from its fitted values."""

    expensive = True
    polish_nfev = 6

    def __init__(self, inner: Candidate, values: dict) -> None:
        self.inner, self.values = inner, dict(values)
        self.effect, self.action, self.nests = inner.effect, inner.action, inner.nests

    @property
    def structure_cost(self) -> int:  # type: ignore[override]
        return self.inner.structure_cost

    def params(self, problem):
        return tuple(Param(p.name, p.spec, (self.values[p.name],))
                     for p in self.inner.params(problem))

    def predict(self, problem, values):
        return problem.resimulate(self.inner.apply(problem.model, values, problem.dof))

    def apply(self, model, values, dof):
        return self.inner.apply(model, values, dof)

    def evidence(self, problem, values):
        return self.inner.evidence(problem, values)

    def report_params(self, values):
        return self.inner.report_params(values)

    def plausible(self, problem, values):
        return self.inner.plausible(problem, values)

    def dofs(self, problem):
        return self.inner.dofs(problem)


def _refine_by_simulation(problem: Problem, verdict: CandidateFit, base) -> CandidateFit:
    """The verdict re-fitted on simulations of the written model, so that its parameters,
    intervals and error are those of the model ``--write-model`` writes (what ``compare``
    shows); the first fit is kept when the refinement does not improve it."""
    sim = _Simulated(verdict.candidate, verdict.params)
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
    f_stat = (max(s.chi2 - fit.chi2, 0.0) / k) / max(fit.chi2 / max(n - fit.n_params, 1), 1e-300)
    if float(stats.f.sf(f_stat, k, max(n - fit.n_params, 1))) < P_SIGNIFICANT:
        return fit
    return dataclasses.replace(fit, significant=False)


# --- nonlinearity ------------------------------------------------------------------------


def nonlinearity(problem: Problem) -> dict:
    """Distortion at the harmonics beyond the baseline's, and amplitude dependence.

    ``distortion_ratio``: RMS of the measured harmonic lines (position domain, over the mean
    input line amplitude) over the mean driven gain.  ``detected`` when the harmonics (or the
    change of gain between two runs at different amplitudes) beat their uncertainty.
    """
    if problem.nonlin is not None:
        return problem.nonlin
    chi2 = dof = 0.0
    ratios = []
    for ch, base in zip(problem.meas.channels, problem.base_pred):
        if ch.kind != "harmonic":
            continue
        s2 = ch.sigma ** 2 + (0.1 * 0.005 * ch.ref) ** 2
        chi2 += float(np.sum(2 * np.abs(ch.measured - base) ** 2 / s2))
        dof += 2 * ch.freq_hz.size
        ratios.append(float(np.sqrt(np.mean(np.abs(ch.measured) ** 2)) / ch.ref[0]))
    p_harm = float(stats.chi2.sf(chi2, dof)) if dof else 1.0
    ratio = float(np.mean(ratios)) if ratios else 0.0
    amp = _amplitude_dependence(problem)
    detected = bool((p_harm < P_DISTORTION and ratio > 0.002) or amp["significant"])
    problem.nonlin = {"detected": detected, "distortion_ratio": ratio,
                      "harmonics_p_value": p_harm, "amplitude_dependence": amp["change"]}
    return problem.nonlin


def _amplitude_dependence(problem: Problem) -> dict:
    """Largest relative change of the driven gain between runs, where its error allows."""
    mains = [(ch, b) for ch, b in zip(problem.meas.channels, problem.base_pred)
             if ch.kind == "main"]
    if len(mains) < 2:
        return {"change": 0.0, "significant": False}
    (c0, b0), (c1, b1) = mains[0], mains[1]
    common, i0, i1 = np.intersect1d(np.round(c0.freq_hz, 9), np.round(c1.freq_hz, 9),
                                    return_indices=True)
    if common.size == 0:
        return {"change": 0.0, "significant": False}
    r0 = c0.measured[i0] / b0[i0]
    r1 = c1.measured[i1] / b1[i1]
    d = np.abs(r1 - r0)
    s = np.hypot(c0.sigma[i0] / np.abs(b0[i0]), c1.sigma[i1] / np.abs(b1[i1]))
    z = d / np.sqrt(s ** 2 + (2 * 0.005) ** 2)
    return {"change": float(np.max(d)), "significant": bool(np.max(z) > 4.0)}


# --- the diagnosis -----------------------------------------------------------------------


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

    def to_json(self) -> dict:
        v = self.verdict
        verdict = None if v is None else {
            "effect": v.candidate.effect, "action": v.candidate.action, "dofs": list(v.dofs),
            "params": _clean(v.candidate.report_params(v.params)), "error": float(v.error),
            "evidence": v.evidence}
        return {"dof": self.dof,
                "baseline": {"error": float(self.baseline_error),
                             "reduced_chi2": float(self.baseline_reduced_chi2),
                             "explained": self.explained},
                "verdict": verdict, "candidates": [c.to_json() for c in self.candidates],
                "nonlinearity": {k: (bool(x) if k == "detected" else float(x))
                                 for k, x in self.nonlinearity.items()}}

    @property
    def explained(self) -> bool:
        """Whether the baseline explains the measurement: no significant candidate and a
        reduced chi-square at most ``EXPLAINED_CHI2``.  A null verdict on an unexplained
        measurement means no single effect of the library accounts for the misfit."""
        return bool(self.verdict is None and self.baseline_reduced_chi2 <= EXPLAINED_CHI2)

    def applied_model(self) -> Model:
        """The model with the verdict applied (the model itself when the verdict is null)."""
        if self.verdict is None:
            return self.model
        v = self.verdict
        return v.candidate.apply(self.model, v.params, self.dof)

    def summary(self) -> str:
        lines = [f"{self.dof}: baseline error {self.baseline_error:.4f}"]
        for c in self.candidates[:5]:
            mark = "*" if c.significant else " "
            lines.append(f" {mark} {c.candidate.action:5s} {c.candidate.effect:16s} "
                         f"error {c.error:.4f}  {c.evidence}")
        none = ("none (the model explains the measurement)" if self.explained else
                "none (the model misfits, but no single effect of the library explains it)")
        lines.append("verdict: " + (none if self.verdict is None else
                                    f"{self.verdict.candidate.action} "
                                    f"{self.verdict.candidate.effect}"))
        return "\n".join(lines)


#: The lookahead runs when the best single candidate leaves a reduced chi-square above this,
#: over the best LOOKAHEAD_K significant candidates, with these (linear) factories.
LOOKAHEAD_CHI2 = EXPLAINED_CHI2
LOOKAHEAD_K = 3
PAIR_TIE = 0.15


def _lookahead(meas: Measurement, model: Model, problem: Problem,
               fits: list[CandidateFit]) -> list[CandidateFit]:
    """Reorder ``fits`` so that the first is the first step of the best pair of effects.

    Two hidden effects make the best single candidate a compromise (a damped resonance
    standing in for a delay plus a lightly damped mode): it fits best alone but leads
    nowhere.  When the best single leaves the data unexplained, each of the top significant
    candidates is applied and the result diagnosed once more with the linear and refit
    candidates; the candidate whose pair ends with the smallest error goes first, and its
    evidence names the second effect.
    """
    sig = [f for f in fits if f.significant][:LOOKAHEAD_K]
    if len(sig) < 2:
        return fits
    dof = meas.dof
    first = misfit(meas, problem.resimulate(sig[0].candidate.apply(model, sig[0].params, dof)))
    if first.reduced_chi2 <= LOOKAHEAD_CHI2:
        return fits
    pairs = []
    for f in sig:
        m1 = f.candidate.apply(model, f.params, dof)
        sub = diagnose(meas, m1, factories=LOOKAHEAD_FACTORIES, lookahead=False)
        err = sub.verdict.error if sub.verdict is not None else sub.baseline_error
        pairs.append((err, f, sub.verdict))
    # Pairs that end within PAIR_TIE of the best are alike to the data: among them the first
    # step keeps the single candidates' own order (their BIC).
    top = min(p[0] for p in pairs)
    best_err, best, second = next(p for p in pairs if p[0] <= (1 + PAIR_TIE) * top)
    if best is sig[0] or second is None:
        return fits
    note = (f"; with {second.candidate.action} {second.candidate.effect} next, the pair "
            f"explains the data (error {best_err:.3g})")
    lead = dataclasses.replace(best, evidence=best.evidence + note)
    return [lead] + [f for f in fits if f is not best]


def diagnose(meas: Measurement, model: Model,
             factories: Sequence[Callable[[Problem], list[Candidate]]] | None = None,
             lookahead: bool = True) -> Diagnosis:
    """Fit and score every candidate of the library on ``meas`` against ``model``.

    With ``lookahead``, when even the best candidate leaves the measurement unexplained, the
    first step is chosen as the one that leads to the best pair (:func:`_lookahead`).
    """
    problem = Problem.build(meas, model)
    base = misfit(meas, problem.base_pred)
    fits, costly = [], []
    for factory in (CANDIDATE_FACTORIES if factories is None else factories):
        for cand in factory(problem):
            if cand.expensive:
                su = _setup(problem, cand)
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
    fits = [_against_nested(f, fits, meas.real_dof) for f in fits]
    fits.sort(key=lambda f: (not f.significant, f.bic))
    if lookahead:
        fits = _lookahead(meas, model, problem, fits)
    verdict = fits[0] if fits and fits[0].significant else None
    if verdict is not None:
        verdict = _refine_by_simulation(problem, verdict, base)
        fits[0] = verdict
    return Diagnosis(meas.dof, base.error, base.reduced_chi2, tuple(fits), verdict,
                     nonlinearity(problem), model)
