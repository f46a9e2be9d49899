"""Is the measurement nonlinear?  Distortion at the harmonics and intermodulation bins beyond
the baseline's, and amplitude dependence between runs.

Below both :mod:`.candidates` (nonlinear candidates are offered only when it says so) and
:mod:`.engine` (which re-exports it), so that neither imports the other.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from stewart_emulator.analysis.compare import FLOOR
from stewart_emulator.analysis.diagnosis.problem import Problem
from stewart_emulator.analysis.measurement import window
from stewart_emulator.core.quantiles import f_sf

#: Pooled harmonic-line F-test p-value below which distortion counts as detected.
P_DISTORTION = 1e-4


def nonlinearity(problem: Problem) -> dict:
    """Distortion at the harmonics beyond the baseline's, and amplitude dependence.

    ``distortion_ratio``: RMS of the measured harmonic lines (position domain, over the mean
    input line amplitude) over the mean driven gain.  ``harmonics_p_value``: F-test of the
    mean squared harmonic residual against the lines' pooled variance (their spread over the
    periods), so that one line with a small variance estimate cannot fake distortion.
    ``detected`` when that p-value is below :data:`P_DISTORTION`, or the gain changes between
    runs at different amplitudes beyond its uncertainty.
    """
    if problem.nonlin is not None:
        return problem.nonlin
    ratios, p_values = [], []
    for ch, base in zip(problem.meas.channels, problem.base_pred):
        if ch.kind != "harmonic" or ch.freq_hz.size == 0:
            continue
        m = ch.freq_hz.size
        var = float(np.mean(ch.sigma ** 2)) + (0.1 * FLOOR * float(ch.ref[0])) ** 2
        stat = float(np.mean(np.abs(ch.measured - base) ** 2)) / max(var, 1e-300)
        nu = m * ch.sigma_dof if math.isfinite(ch.sigma_dof) else 1e6
        p_values.append(float(f_sf(stat, 2 * m, max(nu, 1.0))))
        ratios.append(float(np.sqrt(np.mean(np.abs(ch.measured) ** 2)) / ch.ref[0]))
    p_harm = min(1.0, min(p_values) * len(p_values)) if p_values else 1.0
    ratio = float(np.mean(ratios)) if ratios else 0.0
    amp = _amplitude_dependence(problem)
    p_im = intermodulation_p_value(problem)
    detected = bool(p_harm < P_DISTORTION or p_im < P_DISTORTION or amp["significant"])
    problem.nonlin = {"detected": detected, "distortion_ratio": ratio,
                      "harmonics_p_value": p_harm, "intermodulation_p_value": p_im,
                      "amplitude_dependence": amp["change"]}
    return problem.nonlin


def intermodulation_bins(lines: Sequence[int], top: int) -> np.ndarray:
    """Harmonics of the period (below ``top``) hit by a second- or third-order product of
    the excited ``lines`` (``|+-a +- b|``, ``|+-a +- b +- c|``, repeats allowed) that are
    not themselves excited: where a nonlinearity's distortion shows apart from the lines."""
    k = np.unique(np.asarray(lines, dtype=int))
    signed = np.concatenate([k, -k])
    two = np.abs(signed[:, None] + signed[None, :]).ravel()
    three = np.abs(two[:, None] + signed[None, :]).ravel()
    hit = np.unique(np.concatenate([two, three]))
    return hit[(hit > 0) & (hit < top) & ~np.isin(hit, k)]


def intermodulation_p_value(problem: Problem) -> float:
    """F-test for distortion at the intermodulation bins of the first run's driven output.

    The residual of the measured output against the baseline prediction (both on the
    output's stamps) is resampled per whole period; at every intermodulation bin
    (:func:`intermodulation_bins`) its mean over the periods is compared with the bins'
    pooled period-to-period variance: ``mean |c|^2 / (var / p)`` is F(2M, 2M(p-1)) for a
    linear system (M bins, p periods).  Many bins make it far more sensitive than the 2x and
    3x harmonics alone (a multisine whose third-order products miss its lines, as the shipped
    ones do, leaves them all free)."""
    run, dof = problem.meas.runs[0], problem.dof
    t_o, y, _ = run.out[dof]
    x0 = problem.base_outputs[0][dof][1]
    t0, n = window(run, dof)
    if n < 2:
        return 1.0
    period = run.exc.period_s
    m = max(int(round(period / float(np.median(np.diff(t_o))))), 8)
    grid = t0 + period * (np.arange(n * m) / m)
    r = np.interp(grid, t_o, y - x0).reshape(n, m)
    c = np.fft.rfft(r, axis=1) * (2.0 / m)
    top = min(c.shape[1] - 1, int(0.9 * c.shape[1]), 3 * int(np.max(run.exc.harmonic)) + 1)
    bins = intermodulation_bins(run.exc.harmonic, top)
    if bins.size < 2:
        return 1.0
    cb = c[:, bins]
    var = float(np.mean(np.sum(np.abs(cb - cb.mean(axis=0)) ** 2, axis=0) / (n - 1)))
    stat = float(np.mean(np.abs(cb.mean(axis=0)) ** 2)) / max(var / n, 1e-300)
    mdof = 2 * bins.size
    return float(f_sf(stat, mdof, mdof * (n - 1)))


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
    z = d / np.sqrt(s ** 2 + (2 * FLOOR) ** 2)
    return {"change": float(np.max(d)), "significant": bool(np.max(z) > 4.0)}
