"""The diagnosis, under its first name: everything lives in
:mod:`stewart_emulator.analysis.diagnosis` (problem, candidates, fitting, engine)."""

from stewart_emulator.analysis.diagnosis import *  # noqa: F401,F403
from stewart_emulator.analysis.diagnosis import (  # noqa: F401
    CANDIDATE_FACTORIES, EXPLAINED_CHI2, P_SIGNIFICANT, Candidate, CandidateFit, Diagnosis,
    Param, Problem, diagnose, linear_factory)
