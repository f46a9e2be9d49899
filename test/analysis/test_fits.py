"""Fits of the describing function: Table 4/5 procedures and the general fitter."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.analysis.describing import (describing_function_from_response,
                                                  estimate_describing_function, find_excitation)
from stewart_emulator.analysis.fits import (fit_delay_given_fb, fit_fb_and_delay,
                                            fit_first_order_delay, fit_model_params,
                                            line_sigmas, reduced_model_response)
from stewart_emulator.core.model import Model
from stewart_emulator.errors import AnalysisError
from test.analysis.simdata import simulate

_RUNS: dict = {}


def _measured(fb_hz, tau_s, noise, seed, dof="heave", rate_hz=200.0):
    key = (fb_hz, tau_s, dof, rate_hz)
    if key not in _RUNS:
        run = simulate(Model.reduced(fb_hz, tau_s), dof, rate_hz=rate_hz, n_periods=4)
        _RUNS[key] = run, find_excitation(run.t_s, run.u[:, 2 if dof == "heave" else 4])
    run, exc = _RUNS[key]
    j = 2 if dof == "heave" else 4
    rng = np.random.default_rng(seed)
    y = run.acc[:, j] + noise * rng.standard_normal(run.t_s.shape)
    return estimate_describing_function((run.t_s, run.u[:, j]), (run.t_s, y), dof,
                                        output_domain="acceleration", excitation=exc)


@pytest.mark.parametrize("fb_hz,tau_s", [(1.0, 0.059), (5.0, 0.053), (10.0, 0.019)])
def test_delay_given_fb_within_2_ms(fb_hz, tau_s):
    df = _measured(fb_hz, tau_s, noise=0.046, seed=1)  # MPI IMU noise level
    fit = fit_delay_given_fb(df, fb_hz)
    assert abs(fit.tau_s - tau_s) < 0.002
    assert fit.ci95[0] < fit.tau_s < fit.ci95[1]
    assert fit.ci95[1] - fit.ci95[0] < 0.01


def test_delay_interval_coverage_over_seeds():
    hits = 0
    n = 60
    for seed in range(n):
        fit = fit_delay_given_fb(_measured(5.0, 0.03, noise=0.2, seed=seed), 5.0)
        hits += fit.ci95[0] <= 0.03 <= fit.ci95[1]
    assert 0.85 <= hits / n <= 1.0, hits / n


def test_wrong_fb_biases_the_delay_like_the_paper():
    """Holding fb too high makes the filter's lag reappear as extra delay."""
    df = _measured(5.0, 0.03, noise=0.0, seed=0)
    assert fit_delay_given_fb(df, 10.0).tau_s > 0.035
    assert fit_delay_given_fb(df, 5.0).tau_s == pytest.approx(0.03, abs=2e-4)


def test_fb_and_delay_both_fitted():
    df = _measured(5.0, 0.03, noise=0.046, seed=2)
    fit = fit_fb_and_delay(df)
    assert fit.fb_hz == pytest.approx(5.0, rel=0.05)
    assert abs(fit.tau_s - 0.03) < 0.002
    assert fit.fb_ci95[0] < fit.fb_hz < fit.fb_ci95[1]


def test_first_order_delay_recovers_a_known_filter():
    model = Model.from_dict({"name": "fo", "blocks": [{"effect": "lowpass", "fc_hz": 15.0},
                                                      {"effect": "delay", "tau_s": 0.035}]})
    run = simulate(model, "roll", rate_hz=500.0, n_periods=3)
    df = estimate_describing_function((run.t_s, run.u[:, 3]), (run.t_s, run.pos[:, 3]), "roll")
    fit = fit_first_order_delay(df)
    t_b = 1.0 / (2 * np.pi * 15.0)
    assert fit.t_b_s == pytest.approx(t_b, abs=3e-4)
    assert fit.tau_s == pytest.approx(0.035, abs=3e-4)
    assert fit.rms_gain_db < 0.01


def test_exact_response_gives_exact_parameters():
    f = np.array([0.1, 0.5, 1.3, 2.9, 4.7, 7.1])
    df = describing_function_from_response("pitch", f, reduced_model_response(f, 3.0, 0.041))
    fit = fit_delay_given_fb(df, 3.0)
    assert fit.tau_s == pytest.approx(0.041, abs=1e-9)
    both = fit_fb_and_delay(df)
    assert both.fb_hz == pytest.approx(3.0, rel=1e-6)


def test_general_fitter_on_a_resonance():
    def model_fn(f, freq_hz, damping):
        wn, s = 2 * np.pi * freq_hz, 2j * np.pi * f
        return wn * wn / (s * s + 2 * damping * wn * s + wn * wn)

    run = simulate(Model.from_dict({"name": "r", "blocks": [
        {"effect": "resonance", "freq_hz": 5.7, "damping": 0.24}]}), "heave", rate_hz=200.0)
    rng = np.random.default_rng(4)
    y = run.acc[:, 2] + 0.02 * rng.standard_normal(run.t_s.shape)
    df = estimate_describing_function((run.t_s, run.u[:, 2]), (run.t_s, y), "heave",
                                      output_domain="acceleration")
    r = fit_model_params(df, model_fn, [[3.0, 0.5], [8.0, 0.2]], ([0.1, 0.01], [50.0, 5.0]),
                         names=("freq_hz", "damping"))
    assert r["freq_hz"] == pytest.approx(5.7, rel=0.02)
    assert r["damping"] == pytest.approx(0.24, rel=0.1)
    lo, hi = r.ci("freq_hz")
    assert lo < 5.7 < hi
    assert np.allclose(r.response(df.freq_hz), model_fn(df.freq_hz, *r.values))
    assert set(r.to_dict()) >= {"freq_hz", "damping", "ci95", "chi2_red"}


def test_noisy_lines_weigh_less():
    df = _measured(1.0, 0.03, noise=0.3, seed=5)
    sg, sp = line_sigmas(df)
    assert sp[-1] > 10 * sp[1]  # the 1 Hz filter leaves little signal at 7 Hz


def test_too_few_lines_refused():
    df = describing_function_from_response("heave", np.array([1.0]), np.array([1.0 + 0j]))
    with pytest.raises(AnalysisError):
        fit_delay_given_fb(df, 5.0)
