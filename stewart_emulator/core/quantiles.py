"""The few distribution functions the estimators need, from ``scipy.special``.

``scipy.stats`` computes these same functions from the same special functions
(``t.ppf`` is ``stdtrit``, ``norm.ppf`` ``ndtri``, ``chi2.ppf`` ``2 gammaincinv(k / 2, p)``,
``f.ppf`` ``fdtri``, ``f.sf`` ``fdtrc``) but costs about a second to import, which every
command and every campaign worker paid before its first line of work.  Equal to
``scipy.stats`` to rounding (``test/core/test_quantiles.py``).  Degrees of freedom may be
fractional; infinite degrees of freedom give the normal (and chi-square over k) limits.
"""

from __future__ import annotations

import math

from scipy import special


def norm_ppf(p: float) -> float:
    """Quantile of the standard normal distribution."""
    return float(special.ndtri(p))


def t_ppf(p: float, dof: float) -> float:
    """Quantile of Student's t with ``dof`` degrees of freedom (the normal's when infinite)."""
    return norm_ppf(p) if math.isinf(dof) else float(special.stdtrit(dof, p))


def chi2_ppf(p: float, dof: float) -> float:
    """Quantile of the chi-square distribution with ``dof`` degrees of freedom."""
    return float(2.0 * special.gammaincinv(0.5 * dof, p))


def f_ppf(p: float, dfn: float, dfd: float) -> float:
    """Quantile of the F distribution (``dfn``, ``dfd`` degrees of freedom)."""
    return float(special.fdtri(dfn, dfd, p))


def f_sf(x: float, dfn: float, dfd: float) -> float:
    """Survival function ``P(F > x)`` of the F distribution (1 below its support)."""
    if x <= 0.0:
        return 1.0
    return float(special.fdtrc(dfn, dfd, x))
