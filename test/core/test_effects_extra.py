"""Each extra effect: time step against its frequency response or describing function."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.core.effects.numeric_df import numeric_df, sine_response
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import EFFECTS, block_from_dict
from stewart_emulator.errors import ConfigError

LINEAR_CASES = [
    ({"effect": "washout", "fc_hz": 0.3, "order": 1}, 0.5),
    ({"effect": "washout", "fc_hz": 0.3, "order": 2}, 0.4),
    ({"effect": "actuator_inertia", "freq_hz": 6.0, "damping": 0.4, "mass_ratio": 0.6}, 4.0),
    ({"effect": "sample_hold", "period_s": 0.04}, 2.5),
    ({"effect": "bias", "offset_m": 0.01}, 1.0),
]


def fundamental(t, y, f):
    """Fundamental of y over a sine of unit amplitude on the last whole period."""
    n = int(round(1 / (f * (t[1] - t[0]))))
    ph = np.exp(-2j * np.pi * f * t[-n - 1:-1])
    return 2 * np.mean(y[-n - 1:-1] * ph) / -1j


@pytest.mark.parametrize("spec,f", LINEAR_CASES)
def test_linear_time_step_matches_frequency_response(spec, f):
    block = block_from_dict(dict(spec, dofs=["heave"]))
    t, y = sine_response(block, f, 1.0, samples_per_period=1000, n_periods=12)
    measured = fundamental(t, y[:, 0], f)
    analytic = complex(block.frequency_response(np.array([f]))[0])
    assert abs(measured - analytic) < 2e-3 * max(1.0, abs(analytic))


@pytest.mark.parametrize("spec,f", LINEAR_CASES)
def test_state_step_matches_batch(spec, f):
    block = block_from_dict(dict(spec, dofs=["heave"]))
    dt = 0.002
    t = np.arange(0, 3, dt)
    pos = 0.05 * np.sin(2 * np.pi * f * t)[:, None]
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    yb, _, _ = block.simulate(dt, pos, vel, acc)
    st = block.new_state(dt, yb[0].copy())
    ys = np.array([st.step(pos[i], vel[i], acc[i])[0] for i in range(len(t))])
    assert np.max(np.abs(ys[5:] - yb[5:])) < 1e-6 + 1e-3 * np.max(np.abs(yb))


@pytest.mark.parametrize("amp", [0.004, 0.01, 0.05])
def test_backlash_numeric_df_matches_analytic(amp):
    block = block_from_dict({"effect": "backlash", "width": 0.006})
    analytic = complex(block.frequency_response(np.array([1.0]), amplitude=amp)[0])
    numeric = numeric_df(block, 1.0, amp, samples_per_period=4000, n_periods=3)
    assert abs(numeric - analytic) < 2e-3
    assert abs(analytic) < 1.0


@pytest.mark.parametrize("amp", [0.05, 0.2])
def test_hysteresis_numeric_df_matches_sharp_loop(amp):
    block = block_from_dict({"effect": "hysteresis", "width": 0.004})
    analytic = complex(block.frequency_response(np.array([2.0]), amplitude=amp)[0])
    numeric = numeric_df(block, 2.0, amp, samples_per_period=4000, n_periods=3)
    assert abs(numeric - analytic) < 0.1 * abs(analytic.imag) + 1e-4
    assert analytic.imag < 0 and abs(analytic) > 1.0


@pytest.mark.parametrize("f,amp", [(1.0, 0.02), (3.0, 0.005), (6.0, 0.003)])
def test_friction_numeric_df_matches_equivalent_linearisation(f, amp):
    block = block_from_dict({"effect": "friction", "freq_hz": 5.0, "damping": 0.5,
                             "coulomb": 0.5})
    analytic = complex(block.frequency_response(np.array([f]), amplitude=amp)[0])
    numeric = numeric_df(block, f, amp, samples_per_period=2000, n_periods=8)
    assert abs(numeric - analytic) < 0.02 * abs(analytic)
    linear = complex(block.with_params(coulomb=0.0).frequency_response(np.array([f]))[0])
    assert abs(numeric - linear) > 0.025 * abs(linear)


def test_friction_without_coulomb_is_a_resonance():
    fr = block_from_dict({"effect": "friction", "freq_hz": 5.0, "damping": 0.3, "coulomb": 0.0})
    t, y = sine_response(fr, 3.0, 0.01, samples_per_period=2000, n_periods=10)
    res = EFFECTS["resonance"](freq_hz=5.0, damping=0.3)
    assert abs(fundamental(t, y[:, 0], 3.0) / 0.01
               - complex(res.frequency_response(np.array([3.0]))[0])) < 5e-3


@pytest.mark.parametrize("spec,value", [
    ({"effect": "coupling", "k": 0.07, "dofs": ["heave", "pitch"]}, 0.07),
    ({"effect": "lever_arm", "r_m": 0.4, "dofs": ["pitch", "surge"]}, 0.4),
    ({"effect": "misalignment", "angle_rad": 0.03, "dofs": ["surge", "sway"]}, np.sin(0.03)),
])
def test_cross_blocks_time_step_matches_cross_response(spec, value):
    block = block_from_dict(spec)
    t, y = sine_response(block, 1.3, 1.0, samples_per_period=500, n_periods=3)
    measured = fundamental(t, y[:, 1], 1.3)
    frm, to = spec["dofs"]
    analytic = complex(block.cross_response(np.array([1.3]), frm, to)[0])
    assert abs(measured - analytic) < 1e-6 and abs(analytic - value) < 1e-12


def test_cross_block_in_a_model_reaches_the_undriven_dof():
    m = Model.from_dict({"name": "c", "blocks": [
        {"effect": "platform_filter", "fb_hz": 5.0},
        {"effect": "coupling", "k": 0.1, "dofs": ["heave", "pitch"]}]})
    t = np.arange(0, 4, 0.002)
    u = np.zeros((len(t), 6))
    u[:, 2] = 0.01 * np.sin(2 * np.pi * t)
    pos, _, _ = m.simulate(t, u)
    assert np.allclose(pos[:, 4], 0.1 * pos[:, 2])
    assert m.to_dict()["blocks"][1]["dofs"] == ["heave", "pitch"]


@pytest.mark.parametrize("spec", [
    {"effect": "coupling", "k": 0.1},
    {"effect": "coupling", "k": 0.1, "dofs": ["heave", "heave"]},
    {"effect": "lever_arm", "r_m": 0.1, "dofs": ["surge", "pitch"]},
    {"effect": "misalignment", "angle_rad": 0.1, "dofs": ["surge", "pitch"]},
    {"effect": "washout", "fc_hz": 0.1, "order": 3},
    {"effect": "sample_hold", "period_s": 0.0},
])
def test_bad_parameters_raise_config_error(spec):
    with pytest.raises(ConfigError):
        block_from_dict(spec)


def test_sample_hold_holds_for_a_whole_period():
    block = block_from_dict({"effect": "sample_hold", "period_s": 0.01})
    pos = np.arange(20, dtype=float)[:, None]
    y, _, _ = block.simulate(0.002, pos, pos, pos)
    # samples at 10 ms * m - 1 ms, i.e. half-way between ticks 4 and 5, 9 and 10, ...
    assert y[:, 0].tolist() == [0] * 5 + [4.5] * 5 + [9.5] * 5 + [14.5] * 5


@pytest.mark.parametrize("dt", [0.002, 0.0023])
def test_sample_hold_delay_is_half_a_period_on_any_grid(dt):
    block = block_from_dict({"effect": "sample_hold", "period_s": 0.03})
    f = 2.0
    t = np.arange(0, 10, dt)
    pos = np.sin(2 * np.pi * f * t)[:, None]
    y, _, _ = block.simulate(dt, pos, pos, pos)
    a = np.stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)], axis=1)
    c = np.linalg.lstsq(a[500:], y[500:, 0], rcond=None)[0]
    measured = complex(c[0], c[1])  # y ~ Re(H) sin + Im(H) cos
    h = complex(block.frequency_response(np.array([f]))[0])
    assert abs(measured - h) < 2e-3


def test_bias_shows_only_in_the_mean():
    block = block_from_dict({"effect": "bias", "offset_m": -0.003})
    t, y = sine_response(block, 1.0, 0.01, samples_per_period=100, n_periods=2)
    assert abs(np.mean(y[:-1, 0]) + 0.003) < 1e-9
    assert abs(fundamental(t, y[:, 0], 1.0) - 0.01) < 1e-9


@pytest.mark.parametrize("spec", [
    {"effect": "hysteresis", "width": 0.004},
    {"effect": "backlash", "width": 0.004},
    {"effect": "friction", "freq_hz": 5.0, "damping": 0.5, "coulomb": 0.5},
])
def test_nonlinear_rates_are_kinematically_consistent(spec):
    """The output rate integrates to the output position (an IMU sees rates only)."""
    block = block_from_dict(spec)
    dt = 0.001
    t = np.arange(0, 4, dt)
    pos = (0.02 * np.sin(2 * np.pi * t) + 0.005 * np.sin(2 * np.pi * 3.3 * t))[:, None]
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    y, v, _ = block.simulate(dt, pos, vel, acc)
    integrated = y[0, 0] + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:, 0] + v[:-1, 0])) * dt])
    assert np.max(np.abs(integrated - y[:, 0])) < 0.05 * np.ptp(y[:, 0])
