"""The full_dynamics block: registration, static bias, time stepping vs its linearisation and
vs a reference integration, limits, and the paper's Table 4."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stewart_emulator.core.dofs import DOFS, dof_index
from stewart_emulator.core.effects.full_dynamics import FullDynamics
from stewart_emulator.core.full_model_fit import (FIT_FREQ_HZ, PAPER_TABLE4_TB_S,
                                                  fit_first_order_delay, table4)
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import EFFECTS, block_from_dict
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.errors import ConfigError, KinematicsError

MODEL_YAML = Path(__file__).resolve().parents[2] / "config" / "models" / "mpi_full.yaml"
BLOCK = FullDynamics()


def hold(block: FullDynamics, dt_s: float, n: int, pos: np.ndarray) -> np.ndarray:
    st = block.new_state(dt_s, np.zeros(6))
    zero = np.zeros(6)
    for _ in range(n):
        out = st.step(pos, zero, zero)[0]
    return out


def test_registered_coupled_and_configurable():
    assert EFFECTS["full_dynamics"] is FullDynamics
    block = block_from_dict({"effect": "full_dynamics", "kc": 12000.0})
    assert block.platform_params().control.kd_n_s_m == 7 * 12000.0
    with pytest.raises(ConfigError, match="six"):
        FullDynamics(dofs=["heave"])
    with pytest.raises(ConfigError, match="dof"):
        BLOCK.frequency_response(np.array([1.0]))
    with pytest.raises(ConfigError):
        FullDynamics(kc=-1.0)


def test_model_file_is_the_paper_section_iii_model():
    model = Model.load(MODEL_YAML)
    assert [b.effect for b in model.blocks] == ["full_dynamics", "delay"]
    assert np.allclose(model.delay_s(), 0.035)
    assert model.blocks[0] == FullDynamics()  # the paper's parameters are the defaults


def test_static_heave_bias_from_ks_is_sub_mm():
    plant_n = BLOCK.new_state(0.001, np.zeros(6)).plant.legs(np.zeros(6))[1]
    expected = -(1 - 0.9973) * 250 * 9.81 / (21000.0 * np.sum(plant_n[:, 2] ** 2))
    bias = BLOCK.new_state(0.001, np.zeros(6)).output()[2]
    assert -1e-3 < bias < -1e-5
    assert abs(bias / expected - 1) < 0.1
    assert abs(FullDynamics(ks=1.0).new_state(0.001, np.zeros(6)).output()[2]) < 1e-9
    # a platform started exactly at the command settles slowly into the same bias
    st = BLOCK.new_state(0.001, np.zeros(6))
    st.z[:] = 0.0
    st.zdot = st.plant.rhs(st.z, st.lin.ref_eq, np.zeros(6))
    zero = np.zeros(6)
    for _ in range(1000):
        st.step(zero, zero, zero)
    assert 0.05 * expected > st.output()[2] > 0.5 * expected


def sine_response(block: FullDynamics, dof: str, freq_hz: float, rate_hz: float,
                  amp: float, periods: int = 8) -> complex:
    """Fundamental of the block's output over the input, fitted on the last half."""
    dt, j = 1.0 / rate_hz, dof_index(dof)
    t = np.arange(1, int(periods / freq_hz * rate_hz) + 1) * dt
    w = 2 * np.pi * freq_hz
    st = block.new_state(dt, np.zeros(6))
    out = np.empty(t.size)
    for k, tk in enumerate(t):
        pos, vel = np.zeros(6), np.zeros(6)
        pos[j], vel[j] = amp * np.sin(w * tk), amp * w * np.cos(w * tk)
        out[k] = st.step(pos, vel, np.zeros(6))[0][j]
    half = t > t[-1] / 2
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t], 1)[half]
    coef = np.linalg.lstsq(basis, out[half], rcond=None)[0]
    return complex(coef[0], coef[1]) / amp


@pytest.mark.parametrize("dof,freq_hz,rate_hz", [("roll", 5.9, 1000.0), ("surge", 4.7, 1000.0),
                                                 ("yaw", 2.3, 100.0), ("heave", 2.3, 100.0)])
def test_time_stepping_matches_own_linearised_response(dof, freq_hz, rate_hz):
    amp = 0.002
    h_sim = sine_response(BLOCK, dof, freq_hz, rate_hz, amp)
    h_lin = BLOCK.frequency_response(np.array(freq_hz), dof=dof)
    assert abs(abs(h_sim) / abs(h_lin) - 1) < 3e-3
    assert abs(np.degrees(np.angle(h_sim / h_lin))) < 0.3
    assert abs(h_lin) < 0.999 or dof == "heave"  # a real roll-off, not an identity


def test_stepping_matches_reference_integration_at_every_rate():
    amp = np.array([0.08, 0.06, 0.03, 0.05, 0.04, 0.12])
    w = 2 * np.pi / np.array([5.0, 4.0, 2.0, 3.0, 3.5, 6.0])

    def cmd(t):
        return amp * (1 - np.cos(w * t)), amp * w * np.sin(w * t)

    st0 = BLOCK.new_state(0.001, np.zeros(6))
    plant = st0.plant

    def rhs(t, z):
        return plant.rhs(z, *plant.command(*cmd(t)))

    t_end = 1.0
    ref = solve_ivp(rhs, (0, t_end), st0.z, method="Radau", rtol=1e-9, atol=1e-11,
                    dense_output=True)
    for rate in (100.0, 1000.0):
        st = BLOCK.new_state(1 / rate, np.zeros(6))
        err = 0.0
        for k in range(1, int(t_end * rate) + 1):
            err = max(err, np.abs(st.step(*cmd(k / rate), np.zeros(6))[0]
                                  - ref.sol(k / rate)[:6]).max())
        assert err < 3e-5, f"{rate} Hz: pose error {err:.2e}"
        assert st.saturation_events == 0


def _moving(n: int, rate_hz: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """A six-DOF command and its rates: ``scale`` 1 stays inside the leg limits, 3 drives the
    legs into their velocity and acceleration limits."""
    t = np.arange(n) / rate_hz
    amp = scale * np.array([0.08, 0.06, 0.03, 0.05, 0.04, 0.12])
    w = 2 * np.pi / np.array([5.0, 4.0, 2.0, 3.0, 3.5, 6.0])
    return amp * (1 - np.cos(np.outer(t, w))), amp * w * np.sin(np.outer(t, w))


@pytest.mark.parametrize("rate_hz,actuator_mass_kg,scale", [
    (1000.0, 0.0, 1.0), (100.0, 0.0, 1.0), (100.0, 4.0, 1.0), (100.0, 0.0, 3.0)])
def test_compiled_tick_is_the_numpy_tick(rate_hz, actuator_mass_kg, scale):
    """The compiled kernel does the numpy classes' arithmetic: pose, rates and accelerations
    agree to rounding (1e-11 of their size) tick by tick, limits counted alike; a batch run
    is the ticks row by row."""
    block = BLOCK.with_params(actuator_mass_kg=actuator_mass_kg)
    pos, vel = _moving(1500, rate_hz, scale)
    fast, ref = (block.new_state(1 / rate_hz, np.zeros(6)) for _ in range(2))
    got, want = [], []
    for i in range(pos.shape[0]):
        got.append(fast.step(pos[i], vel[i], None))
        want.append(ref.step_reference(pos[i], vel[i], None))
    for k in range(3):
        a, b = np.array([g[k] for g in got]), np.array([w[k] for w in want])
        assert np.max(np.abs(a - b)) <= 1e-11 * max(1.0, np.max(np.abs(b))), k
    assert fast.saturation_events == ref.saturation_events
    assert (ref.saturation_events > 100) == (scale > 1)
    batch = block.simulate(1 / rate_hz, pos, vel, np.zeros_like(pos))
    for k in range(3):
        assert np.array_equal(batch[k], np.array([g[k] for g in got])), k


def test_non_finite_state_raises_and_names_the_tick():
    st = BLOCK.new_state(0.01, np.zeros(6))
    pos, vel = _moving(20, 100.0, 1.0)
    vel[7, 2] = np.nan
    with pytest.raises(KinematicsError, match="tick 7"):
        st.run(pos, vel)


def test_limits_hold_and_count_at_100_hz():
    pos = np.zeros(6)
    pos[2] = 0.1  # a 100 mm heave step: far beyond 0.3 m/s in one tick
    st = BLOCK.new_state(0.01, np.zeros(6))
    zero = np.zeros(6)
    prev = st.output()
    for _ in range(300):
        out, vel, _ = st.step(pos, zero, zero)
        leg_rate = np.abs(st.plant.command(out, vel)[1]).max()
        assert leg_rate < 0.3 * 1.2
        prev = out
    assert st.saturation_events > 0
    assert abs(prev[2] - 0.1) < 1e-3


def test_table4_reproduced():
    fits = table4()
    for dof in DOFS:
        rel = fits[dof].t_b_s / PAPER_TABLE4_TB_S[dof] - 1
        assert abs(rel) < 0.2, f"{dof}: t_b {fits[dof].t_b_s:.5f} s ({rel:+.0%})"
        assert abs(fits[dof].tau_s - 0.035) < 1e-3
    assert abs(fits["surge"].t_b_s / fits["heave"].t_b_s - 6.9) < 1.0


def test_simulated_describing_function_gives_the_same_fit():
    model = Model.load(MODEL_YAML)
    sig = default_multisine("pitch", period_s=10.0, n_periods=1, fade_s=1.0)
    rate = 250.0
    t = np.arange(0.0, sig.duration_s, 1 / rate)
    u = sig.sample(t)
    vel, acc = sig.sample_rates(t)
    y = model.simulate(t, u, vel, acc)[0][:, dof_index("pitch")]
    lo, hi = sig.measurement_window_s
    win = (t >= lo) & (t < hi)
    ph = np.exp(-2j * np.pi * np.outer(FIT_FREQ_HZ, t[win]))
    resp = (ph @ y[win]) / (ph @ u[win, dof_index("pitch")])
    fit_sim = fit_first_order_delay(FIT_FREQ_HZ, resp)
    fit_lin = table4()["pitch"]
    assert abs(fit_sim.t_b_s / fit_lin.t_b_s - 1) < 0.05
    assert abs(fit_sim.tau_s - fit_lin.tau_s) < 3e-4


def test_fit_helper_recovers_a_known_first_order_delay():
    f = FIT_FREQ_HZ
    s = 2j * np.pi * f
    fit = fit_first_order_delay(f, 1.002 * np.exp(-0.035 * s) / (0.0056 * s + 1))
    assert np.isclose(fit.t_b_s, 0.0056, rtol=1e-4) and np.isclose(fit.tau_s, 0.035, atol=1e-6)
    assert np.isclose(fit.gain, 1.002, rtol=1e-6)


def test_actuator_mass_adds_m_a_over_kd_to_the_heave_time_constant():
    """Numeric against analytic: an axial moving mass m_a per leg adds m_a J^T J to the mass
    matrix, so the first-order time constant t_b ~ M / (Kd sum n_z^2) grows by m_a / Kd in
    heave (the leg directions cancel); zero mass is the paper's model, unchanged."""
    from stewart_emulator.core.full_model_fit import FIT_FREQ_HZ, fit_first_order_delay
    from stewart_emulator.core.model import Model

    def t_b(m_act):
        m = Model.from_dict({"name": "x", "blocks": [
            {"effect": "full_dynamics", "actuator_mass_kg": m_act}]})
        h = m.frequency_response(FIT_FREQ_HZ, "heave")
        return fit_first_order_delay(FIT_FREQ_HZ, h, free_gain=True).t_b_s

    base = Model.from_dict({"name": "p", "blocks": [{"effect": "full_dynamics"}]})
    zero = Model.from_dict({"name": "z", "blocks": [
        {"effect": "full_dynamics", "actuator_mass_kg": 0.0}]})
    np.testing.assert_array_equal(base.frequency_response(FIT_FREQ_HZ, "roll"),
                                  zero.frequency_response(FIT_FREQ_HZ, "roll"))
    kd = 7 * base.blocks[0].kc
    gain = t_b(10.0) - t_b(0.0)
    assert gain == pytest.approx(10.0 / kd, rel=0.1)
