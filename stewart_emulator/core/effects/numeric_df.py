"""Numerical describing function of any block: the fallback behind the analytic ones.

A sinusoid ``amplitude * sin(2 pi f t)`` is run through the block's time-domain
:meth:`~stewart_emulator.core.blocks.Block.simulate` until the periodic steady state, and the
fundamental of the last period over the input's gives the describing function.  Tests compare
each nonlinear block's analytic describing function with this one.
"""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.blocks import Block


def sine_response(
    block: Block, freq_hz: float, amplitude: float, samples_per_period: int = 512,
    n_periods: int = 8, n_dofs: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate ``block`` on a sine in its first DOF (others at rest).

    Returns
    -------
    t_s : (n,) sample times (s).
    y : (n, k) block output positions (m or rad).
    """
    k = n_dofs if n_dofs is not None else len(block.dofs)
    n = samples_per_period * n_periods
    dt_s = 1.0 / (freq_hz * samples_per_period)
    t = np.arange(n + 1) * dt_s
    w = 2 * np.pi * freq_hz
    pos = np.zeros((n + 1, k))
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    pos[:, 0] = amplitude * np.sin(w * t)
    vel[:, 0] = amplitude * w * np.cos(w * t)
    acc[:, 0] = -amplitude * w * w * np.sin(w * t)
    y, _, _ = block.simulate(dt_s, pos, vel, acc)
    return t, y


def numeric_df(
    block: Block, freq_hz: float, amplitude: float, samples_per_period: int = 512,
    n_periods: int = 8, out_column: int = 0,
) -> complex:
    """Describing function (fundamental of output over input) of ``block`` at one frequency.

    Parameters
    ----------
    block : the block; the sine drives its first DOF.
    freq_hz : input frequency (Hz).
    amplitude : input position amplitude (m or rad), > 0.
    out_column : which of the block's DOFs is read (1 gives a cross response).
    """
    t, y = sine_response(block, freq_hz, amplitude, samples_per_period, n_periods)
    last = slice(-samples_per_period - 1, -1)
    ph = np.exp(-2j * np.pi * freq_hz * t[last])
    c = 2.0 * np.mean(y[last, out_column] * ph)
    return complex(c / (-1j * amplitude))
