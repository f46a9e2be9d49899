"""The problem a diagnosis solves: a model against a measurement, the baseline predicted.

Also the two primitives every time-domain candidate uses: run one block on a simulated
DOF (:func:`through`) and read it as the measured output would (:func:`sensed`), and the
measured output's power away from the test lines (:func:`offline_power`), which refutes a
candidate that would put energy there (a slow sample-and-hold's images).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.measurement import (Measurement, Run, channel_value,
                                                   predict_channels, sensed_outputs,
                                                   simulate_outputs, simulate_states, window)
from stewart_emulator.core.blocks import Block
from stewart_emulator.core.dofs import DOFS, dof_index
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

    def with_base(self, pred: list[np.ndarray]) -> "Problem":
        """A copy whose baseline channel values are ``pred`` (a first effect applied
        analytically; its time-domain outputs stay the baseline's)."""
        return Problem(self.meas, self.model, self.base_outputs, list(pred), self.base_states,
                       self.nonlin)

    @property
    def amplitude(self) -> float:
        """RMS position amplitude of the driven input's lines (m or rad), first run."""
        return self.meas.runs[0].amplitude

    def peak_speed(self) -> float:
        """Largest speed of the driven setpoint (m/s or rad/s), first run."""
        run = self.meas.runs[0]
        return float(np.max(np.abs(run.sim_v[:, dof_index(self.dof)])))

    def band_hz(self) -> tuple[float, float]:
        """Lowest and highest line of the driven DOF's describing function (Hz)."""
        f = np.concatenate([ch.freq_hz for ch in self.meas.channels if ch.kind == "main"])
        return float(f.min()), float(f.max())

    def relative_noise(self) -> float:
        """Median relative standard error of the main channel's lines."""
        r = np.concatenate([ch.sigma / ch.ref for ch in self.meas.channels
                            if ch.kind == "main"])
        return float(np.median(r))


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
    t_o = run.out[dof][0]
    t0, n = window(run, dof)
    dt = float(np.median(np.diff(t_o)))
    m = max(int(round(run.exc.period_s / dt)), 8)
    grid = t0 + run.exc.period_s * (np.arange(n * m) / m)
    xs = np.interp(grid, t_o, x).reshape(n, m)
    spec = np.abs(2.0 * np.fft.rfft(xs - xs.mean(axis=1, keepdims=True), axis=1) / m) ** 2
    k = np.arange(spec.shape[1])
    lines = set(int(h) for h in run.exc.harmonic)
    busy = lines | {2 * h for h in lines} | {3 * h for h in lines}
    free = np.array([kk >= 1 and kk not in busy for kk in k]) & (k < 0.9 * spec.shape[1])
    return float(np.mean(np.sum(spec[:, free], axis=1)))
