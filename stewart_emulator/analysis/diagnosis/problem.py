"""The problem a diagnosis solves: a model against a measurement, the baseline predicted.

The baseline is simulated once per run; a hypothesis that only appends blocks to the model
(an effect at the chain's end) or changes its pure delays is composed onto those simulated
states (:meth:`Problem.states_of`): the appended blocks run on the baseline's output, a
delay change shifts it (a delay commutes with every time-invariant block, nonlinear ones
too), so that the whole model, however slow to simulate (the complete Section III model), is
not simulated again.  Any other change (a block inserted before a nonlinear one, a refit of
a block inside the chain) is simulated whole.

Also the two primitives every time-domain candidate uses: run one block on a simulated
DOF (:func:`through`) and read it as the measured output would (:func:`sensed`), and the
measured output's power away from the test lines (:func:`offline_power`), which refutes a
candidate that would put energy there (a slow sample-and-hold's images).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.compare import residual_weights
from stewart_emulator.analysis.measurement import (Measurement, Run, channel_value,
                                                   predict_channels, sensed_outputs,
                                                   simulate_states, window)
from stewart_emulator.core.blocks import Block, DelayLike
from stewart_emulator.core.dofs import DOFS, dof_index
from stewart_emulator.core.effects.delay import fractional_delay
from stewart_emulator.core.model import Model


@dataclass
class Problem:
    """A model against a measurement, with the baseline prediction cached."""

    meas: Measurement
    model: Model
    base_outputs: list = field(default_factory=list)
    base_pred: list = field(default_factory=list)
    base_states: list = field(default_factory=list)
    nonlin: dict | None = None
    #: per run, the baseline's simulated ``(pos, vel, acc)``, each ``(N, 6)`` on the run's
    #: simulation grid (what hypotheses are composed onto)
    base_full: list = field(default_factory=list, repr=False)
    #: what was computed once for this problem (a hypothesis's check, by its key)
    cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, meas: Measurement, model: Model) -> "Problem":
        states = [simulate_states(model, r) for r in meas.runs]
        outs = [sensed_outputs(r, st) for r, st in zip(meas.runs, states)]
        j = dof_index(meas.dof)
        main = [tuple(x[:, j] for x in st) for st in states]
        return cls(meas, model, outs, predict_channels(meas, outs), main, None, states)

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
        """Channel values of ``model`` on every run (:meth:`states_of`)."""
        return predict_channels(self.meas, [sensed_outputs(r, st) for r, st in
                                            zip(self.meas.runs, self.states_of(model))])

    def states_of(self, model: Model) -> list[tuple]:
        """``model``'s simulated ``(pos, vel, acc)`` per run: composed onto the baseline's
        (module docstring) when ``model`` is the baseline followed by more blocks, with its
        pure delays changed or not (:func:`appended`); else simulated whole."""
        tail = appended(self.model, model) if self.base_full else None
        if tail is None:
            return [simulate_states(model, r) for r in self.meas.runs]
        blocks, dtau = tail
        return [compose(r.sim_t_s, st, blocks, dtau) for r, st in
                zip(self.meas.runs, self.base_full)]

    def with_base(self, pred: list[np.ndarray]) -> "Problem":
        """A copy whose baseline channel values are ``pred`` (a first effect applied
        analytically; its time-domain outputs stay the baseline's)."""
        return Problem(self.meas, self.model, self.base_outputs, list(pred), self.base_states,
                       self.nonlin, self.base_full, self.cache)

    @property
    def amplitude(self) -> float:
        """RMS position amplitude of the driven input's lines (m or rad), first run."""
        return self.meas.runs[0].amplitude

    def peak_speed(self) -> float:
        """Largest speed of the driven setpoint (m/s or rad/s), first run."""
        if "peak_speed" not in self.cache:
            run = self.meas.runs[0]
            self.cache["peak_speed"] = float(np.max(np.abs(run.sim_v[:, dof_index(self.dof)])))
        return self.cache["peak_speed"]

    def residual_weights(self) -> list[np.ndarray]:
        """:func:`~stewart_emulator.analysis.compare.residual_weights` of the measurement,
        computed once."""
        if "weights" not in self.cache:
            self.cache["weights"] = residual_weights(self.meas)
        return self.cache["weights"]

    def band_hz(self) -> tuple[float, float]:
        """Lowest and highest line of the driven DOF's describing function (Hz)."""
        f = np.concatenate([ch.freq_hz for ch in self.meas.channels if ch.kind == "main"])
        return float(f.min()), float(f.max())

    def relative_noise(self) -> float:
        """Median relative standard error of the main channel's lines."""
        r = np.concatenate([ch.sigma / ch.ref for ch in self.meas.channels
                            if ch.kind == "main"])
        return float(np.median(r))


def appended(base: Model, new: Model) -> tuple[tuple[Block, ...], np.ndarray] | None:
    """The blocks ``new`` runs after all of ``base``'s and its change of pure delay per DOF
    (s, (6,)), when ``new`` is ``base`` followed by more blocks, delays aside (a simulation
    realises every delay at the input, :meth:`~stewart_emulator.core.model.Model.simulate`);
    None when ``new`` changes or inserts a block before the last of ``base``'s."""
    old = [b for b in base.blocks if not isinstance(b, DelayLike)]
    now = [b for b in new.blocks if not isinstance(b, DelayLike)]
    if len(now) < len(old) or any(a != b for a, b in zip(old, now)):
        return None
    return tuple(now[len(old):]), new.delay_s() - base.delay_s()


def compose(t_s: np.ndarray, states: tuple, blocks: Sequence[Block],
            dtau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``blocks`` run on simulated ``(pos, vel, acc)`` (each ``(N, 6)`` on the uniform grid
    ``t_s``) shifted by ``dtau_s`` per DOF (s; later when positive): what
    :meth:`~stewart_emulator.core.model.Model.simulate` computes for the model that appends
    them, its delays changed by ``dtau_s`` -- the same arithmetic for the blocks, and for a
    delay the cubic Lagrange shift applied to the output instead of the input."""
    dt = float(np.median(np.diff(t_s)))  # as Model.simulate's
    pos, vel, acc = (shift(x, dtau_s / dt) for x in states)
    for b in blocks:
        if isinstance(b, DelayLike):  # realised in dtau_s
            continue
        idx = list(b.dof_idx)
        p, v, a = b.simulate(dt, pos[:, idx], vel[:, idx], acc[:, idx])
        pos[:, idx], vel[:, idx], acc[:, idx] = p, v, a
    return pos, vel, acc


def shift(x: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """A copy of ``x`` ``(N, 6)`` with column ``j`` delayed by ``samples[j]`` (any real; an
    advance when negative): cubic Lagrange, held at the first value before the start and at
    the last after the end."""
    out = np.array(x, dtype=float, copy=True)
    for j, d in enumerate(samples):
        if d > 0:
            out[:, j] = fractional_delay(x[:, j], float(d))
        elif d < 0:
            m = int(np.ceil(-d))
            ext = np.concatenate([x[:, j], np.repeat(x[-1:, j], m)])
            out[:, j] = fractional_delay(ext, m + float(d))[m:]
    return out


def sensed(run, dof: str, states: tuple) -> tuple:
    """One DOF's simulated ``(pos, vel, acc)`` as its output reads it: ``(t_s, x, domain)``."""
    t_o, _, dom = run.out[dof]
    return t_o, run.sense(dof, *states), dom


def through(block: Block, dt_s: float, states: tuple) -> tuple[np.ndarray, ...]:
    """Run ``block`` on simulated ``(pos, vel, acc)`` of one DOF (on the simulation grid);
    return its ``(pos, vel, acc)``."""
    pos, vel, acc = states
    out = block.simulate(dt_s, pos[:, None], vel[:, None], acc[:, None])
    return tuple(x[:, 0] for x in out)


def offline_power(run: Run, dof: str, x: np.ndarray) -> float:
    """Mean power per period of output values ``x`` (on ``dof``'s stamps, in its domain) at
    the harmonics of the test period that are neither test lines nor their 2x/3x harmonics,
    below the output's Nyquist frequency."""
    spec, _, free = offline_spectrum(run, dof, x)
    return band_power(spec, free)


def band_power(spec: np.ndarray, free: np.ndarray) -> float:
    """Mean over the periods of the power of per-period line values ``spec`` at ``free``."""
    return float(np.mean(np.sum(np.abs(spec[:, free]) ** 2, axis=1)))


def offline_spectrum(run: Run, dof: str, x: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Line values per whole period of output values ``x`` (on ``dof``'s stamps, each
    period's mean removed) at every harmonic of the test period: ``(values (n, m) complex,
    freq_hz (m,), free (m,) bool)``, ``free`` marking the harmonics :func:`offline_power`
    sums.  Linear in ``x``."""
    t_o = run.out[dof][0]
    t0, n = window(run, dof)
    dt = float(np.median(np.diff(t_o)))
    m = max(int(round(run.exc.period_s / dt)), 8)
    grid = t0 + run.exc.period_s * (np.arange(n * m) / m)
    xs = np.interp(grid, t_o, x).reshape(n, m)
    spec = 2.0 * np.fft.rfft(xs - xs.mean(axis=1, keepdims=True), axis=1) / m
    k = np.arange(spec.shape[1])
    lines = set(int(h) for h in run.exc.harmonic)
    busy = lines | {2 * h for h in lines} | {3 * h for h in lines}
    free = np.array([kk >= 1 and kk not in busy for kk in k]) & (k < 0.9 * spec.shape[1])
    return spec, k / run.exc.period_s, free
