"""The scipy.signal-free filter, transfer function, detrend and peak finder
(:mod:`stewart_emulator.core.filters`) against scipy.signal (that the simulation and the
analysis no longer import it: ``test/test_layers.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from stewart_emulator.core import filters


@pytest.mark.parametrize("order", [0, 1, 2, 4])
def test_lfilter_is_scipys(order):
    rng = np.random.default_rng(order)
    sys_ = signal.cheby1(order, 1.0, 0.2) if order else (np.array([0.7]), np.array([2.0]))
    b, a = sys_
    x = rng.normal(size=(3000, 3))
    want = signal.lfilter(b, a, x, axis=0)
    got = filters.lfilter(b, a, x)
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
    assert np.allclose(filters.lfilter(b, a, x[:, 0]), want[:, 0], rtol=0, atol=1e-12)


def test_lfilter_pads_a_shorter_numerator():
    b, a = np.array([0.3]), np.array([1.0, -0.5, 0.1])
    x = np.random.default_rng(1).normal(size=500)
    assert np.allclose(filters.lfilter(b, a, x), signal.lfilter(b, a, x), rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match="a\\[0\\]"):
        filters.lfilter(b, np.array([0.0, 1.0]), x)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_ss2tf_is_scipys(n):
    rng = np.random.default_rng(n)
    a, b, c, d = rng.normal(size=(n, n)), rng.normal(size=n), rng.normal(size=n), 0.3
    num, den = filters.ss2tf(a, b, c, d)
    num_s, den_s = signal.ss2tf(a, b[:, None], c[None, :], np.array([[d]]))
    assert np.allclose(num, num_s[0], rtol=1e-12, atol=1e-12)
    assert np.allclose(den, den_s, rtol=1e-12, atol=1e-12)


def test_detrend_is_scipys():
    t = np.linspace(0.0, 10.0, 1001)
    x = 0.3 + 0.02 * t + np.sin(2 * np.pi * 0.7 * t)
    assert np.allclose(filters.detrend(x), signal.detrend(x), rtol=0, atol=1e-12)


def test_find_peaks_is_scipys_with_flat_peaks():
    rng = np.random.default_rng(5)
    x = np.abs(np.fft.rfft(rng.normal(size=4096))) ** 2
    x[100:104] = x.max() * 2  # a flat peak of four samples: its midpoint, rounded down
    x[200:203] = 0.0  # a flat trough is no peak
    x[-1] = x.max() * 3  # an end sample is never a peak
    thr = float(np.median(x)) * 3
    want = signal.find_peaks(x, height=thr)[0]
    got = filters.find_peaks(x, thr)
    assert 101 in got and x.size - 1 not in got
    assert np.array_equal(got, want)
    assert filters.find_peaks(np.array([1.0, 2.0]), 0.0).size == 0

