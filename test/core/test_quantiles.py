"""The distribution functions of :mod:`stewart_emulator.core.quantiles` are scipy.stats's."""

from __future__ import annotations

import math

import pytest
from scipy import stats

from stewart_emulator.core import quantiles as q


@pytest.mark.parametrize("p", [0.5, 0.9, 0.975, 0.999])
@pytest.mark.parametrize("dof", [1.0, 2.5, 4.0, 30.0, 1e4])
def test_quantiles_are_scipys(p, dof):
    assert q.t_ppf(p, dof) == pytest.approx(stats.t.ppf(p, dof), rel=1e-12)
    assert q.chi2_ppf(p, dof) == pytest.approx(stats.chi2.ppf(p, dof), rel=1e-12)
    assert q.f_ppf(p, 2, dof) == pytest.approx(stats.f.ppf(p, 2, dof), rel=1e-12)
    assert q.norm_ppf(p) == pytest.approx(stats.norm.ppf(p), rel=1e-14, abs=1e-15)


@pytest.mark.parametrize("x", [0.0, 0.3, 1.0, 4.0, 40.0, math.inf])
@pytest.mark.parametrize("dfn,dfd", [(1, 5), (2, 3.5), (14, 120)])
def test_f_survival_is_scipys(x, dfn, dfd):
    assert q.f_sf(x, dfn, dfd) == pytest.approx(stats.f.sf(x, dfn, dfd), rel=1e-12, abs=1e-300)


def test_limits():
    assert q.t_ppf(0.975, math.inf) == pytest.approx(1.959963984540054, rel=1e-14)
    assert q.f_sf(-1.0, 2, 5) == 1.0
