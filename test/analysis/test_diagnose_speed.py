"""The diagnosis composes hypotheses onto the baseline simulated once (issue 27): the
composed predictions, candidate errors and verdict are those of simulating every hypothesis
whole, within a small fraction of the measurement's own uncertainty."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.analysis.diagnosis import diagnose
from stewart_emulator.analysis.diagnosis import problem as P
from stewart_emulator.analysis.diagnosis.candidates import _chain_alone
from stewart_emulator.analysis.measurement import (make_run, measure, predict_channels,
                                                   simulate_outputs, simulate_states)
from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import block_from_dict
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.core.signals import default_multisine

RATE_HZ = 100.0
NOISE = 2e-5
#: A composed prediction may differ from the whole simulation by this fraction of each
#: line's standard error (its chi-square then by far less than one).
LINE_TOL = 0.02


def _model(*blocks: dict, tau_s: float = 0.035) -> Model:
    return Model.reduced(5.0, tau_s, name="base").with_block(block_from_dict(
        {"effect": "backlash", "width": 0.0005, "dofs": ["heave"]})) if not blocks else \
        _model(tau_s=tau_s).with_block(block_from_dict(blocks[0]))


def _measurement(truth: Model, dof: str = "heave", seed: int = 3, n_periods: int = 3):
    sig = default_multisine(dof, n_periods=n_periods, fade_s=2.0)
    t = np.arange(0.0, sig.duration_s, 1.0 / RATE_HZ)
    u = sig.sample(t)
    k = 10
    fine = np.arange((t.size - 1) * k + 1) * (1.0 / RATE_HZ / k)
    v, a = sig.sample_rates(fine)
    y = truth.simulate(fine, sig.sample(fine), v, a)[0][::k]
    y = y + np.random.default_rng(seed).normal(0.0, NOISE, y.shape)
    run = make_run(TimeSeries(t, u, DOFS, "/sp"), TimeSeries(t, y, DOFS, "/pose"), dof)
    return measure([run], dof)


@pytest.fixture(scope="module")
def case():
    """A nonlinear base (a backlash in the chain: the diagnosis re-fits its verdict by
    simulation) and a truth with a resonance it lacks."""
    base = _model()
    truth = _model({"effect": "resonance", "freq_hz": 5.7, "damping": 0.25,
                    "dofs": ["heave"]})
    return base, truth, _measurement(truth)


def _whole(problem, model):
    return predict_channels(problem.meas, [simulate_outputs(model, r)
                                           for r in problem.meas.runs])


def _key(fit) -> tuple:
    c = fit.candidate
    return (c.label(), tuple(sorted(getattr(c, "fixed", {}).items())), getattr(c, "at", None),
            getattr(c, "index", None), getattr(c, "to", None))


def _within(meas, a, b, tol=LINE_TOL):
    worst = max(float(np.max(np.abs(x - y) / ch.sigma)) for ch, x, y in
                zip(meas.channels, a, b))
    assert worst <= tol, worst


@pytest.mark.parametrize("change", ["resonance", "delay_later", "delay_sooner", "rate_limit"])
def test_composed_prediction_is_the_whole_simulation(case, change):
    base, _, meas = case
    problem = P.Problem.build(meas, base)
    if change == "resonance":
        new = base.with_block(block_from_dict({"effect": "resonance", "freq_hz": 4.0,
                                               "damping": 0.3, "dofs": ["heave"]}))
    elif change == "rate_limit":
        new = base.with_block(block_from_dict({"effect": "rate_limit", "max_rate": 0.05,
                                               "dofs": ["heave"]}))
    else:
        tau = 0.052 if change == "delay_later" else 0.021
        new = base.replace_block(1, base.blocks[1].with_dofs(
            [d for d in DOFS if d != "heave"])).with_block(block_from_dict(
                {"effect": "delay", "tau_s": tau, "dofs": ["heave"]}), 2)
    assert P.appended(base, new) is not None
    composed = problem.resimulate(new)
    whole = _whole(problem, new)
    # the change is seen (the test could fail) and the composition equals the simulation
    assert max(float(np.max(np.abs(w - p) / ch.sigma)) for ch, w, p in
               zip(meas.channels, whole, problem.base_pred)) > 10.0
    _within(meas, composed, whole)


def test_a_block_inserted_before_a_nonlinear_one_is_simulated_whole(case):
    base, _, meas = case
    problem = P.Problem.build(meas, base)
    new = base.with_block(block_from_dict({"effect": "lowpass", "fc_hz": 3.0, "order": 1,
                                           "dofs": ["heave"]}), 0)
    assert P.appended(base, new) is None
    assert P.appended(base, base.replace_block(2, base.blocks[2].with_params(
        width=0.001))) is None
    _within(meas, problem.resimulate(new), _whole(problem, new), 0.0)


def test_the_chain_alone_simulates_as_the_whole_model(case):
    _, truth, meas = case
    alone = _chain_alone(truth, "heave")
    run = meas.runs[0]
    j = DOFS.index("heave")
    a = simulate_states(alone, run)
    b = simulate_states(truth, run)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[:, j], y[:, j])
    coupled = Model.from_dict({"blocks": [{"effect": "full_dynamics"}]})
    assert _chain_alone(coupled, "heave") is None


def test_candidate_errors_and_verdict_are_those_of_whole_simulations(case, monkeypatch):
    base, _, meas = case
    fast = diagnose(meas, base)
    monkeypatch.setattr(P, "appended", lambda b, n: None)  # every hypothesis simulated whole
    slow = diagnose(meas, base)
    assert fast.verdict is not None and slow.verdict is not None
    assert fast.verdict.candidate.label() == slow.verdict.candidate.label() == "add resonance"
    for k, (lo, hi) in slow.verdict.ci95.items():
        # the parameters agree to a small fraction of their own 95 % interval
        assert abs(fast.verdict.params[k] - slow.verdict.params[k]) <= 0.05 * (hi - lo) / 2
    n = meas.real_dof
    assert fast.verdict.chi2 == pytest.approx(slow.verdict.chi2, abs=0.05 * max(
        1.0, slow.verdict.chi2 / n))
    by_key = {_key(c): c for c in slow.candidates}
    assert len(by_key) == len(slow.candidates) == len(fast.candidates)
    for c in fast.candidates:
        s = by_key[_key(c)]
        assert c.significant == s.significant
        assert c.error == pytest.approx(s.error, rel=0.01, abs=1e-4)
    assert [c.candidate.label() for c in fast.alternatives] == \
        [c.candidate.label() for c in slow.alternatives]


@pytest.mark.parametrize("period_s", [0.05, 0.2])
def test_linearised_offline_check_is_the_simulated_one(period_s):
    """A nonlinear chain that couples DOFs (here a backlash and a heave -> pitch coupling)
    carries a sample-and-hold's images through its linearisation: the power it predicts
    between the lines is the simulated one to a tenth of the larger of that power and the
    refutation threshold, so the refutation is the same away from the threshold (a 50 ms
    hold: far under it, accepted; 200 ms: thirty times over it, refuted)."""
    from stewart_emulator.analysis.diagnosis import candidates as C

    base = _model().with_block(block_from_dict({"effect": "coupling", "k": 0.05,
                                                "dofs": ["heave", "pitch"]}))
    meas = _measurement(base, seed=5)
    problem = P.Problem.build(meas, base)
    assert _chain_alone(base, "heave") is None and not base.linear
    run, dof = meas.runs[0], "heave"
    sh = block_from_dict({"effect": "sample_hold", "period_s": period_s, "dofs": [dof]})
    _, x0, _ = P.sensed(run, dof, problem.base_states[0])
    linearised = C._offline_linearised(problem, sh, x0)
    states = simulate_states(Model("sh", (sh,) + base.blocks), run)
    _, x, _ = P.sensed(run, dof, tuple(s[:, DOFS.index(dof)] for s in states))
    simulated = P.offline_power(run, dof, x) - P.offline_power(run, dof, x0)
    threshold = C.OFFLINE_FACTOR * P.offline_power(run, dof, run.out[dof][1])
    assert abs(linearised - simulated) <= 0.1 * max(abs(simulated), threshold)
    refuted = simulated > threshold
    assert refuted == (period_s > 0.1)
    assert C._offline_ok(problem, sh) is not refuted
