"""Model chains: YAML round trip, Eq. 9 frequency response, batch vs real-time stepping."""

import numpy as np
import pytest

from stewart_emulator.core.model import Model, ModelStepper
from stewart_emulator.errors import ConfigError


def eq9(f_hz, fb_hz, tau_s):
    s = 2j * np.pi * np.asarray(f_hz)
    return np.exp(-tau_s * s) / (1 + s / (2 * np.pi * fb_hz)) ** 2


def test_reduced_model_frequency_response_is_eq9():
    m = Model.reduced(5.0, 0.035)
    f = np.linspace(0.05, 10, 50)
    assert np.allclose(m.frequency_response(f, "pitch"), eq9(f, 5.0, 0.035), atol=1e-12)


def test_yaml_round_trip(tmp_path):
    m = Model.from_dict({"name": "x", "blocks": [
        {"effect": "platform_filter", "fb_hz": 5.0},
        {"effect": "resonance", "freq_hz": 6.0, "damping": 0.3, "dofs": ["heave"]},
        {"effect": "delay", "tau_s": 0.02}]})
    m.save(tmp_path / "m.yaml")
    m2 = Model.load(tmp_path / "m.yaml")
    assert m2 == m
    f = np.array([1.0, 6.0])
    assert not np.allclose(m2.frequency_response(f, "heave"), m2.frequency_response(f, "sway"))


def test_bad_model_files(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nblocks:\n  - effect: delay\n    tau_s: -1\n")
    with pytest.raises(ConfigError, match="block 1"):
        Model.load(p)
    p.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        Model.load(p)
    with pytest.raises(ConfigError, match="cannot read"):
        Model.load(tmp_path / "missing.yaml")


def test_fractional_delay_is_exact_not_rounded():
    """A 3.5-tick delay at 100 Hz shifts a sine by exactly 35 ms."""
    m = Model.from_dict({"name": "d", "blocks": [{"effect": "delay", "tau_s": 0.035}]})
    t = np.arange(0, 5, 0.01)
    u = np.zeros((len(t), 6))
    u[:, 2] = np.sin(2 * np.pi * 0.5 * t)
    y, _, _ = m.simulate(t, u)
    late = t > 0.1
    expected = np.sin(2 * np.pi * 0.5 * (t - 0.035))
    assert np.max(np.abs(y[late, 2] - expected[late])) < 2e-4  # linear interp. of 0.5 Hz


def test_stepper_equals_batch_simulation():
    m = Model.from_dict({"name": "x", "blocks": [
        {"effect": "platform_filter", "fb_hz": 3.0},
        {"effect": "resonance", "freq_hz": 8.0, "damping": 0.4}]})
    rng = np.random.default_rng(3)
    t = np.arange(0, 2, 0.002)
    u = np.cumsum(rng.normal(size=(len(t), 6)), axis=0) * 1e-3
    y_batch, v_batch, _ = m.simulate(t, u)
    st = ModelStepper(m, 0.002, pos0=u[0])
    z = np.zeros(6)
    y_step = np.array([st.step(u[i], z, z)[0] for i in range(len(t))])
    assert np.max(np.abs(y_step - y_batch)) < 1e-12 + 1e-9 * np.max(np.abs(u))


def test_parameter_change_keeps_output_continuous():
    """Switching fb 1 -> 5 -> 10 Hz mid-motion keeps the filter state: the position stays
    continuous (each position step is the integral of the velocity)."""
    st = ModelStepper(Model.reduced(1.0, 0.0), 0.002)
    z = np.zeros(6)
    ys, vs = [], []
    for k in range(1500):
        if k == 500:
            st.set_model(Model.reduced(5.0, 0.0))
        if k == 1000:
            st.set_model(Model.reduced(10.0, 0.0))
        u = np.full(6, np.sin(2 * np.pi * 0.5 * k * 0.002) * 0.1)
        y, v, _ = st.step(u, z, z)
        ys.append(y[0])
        vs.append(v[0])
    ys, vs = np.array(ys), np.array(vs)
    integral = 0.5 * (vs[1:] + vs[:-1]) * 0.002
    assert np.max(np.abs(np.diff(ys) - integral)) < 2e-5  # a jump of 0.1 mm would show
    # (the acceleration does change at a switch: the emulator ramps such changes)


def test_zero_delay_block_is_allowed():
    m = Model.from_dict({"name": "z", "blocks": [{"effect": "delay", "tau_s": 0.0},
                                                 {"effect": "platform_filter", "fb_hz": 5.0}]})
    t = np.arange(0, 1, 0.01)
    u = np.zeros((len(t), 6))
    u[:, 0] = np.sin(t)
    y, _, _ = m.simulate(t, u)
    st = ModelStepper(m, 0.01)
    assert np.all(np.isfinite(y)) and st.step(u[1], u[1] * 0, u[1] * 0)[0].shape == (6,)
