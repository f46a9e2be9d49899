"""The four ``scipy.signal`` routines the simulation and the period finder use, without it.

``scipy.signal`` costs about a second to import (it loads ``scipy.stats`` for its peak
finder), which every command, every campaign worker and the fork server they come from paid
before the first line of work; the simulation needs only a transfer function from a state
space and a linear filter, the period finder a linear detrend and the local maxima of a
spectrum.  Each is the same algorithm as ``scipy.signal``'s (the filter's direct form II
transposed, ``ss2tf``'s characteristic polynomials, the peak finder's flat-peak midpoints) and
is tested against it (``test/core/test_filters.py``).
"""

from __future__ import annotations

import numpy as np

from stewart_emulator.core.effects import jit
from stewart_emulator.core.effects.jit import njit


@njit
def _df2t(b, a, x):
    n, k = x.shape
    m = a.shape[0]
    y = np.empty_like(x)
    z = np.zeros(max(m - 1, 1))
    for j in range(k):
        z[:] = 0.0
        for i in range(n):
            xi = x[i, j]
            if m == 1:
                y[i, j] = b[0] * xi
                continue
            yi = z[0] + b[0] * xi
            for q in range(m - 2):
                z[q] = z[q + 1] + b[q + 1] * xi - a[q + 1] * yi
            z[m - 2] = b[m - 1] * xi - a[m - 1] * yi
            y[i, j] = yi
    return y


def lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``scipy.signal.lfilter(b, a, x, axis=0)`` from rest, for ``x`` of shape ``(n,)`` or
    ``(n, k)`` (direct form II transposed, coefficients normalised by ``a[0]``)."""
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    if a[0] == 0.0:
        raise ValueError("lfilter: a[0] must not be zero")
    m = max(a.shape[0], b.shape[0])
    bb, aa = np.zeros(m), np.zeros(m)
    bb[:b.shape[0]], aa[:a.shape[0]] = b / a[0], a / a[0]
    x = np.asarray(x, dtype=float)
    if not jit.COMPILED:  # the kernel as plain Python loops per sample: scipy's C loop instead
        from scipy import signal

        return signal.lfilter(bb, aa, x, axis=0)
    cols = np.ascontiguousarray(x.reshape(x.shape[0], -1))
    return _df2t(bb, aa, cols).reshape(x.shape)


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


@njit
def _local_maxima(x):
    n = x.shape[0]
    out = np.empty(max(n // 2, 1), dtype=np.int64)
    k = 0
    i = 1
    i_max = n - 1
    while i < i_max:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < i_max and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                out[k] = (i + ahead - 1) // 2
                k += 1
                i = ahead
        i += 1
    return out[:k]


def find_peaks(x: np.ndarray, height: float) -> np.ndarray:
    """Indices of the local maxima of ``x`` at least ``height`` high (a flat peak at its
    midpoint, rounded down): ``scipy.signal.find_peaks(x, height=height)[0]``."""
    x = np.ascontiguousarray(x, dtype=float)
    if x.shape[0] < 3:
        return np.zeros(0, dtype=np.int64)
    idx = _local_maxima(x)
    return idx[x[idx] >= height]
