"""Benchmark of the describing-function analysis on a long recording.

Keys (each beside its baseline, measured in the same run; best of ``repeats``):

* ``analysis_10min_500hz_s``: :func:`estimate_describing_function` plus both standard fits on
  a 10-minute, 500 Hz recording (input setpoint and a jittered IMU-rate acceleration output
  with noise; 59 whole periods of the 10 s test multisine); ``analysis_period_search_s`` is
  the part spent finding the period and lines.
* ``analysis_fft_baseline_s``: a plain ``numpy.fft.rfft`` of the same two arrays (the floor of
  any spectral analysis of this data); ``analysis_over_fft`` their ratio.
* ``analysis_samples``: samples per signal.
"""

from __future__ import annotations

import time

import numpy as np

from stewart_emulator.analysis.describing import estimate_describing_function, find_excitation
from stewart_emulator.analysis.fits import fit_delay_given_fb, fit_first_order_delay
from stewart_emulator.core.model import Model
from stewart_emulator.core.signals import default_multisine


def _recording(minutes: float, rate_hz: float = 500.0, seed: int = 0):
    n_per = max(2, int(minutes * 60 // 10) - 1)
    sig = default_multisine("heave", period_s=10.0, n_periods=n_per)
    t = np.arange(0.0, sig.duration_s, 1.0 / rate_hz)
    u = sig.sample(t)
    _, acc = sig.sample_rates(t)
    _, _, y = Model.reduced(5.0, 0.059).simulate(t, u, None, acc)
    rng = np.random.default_rng(seed)
    t_out = np.sort(t + rng.normal(0.0, 1e-4, t.shape))
    y_out = np.interp(t_out, t, y[:, 2]) + 0.046 * rng.standard_normal(t.shape)
    return (t, u[:, 2]), (t_out, y_out)


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run(quick: bool = False) -> dict[str, float]:
    """Analysis time of a 10-minute 500 Hz recording and an FFT baseline (s)."""
    inp, out = _recording(10.0)
    repeats = 1 if quick else 3

    def analyse() -> None:
        df = estimate_describing_function(inp, out, "heave", output_domain="acceleration")
        fit_delay_given_fb(df, 5.0)
        fit_first_order_delay(df)

    def baseline() -> None:
        np.fft.rfft(inp[1])
        np.fft.rfft(out[1])

    t_an = _best(analyse, repeats)
    t_fft = _best(baseline, max(repeats, 3))
    t_search = _best(lambda: find_excitation(*inp), repeats)
    return {"analysis_10min_500hz_s": t_an, "analysis_period_search_s": t_search,
            "analysis_fft_baseline_s": t_fft, "analysis_over_fft": t_an / max(t_fft, 1e-12),
            "analysis_samples": float(inp[0].shape[0])}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=False), indent=2))
