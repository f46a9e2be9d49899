"""The four ``scipy.signal`` routines the simulation and the period finder use, without it.

``scipy.signal`` costs about a second to import (it loads ``scipy.stats`` for its peak
finder), which every command, every campaign worker and the fork server they come from paid
before the first line of work; the simulation needs only a transfer function from a state
space and a linear filter, the period finder a linear detrend and the local maxima of a
spectrum.  Each gives ``scipy.signal``'s answer (the filter to rounding, as a banded triangular
solve; ``ss2tf``'s characteristic polynomials and the peak finder's flat-peak midpoints
exactly) and is tested against it (``test/core/test_filters.py``).  None is a compiled
kernel: a linear model's simulation and analysis never import numba.
"""

from __future__ import annotations

import numpy as np


def lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``scipy.signal.lfilter(b, a, x, axis=0)`` from rest, for ``x`` of shape ``(n,)`` or
    ``(n, k)`` (coefficients normalised by ``a[0]``).

    The recursion ``sum_q a[q] y[i-q] = sum_q b[q] x[i-q]`` is a lower-triangular banded
    system with a unit diagonal: its right side is ``b`` convolved with each column (numpy),
    and LAPACK's banded triangular solve (``dtbtrs``, forward substitution without pivoting)
    runs the recursion over every column at once -- direct form I where scipy runs direct
    form II transposed: the same up to rounding (4e-13 of the peak for a 6th-order filter
    over 80,000 samples, tested).  No compiled kernel of ours: the simulation of a linear
    model needs no numba (0.4 s of a campaign worker's start), and scipy's signal package is
    0.35 s more to import."""
    from scipy.linalg import lapack

    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    if a[0] == 0.0:
        raise ValueError("lfilter: a[0] must not be zero")
    m = max(a.shape[0], b.shape[0])
    bb, aa = np.zeros(m), np.zeros(m)
    bb[:b.shape[0]], aa[:a.shape[0]] = b / a[0], a / a[0]
    x = np.asarray(x, dtype=float)
    cols = x.reshape(x.shape[0], int(np.prod(x.shape[1:])))
    n = cols.shape[0]
    rhs = bb[0] * cols
    for q in range(1, min(m, n)):
        rhs[q:] += bb[q] * cols[:-q]
    if m == 1 or n == 0 or not np.any(aa[1:]):
        return rhs.reshape(x.shape)
    band = np.repeat(aa[:, None], n, axis=1)  # band[q, j] = A[j + q, j] = a[q]
    y, info = lapack.dtbtrs(band, rhs, uplo="L", diag="U", overwrite_b=1)
    if info != 0:  # pragma: no cover - a unit diagonal is never singular
        raise ValueError(f"lfilter: LAPACK dtbtrs returned {info}")
    return y.reshape(x.shape)


def ss2tf(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: float) -> tuple[np.ndarray, ...]:
    """Numerator and denominator of the SISO state space ``(A, B, C, D)`` (``B`` and ``C``
    of ``n`` entries): ``den = poly(A)``, ``num = poly(A - B C) + (D - 1) den``, as
    ``scipy.signal.ss2tf``."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1, 1)
    c = np.asarray(c, dtype=float).reshape(1, -1)
    den = np.poly(a)
    num = np.poly(a - b @ c) + (float(d) - 1.0) * den
    return np.atleast_1d(num), np.atleast_1d(den)


def detrend(x: np.ndarray) -> np.ndarray:
    """``x`` less its least-squares straight line (``scipy.signal.detrend``, linear)."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    design = np.stack([np.arange(1, n + 1, dtype=float) / n, np.ones(n)], axis=1)
    coef, *_ = np.linalg.lstsq(design, x, rcond=None)
    return x - design @ coef


def _local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of the local maxima of ``x`` (a flat peak at its midpoint, rounded down; no
    peak at either end), as scipy's ``_local_maxima_1d`` -- in numpy, on the runs of equal
    samples: a run higher than the runs either side of it is a peak.  No compiled kernel,
    so that the period finder, which every analysis calls, needs no numba: a campaign of
    linear models then never imports it (0.2 s of its fork server's start) nor sets up its
    compiler in each worker (another 0.2 s per worker)."""
    n = x.shape[0]
    if n < 3:
        return np.zeros(0, dtype=np.int64)
    # where each run of equal samples starts (NaN is equal to nothing: a run of its own)
    starts = np.flatnonzero(np.concatenate(([True], x[1:] != x[:-1])))
    ends = np.append(starts[1:], n) - 1
    v = x[starts]
    peak = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] > v[2:])) + 1
    return ((starts[peak] + ends[peak]) // 2).astype(np.int64)


def find_peaks(x: np.ndarray, height: float) -> np.ndarray:
    """Indices of the local maxima of ``x`` at least ``height`` high (a flat peak at its
    midpoint, rounded down): ``scipy.signal.find_peaks(x, height=height)[0]``."""
    x = np.asarray(x, dtype=float)
    idx = _local_maxima(x)
    return idx[x[idx] >= height]
