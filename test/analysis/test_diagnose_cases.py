"""Blind seeded cases: each measurement goes through a real bag; the test sees only the bag
and the baseline model, then checks the verdict against the hidden truth."""

from __future__ import annotations

import math

import pytest

from stewart_emulator.analysis.cases import (BLIND_CASES, INPUT_TOPIC, OUTPUT_TOPICS,
                                             expected_label, make_case, write_case_bag)
from stewart_emulator.analysis.measurement import make_run, measure
from stewart_emulator.analysis.diagnose import diagnose
from stewart_emulator.io.bag import read_topic

#: Relative distance from the truth accepted when the truth lies outside the 95 % interval.
CLOSE = 0.1


def _label(d) -> str:
    v = d.verdict
    return "none" if v is None else f"{v.candidate.action} {v.candidate.effect}"


def _close(value: float, ci: tuple[float, float], truth: float) -> bool:
    return ci[0] <= truth <= ci[1] or abs(value - truth) <= CLOSE * max(abs(truth), 1e-12)


@pytest.mark.parametrize("seed,kind", BLIND_CASES, ids=[f"{s}-{k}" for s, k in BLIND_CASES])
def test_blind_case(seed, kind, tmp_path):
    case = make_case(seed, kind)
    bag = write_case_bag(case, tmp_path / "bag")
    setpoint = read_topic(bag, INPUT_TOPIC)
    output = read_topic(bag, OUTPUT_TOPICS[case.output])
    meas = measure([make_run(setpoint, output, case.dof)], case.dof)
    d = diagnose(meas, case.baseline)
    assert _label(d) == expected_label(case), d.summary()
    assert d.explained == (case.expected is None)
    if case.expected is None:
        return
    v = d.verdict
    shown = v.candidate.report_params(v.params)
    for name, truth in case.true_params.items():
        if name in v.ci95:
            assert _close(v.params[name], v.ci95[name], truth), (name, v.params, v.ci95, truth)
        else:  # held fixed by the candidate (an integer order, friction's damping)
            assert shown[name] == pytest.approx(truth), (name, shown, truth)
    d2 = diagnose(meas, d.applied_model())
    assert d2.baseline_error <= 0.5 * d.baseline_error, (d.baseline_error, d2.baseline_error)
    assert d2.verdict is None and d2.explained, d2.summary()
    assert math.isfinite(d2.baseline_error)
