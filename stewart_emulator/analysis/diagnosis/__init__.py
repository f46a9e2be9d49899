"""Which physical effect is missing from a model: pluggable candidates, fitted and scored.

A package of four parts, each small enough to read at once:

* :mod:`.problem` — a model against a measurement, the baseline predicted;
* :mod:`.candidates` — hypotheses (add an effect, refit a block, a pair of them) and the
  factories that propose them from the effect library (what is specific to an effect lives
  on its block class in ``core/effects``);
* :mod:`.fitting` — least squares with 95 % intervals (:mod:`stewart_emulator.core.lsq`),
  F-test, BIC, significance;
* :mod:`.engine` — the search: the library, honest choice among look-alikes, pairs, the test
  that separates look-alikes, the :class:`Diagnosis` document.
"""

from stewart_emulator.analysis.diagnosis.candidates import (  # noqa: F401
    CANDIDATE_FACTORIES, PAIR_FACTORIES, AddBias, AddCross, AddLinear, AddNonlinear, Candidate,
    Pair, Param, Refit, Simulated, bias_factory, cross_factory, linear_factory,
    nonlinear_factory, refit_factory)
from stewart_emulator.analysis.diagnosis.engine import (  # noqa: F401
    BIC_TIE, CHI2_TIE, EXPLAINED_CHI2, P_DISTORTION, Diagnosis, choose, diagnose, discriminating_test,
    fit_library, fit_pairs, nonlinearity)
from stewart_emulator.analysis.diagnosis.fitting import (  # noqa: F401
    MIN_FALL, MIN_FALL_ABS, P_SIGNIFICANT, CandidateFit, fit_candidate)
from stewart_emulator.analysis.diagnosis.problem import Problem  # noqa: F401
