"""Candidates: hypotheses about what a model misses, and the factories that propose them.

A :class:`Candidate` either *adds* an effect block to the model or *refits* a parameter of a
block the model already has; it knows its parameters, predicts the measured channels under
the hypothesis and applies itself to a model.  What is specific to an effect (how it is
offered, its start values, when a fit is plausible, its sentence of evidence) lives on the
effect's block class (:class:`~stewart_emulator.core.blocks.Block`): the host never
special-cases a concrete effect, and adding an effect is one file in ``core/effects``.

:class:`Pair` is two candidates fitted jointly (a first effect whose fit would be biased
without the second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from stewart_emulator.analysis.diagnosis.problem import (Problem, band_power, offline_power,
                                                         offline_spectrum, sensed, through)
from stewart_emulator.analysis.measurement import channel_value, simulate_states
from stewart_emulator.core.blocks import Block, DiagnosisContext, ParamSpec, _spec_starts
from stewart_emulator.core.dofs import dof_index, is_rotation
from stewart_emulator.core.effects.coupling import CrossBlock
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import EFFECTS
from stewart_emulator.errors import ConfigError

#: A block with an off-line signature is refuted when it would put this many times more
#: power between the test lines than the measurement shows there.
OFFLINE_FACTOR = 3.0


@dataclass(frozen=True)
class Param:
    """A fitted parameter: name, spec (bounds, log scale) and starting values."""

    name: str
    spec: ParamSpec
    starts: tuple[float, ...]
    #: fit bounds inside the spec's (the effect's plausible region), None: the spec's
    bounds: tuple[float, float] | None = None

    @property
    def lo(self) -> float:
        return self.spec.lo if self.bounds is None else max(self.spec.lo, self.bounds[0])

    @property
    def hi(self) -> float:
        return self.spec.hi if self.bounds is None else min(self.spec.hi, self.bounds[1])


def context(problem: Problem, old: Block | None = None, to: str | None = None
            ) -> DiagnosisContext:
    """The measurement facts an effect's diagnosis knowledge needs."""
    return DiagnosisContext(problem.dof, problem.band_hz(), problem.amplitude,
                            problem.peak_speed(), old, to)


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

    @property
    def n_blocks(self) -> int:
        """Effects this hypothesis names (two for a pair)."""
        return 1

    def dofs(self, problem: Problem) -> list[str]:
        return [problem.dof]

    def label(self) -> str:
        return f"{self.action} {self.effect}"


def _offline_ok(problem: Problem, block: Block) -> bool:
    """A block whose signature includes power between the test lines (a slow
    sample-and-hold's images) is refuted when it would put :data:`OFFLINE_FACTOR` times more
    there than the measurement shows (first run, driven DOF).  The block is placed where its
    images are weakest, at the chain's input (a slower stage feeding the platform), so that
    the refutation never rests on a placement the data do not demand.

    The chain with the block is simulated in the driven DOF alone when its blocks act on
    each DOF apart; a nonlinear chain that couples DOFs (the complete model, slow to
    simulate) carries the block's change of its input through its linearisation about the
    pose instead (:func:`_offline_linearised`)."""
    key = ("offline", block)
    if key not in problem.cache:
        run, dof = problem.meas.runs[0], problem.dof
        alone = _chain_alone(problem.model, dof)
        _, x0, _ = sensed(run, dof, problem.base_states[0])
        if alone is None and not problem.model.linear:
            predicted = _offline_linearised(problem, block, x0)
        else:
            with_block = Model("offline", (block.with_dofs([dof]),) + (
                problem.model.blocks if alone is None else alone.blocks))
            j = dof_index(dof)
            states = tuple(x[:, j] for x in simulate_states(with_block, run))
            _, x, _ = sensed(run, dof, states)
            predicted = offline_power(run, dof, x) - offline_power(run, dof, x0)
        measured = offline_power(run, dof, run.out[dof][1])
        problem.cache[key] = bool(predicted <= OFFLINE_FACTOR * measured)
    return problem.cache[key]


def _offline_linearised(problem: Problem, block: Block, x0: np.ndarray) -> float:
    """The power :func:`_offline_ok` predicts, to first order in the block's change ``e``
    of the chain's input: the baseline's own output ``x0`` plus ``e`` through the chain's
    small-signal response ``H`` (per period, at every harmonic of the test period)."""
    run, dof = problem.meas.runs[0], problem.dof
    j = dof_index(dof)
    inp = (run.sim_u[:, [j]], run.sim_v[:, [j]], run.sim_a[:, [j]])
    held = block.with_dofs([dof]).simulate(run.sim_dt_s, *inp)
    _, xe, _ = sensed(run, dof, tuple((h - x)[:, 0] for h, x in zip(held, inp)))
    c0, f, free = offline_spectrum(run, dof, x0)
    ce = offline_spectrum(run, dof, xe)[0]
    h = problem.model.frequency_response(f, dof)
    return band_power(c0 + h[None, :] * ce, free) - band_power(c0, free)


def _chain_alone(model: Model, dof: str) -> Model | None:
    """The chain of ``dof`` on its own (each block restricted to it), when none of its
    blocks couples DOFs: its simulation is the whole model's in that DOF and leaves the
    other DOFs alone (six times cheaper); None when a block couples DOFs (a cross block,
    the complete model)."""
    blocks = []
    for b in model.blocks_for(dof):
        if isinstance(b, CrossBlock):
            return None
        try:
            blocks.append(b.with_dofs([dof]))
        except ConfigError:  # a coupled block that takes every DOF
            return None
    return Model(model.name, tuple(blocks))


def _class_params(cls: type[Block], problem: Problem, fixed: dict) -> tuple[Param, ...]:
    """An effect's fitted parameters, start values and plausible bounds (from its class)."""
    ctx = context(problem)
    starts, bounds = cls.diagnosis_starts(ctx), cls.diagnosis_bounds(ctx)
    out = []
    for n in starts:
        if n in fixed:
            continue
        p = Param(n, cls.PARAMS[n], (), bounds.get(n))
        s = tuple(float(np.clip(v, p.lo, p.hi)) for v in starts[n])
        out.append(Param(n, p.spec, tuple(dict.fromkeys(s)), p.bounds))
    return tuple(out)


class AddLinear(Candidate):
    """Append a linear single-DOF block at the end of the driven DOF's chain."""

    def __init__(self, cls: type[Block], fixed: dict | None = None) -> None:
        self.cls, self.effect = cls, cls.effect
        self.fixed = dict(fixed or {})
        self.nests = cls.nests

    def params(self, problem):
        return _class_params(self.cls, problem, self.fixed)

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
        at = 0 if self.cls.chain_position == "input" else None
        return model.with_block(self.block(values, dof), at)

    def report_params(self, values):
        return {**self.fixed, **values}

    def plausible(self, problem, values):
        b = self.block(values, problem.dof)
        if not b.plausible(context(problem)):
            return False
        return _offline_ok(problem, b) if self.cls.offline_signature else True

    def evidence(self, problem, values):
        return self.block(values, problem.dof).evidence(context(problem))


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
            return _spec_starts(spec, now)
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
        mains = [sensed(run, problem.dof, through(new, run.sim_dt_s, states))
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
        new = self.new_block(values, problem.dof)
        head = new.evidence(context(problem, old=self.old))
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
        return EFFECTS["bias"](dofs=[problem.dof], **values).evidence(context(problem))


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
        return self.block(values, problem.dof).evidence(context(problem, to=self.to))


class AddNonlinear(Candidate):
    """A nonlinear single-DOF block, run in the time domain on the 1 ms simulation grid and
    read as the measured output reads it (an IMU's interval means of position and velocity
    differences: no instantaneous acceleration is needed).

    ``at="output"`` appends it to the chain (it acts on the simulated baseline output);
    ``at="input"`` puts it first (on the setpoint, before a linear chain whose analytic
    response then carries its output to the measured lines).
    """

    expensive = True

    def __init__(self, cls: type[Block], fixed: dict | None = None, at: str = "output") -> None:
        self.cls, self.effect, self.at = cls, cls.effect, at
        self.nests = cls.nests
        self.fixed = dict(fixed or {})

    def params(self, problem):
        return _class_params(self.cls, problem, self.fixed)

    def block(self, values, dof):
        return self.cls(dofs=[dof], **{**self.fixed, **values})

    def predict(self, problem, values):
        b = self.block(values, problem.dof)
        if self.at == "input":
            return self._predict_at_input(problem, b)
        mains = [sensed(run, problem.dof, through(b, run.sim_dt_s, states))
                 for run, states in zip(problem.meas.runs, problem.base_states)]
        return problem.replace_main(mains)

    def _predict_at_input(self, problem, b: Block) -> list[np.ndarray]:
        j = dof_index(problem.dof)
        outs = [{problem.dof: sensed(r, problem.dof, through(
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
        return {**self.fixed, **values}

    def plausible(self, problem, values):
        return self.block(values, problem.dof).plausible(context(problem))

    def evidence(self, problem, values):
        where = " (at the chain's input)" if self.at == "input" else ""
        return self.block(values, problem.dof).evidence(context(problem)) + where


class Pair(Candidate):
    """Two candidates fitted jointly: ``first`` then ``second`` applied to the model.

    The second predicts analytically from the first's channel values: a linear addition (at
    the chain's end, so that it acts on whatever the first produced, harmonics included) or a
    refit of a linear block; after a nonlinear first, only additions and delay refits (a
    delay commutes with every time-invariant block, nonlinear ones too), see
    :func:`composes_after`.
    """

    polish_nfev = 25

    def __init__(self, first: Candidate, second: Candidate, starts: dict | None = None
                 ) -> None:
        self.first, self.second = first, second
        self.effect, self.action = first.effect, first.action
        self.start_values = dict(starts or {})

    @property
    def structure_cost(self) -> int:  # type: ignore[override]
        return self.first.structure_cost + self.second.structure_cost

    @property
    def n_blocks(self) -> int:
        return 2

    @property
    def expensive(self) -> bool:  # type: ignore[override]
        return self.first.expensive or self.second.expensive

    def label(self) -> str:
        return f"{self.first.label()} + {self.second.label()}"

    def _split(self, values: dict) -> tuple[dict, dict]:
        a = {k[2:]: v for k, v in values.items() if k.startswith("1:")}
        b = {k[2:]: v for k, v in values.items() if k.startswith("2:")}
        return a, b

    def params(self, problem):
        out = []
        for tag, cand in (("1:", self.first), ("2:", self.second)):
            for p in cand.params(problem):
                s = self.start_values.get(tag + p.name)
                starts = p.starts if s is None else tuple(np.atleast_1d(s).tolist())
                out.append(Param(tag + p.name, p.spec, starts, p.bounds))
        return tuple(out)

    def predict(self, problem, values):
        a, b = self._split(values)
        return self.second.predict(problem.with_base(self.first.predict(problem, a)), b)

    def apply(self, model, values, dof):
        a, b = self._split(values)
        # Refits address blocks by index: apply them before additions (which append), the
        # higher index first (a refit of a shared block may insert one after it).
        order = sorted([(self.first, a), (self.second, b)],
                       key=lambda cv: (cv[0].action != "refit",
                                       -getattr(cv[0], "index", 0)))
        for cand, vals in order:
            model = cand.apply(model, vals, dof)
        return model

    def report_params(self, values):
        a, b = self._split(values)
        return {**{f"1:{k}": v for k, v in self.first.report_params(a).items()},
                **{f"2:{k}": v for k, v in self.second.report_params(b).items()}}

    def plausible(self, problem, values):
        a, b = self._split(values)
        return self.first.plausible(problem, a) and self.second.plausible(problem, b)

    def evidence(self, problem, values):
        a, b = self._split(values)
        return (f"{self.first.evidence(problem, a)}; together with "
                f"{self.second.evidence(problem, b)}")


def composes_after(first: Candidate, second: Candidate) -> bool:
    """Whether ``second``'s analytic prediction on top of ``first``'s is exact."""
    if second.expensive:
        return False
    if not first.expensive:
        return True
    return second.action == "add" or bool(getattr(getattr(second, "old", None), "delay_s", 0))


class Simulated(Candidate):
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
        return tuple(Param(p.name, p.spec, (self.values[p.name],), p.bounds)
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


# --- the candidate library -------------------------------------------------------------------


def linear_factory(problem: Problem) -> list[Candidate]:
    """Add every linear single-DOF effect offered (``offer == "linear"``) that the driven
    DOF's chain does not have yet (or has, for a repeatable one: a second mode), in each of
    its variants."""
    have = {b.effect for b in problem.model.blocks_for(problem.dof)}
    ctx = context(problem)
    return [AddLinear(cls, fixed) for name, cls in EFFECTS.items()
            if cls.offer == "linear" and (name not in have or cls.repeatable)
            for fixed in cls.diagnosis_variants(ctx)]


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
    return [AddBias()] if has_dc and not have and "bias" in EFFECTS else []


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
        if name in EFFECTS and EFFECTS[name].offer == "cross":
            out.append(AddCross(EFFECTS[name], to))
    return out


def nonlinear_factory(problem: Problem) -> list[Candidate]:
    """Nonlinear effects (``offer == "nonlinear"``), offered when distortion or amplitude
    dependence is significant (:func:`~stewart_emulator.analysis.diagnosis.distortion.
    nonlinearity`)."""
    from stewart_emulator.analysis.diagnosis.distortion import nonlinearity

    if not nonlinearity(problem)["detected"]:
        return []
    have = {b.effect for b in problem.model.blocks_for(problem.dof)}
    chain = problem.model.blocks_for(problem.dof)
    places = ("output", "input") if all(
        b.linear and not isinstance(b, CrossBlock) for b in chain) else ("output",)
    ctx = context(problem)
    return [AddNonlinear(cls, fixed, at) for name, cls in EFFECTS.items()
            if cls.offer == "nonlinear" and name not in have
            for fixed in cls.diagnosis_variants(ctx) for at in places]


#: The candidate library: each entry makes candidates for a problem.
CANDIDATE_FACTORIES: list[Callable[[Problem], list[Candidate]]] = [
    refit_factory, linear_factory, bias_factory, cross_factory, nonlinear_factory]
#: What a pair's second member is drawn from (analytic: linear additions and refits).
PAIR_FACTORIES: list[Callable[[Problem], list[Candidate]]] = [refit_factory, linear_factory]
