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


def test_lfilter_holds_slow_poles_and_a_sixth_order_filter_over_a_long_record():
    """Direct form I (a banded triangular solve) against scipy's direct form II transposed:
    the same to rounding, which a recursion accumulates with its poles' closeness to 1 -- a
    double pole at 0.5 Hz on a 1 kHz grid (a block of the model is of order 1-4) over 80 s of
    a random walk (measured 8e-13 of the peak), and a 6th-order Chebyshev filter (5e-13);
    1e-11 allowed."""
    p = np.exp(-2 * np.pi * 0.5 / 1000.0)
    x = np.cumsum(np.random.default_rng(3).normal(size=(80_000, 2)), axis=0)
    for b, a in ((np.array([(1 - p) ** 2]), np.poly([p, p])), signal.cheby1(6, 1.0, 0.2)):
        want = signal.lfilter(b, a, x, axis=0)
        err = np.max(np.abs(filters.lfilter(b, a, x) - want))
        assert err <= 1e-11 * np.max(np.abs(want))


def test_lfilter_of_a_pure_gain_and_of_an_fir():
    x = np.random.default_rng(2).normal(size=(400, 2))
    assert np.array_equal(filters.lfilter([2.0], [4.0], x), 0.5 * x)
    b = np.array([0.25, 0.5, 0.25])
    assert np.allclose(filters.lfilter(b, [1.0, 0.0, 0.0], x), signal.lfilter(b, [1.0], x, axis=0),
                       rtol=0, atol=1e-15)
    assert filters.lfilter(b, [1.0, -0.5], np.zeros((0, 2))).shape == (0, 2)
    assert filters.lfilter(b, [1.0, -0.5], np.ones(1)).shape == (1,)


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



@pytest.mark.parametrize("seed", range(4))
def test_find_peaks_is_scipys_on_plateaus_everywhere(seed):
    """Samples of four levels: runs of equal samples of every length, at both ends too, and
    NaNs (equal to nothing, never a peak nor beside one)."""
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 4, size=3000).astype(float)
    x = np.repeat(x, rng.integers(1, 5, size=x.size))  # plateaus of 1-4 samples
    x[rng.integers(0, x.size, size=20)] = np.nan
    for thr in (-1.0, 2.0):
        want = signal.find_peaks(x, height=thr)[0]
        assert np.array_equal(filters.find_peaks(x, thr), want)
    assert want.size > 100
    for tiny in ([1.0, 2.0, 1.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [2.0]):
        t = np.array(tiny)
        assert np.array_equal(filters.find_peaks(t, 0.0), signal.find_peaks(t, height=0.0)[0])
