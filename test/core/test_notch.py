"""The notch (a host mode's bounded inverse): time step against its frequency response."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.core.effects.numeric_df import sine_response
from stewart_emulator.core.model import Model, ModelStepper
from stewart_emulator.core.registry import EFFECTS, block_from_dict
from stewart_emulator.errors import ConfigError

SPEC = {"effect": "notch", "freq_hz": 12.0, "damping": 0.2, "pole_freq_hz": 16.0,
        "pole_damping": 0.6}


def fundamental(t, y, f):
    n = int(round(1 / (f * (t[1] - t[0]))))
    ph = np.exp(-2j * np.pi * f * t[-n - 1:-1])
    return 2 * np.mean(y[-n - 1:-1] * ph) / -1j


def analytic(f_hz, p=SPEC):
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    wz, wp = 2 * np.pi * p["freq_hz"], 2 * np.pi * p["pole_freq_hz"]
    return (wp / wz) ** 2 * (s * s + 2 * p["damping"] * wz * s + wz * wz) / (
        s * s + 2 * p["pole_damping"] * wp * s + wp * wp)


def test_registered_and_analytic():
    block = block_from_dict(SPEC)
    assert EFFECTS["notch"] is type(block)
    f = np.geomspace(0.05, 60.0, 50)
    np.testing.assert_allclose(block.frequency_response(f), analytic(f), rtol=1e-12)
    assert abs(block.dc_gain() - 1.0) < 1e-12
    a, b, c, d = block.section.state_space()
    s = 2j * np.pi * f
    ss = np.array([c @ np.linalg.solve(si * np.eye(2) - a, b) + d for si in s])
    np.testing.assert_allclose(ss, analytic(f), rtol=1e-9)
    # Cancels the mode it names: resonance x notch = the notch's own pole pair.
    res = block_from_dict({"effect": "resonance", "freq_hz": 12.0, "damping": 0.2})
    poles = block_from_dict({"effect": "resonance", "freq_hz": 16.0, "damping": 0.6})
    np.testing.assert_allclose(res.frequency_response(f) * block.frequency_response(f),
                               poles.frequency_response(f), rtol=1e-9)
    assert block.high_frequency_gain() == pytest.approx((16 / 12) ** 2)
    assert block.peak_gain() >= block.high_frequency_gain()


@pytest.mark.parametrize("f", [0.5, 3.0, 7.1, 12.0, 20.0])
def test_time_step_matches_frequency_response(f):
    block = block_from_dict(dict(SPEC, dofs=["heave"]))
    t, y = sine_response(block, f, 1.0, samples_per_period=1000, n_periods=12)
    measured = fundamental(t, y[:, 0], f)
    want = complex(analytic([f])[0])
    assert abs(measured - want) < 2e-3 * max(1.0, abs(want))


def test_state_step_matches_batch_and_rates():
    """Step and batch agree; after a strictly proper block the rates are exact derivatives."""
    model = Model.from_dict({"name": "m", "blocks": [
        {"effect": "platform_filter", "fb_hz": 5.0}, dict(SPEC)]})
    dt = 0.001
    t = np.arange(0, 4, dt)
    u = np.zeros((t.size, 6))
    u[:, 2] = 0.02 * np.sin(2 * np.pi * 1.3 * t) + 0.01 * np.sin(2 * np.pi * 6.1 * t)
    pos, vel, acc = model.simulate(t, u)
    st = ModelStepper(model, dt)
    v_in = np.gradient(u, dt, axis=0)
    a_in = np.gradient(v_in, dt, axis=0)
    steps = np.array([st.step(u[i], v_in[i], a_in[i])[0] for i in range(t.size)])
    assert np.max(np.abs(steps[5:, 2] - pos[5:, 2])) < 1e-6
    k = slice(100, -100)
    np.testing.assert_allclose(vel[k, 2], np.gradient(pos[:, 2], dt)[k], atol=2e-4)
    np.testing.assert_allclose(acc[k, 2], np.gradient(vel[:, 2], dt)[k],
                               atol=1e-2 * np.abs(acc[k, 2]).max())


def test_bad_parameters():
    with pytest.raises(ConfigError):
        block_from_dict(dict(SPEC, pole_damping=0.0))
    with pytest.raises(ConfigError):
        block_from_dict(dict(SPEC, freq_hz=-1.0))


def test_not_a_physical_effect_for_the_diagnosis():
    """A compensator is not a physical effect: the diagnosis's linear library adds blocks
    that have ``state_space`` (diagnose.linear_factory); the notch's class has none."""
    from stewart_emulator.core.blocks import LinearBlock

    cls = EFFECTS["notch"]
    assert cls.linear and not hasattr(cls, "state_space") and not issubclass(cls, LinearBlock)
    assert hasattr(block_from_dict(SPEC).section, "state_space")


@pytest.mark.parametrize("h", [0.0025, 0.002])
def test_acceleration_agrees_with_position_at_emulator_steps(h):
    """At the emulator's substeps the acceleration output (what an IMU's specific force sees)
    and the position output (the pose) agree with the analytic response to 0.5 %: the
    notch's fast poles would amplify a first-order hold's state error to 1.3 %."""
    model = Model.from_dict({"name": "m", "blocks": [
        {"effect": "platform_filter", "fb_hz": 5.0}, dict(SPEC, pole_freq_hz=17.0)]})
    for f in (0.5, 3.0, 7.1):
        w = 2 * np.pi * f
        st = ModelStepper(model, h)
        n = int(round(round(12 * f) / f / h))
        t = np.arange(1, n + 1) * h
        u = np.zeros((n, 6))
        v = np.zeros((n, 6))
        u[:, 2], v[:, 2] = 0.01 * np.sin(w * t), 0.01 * w * np.cos(w * t)
        out = [st.step(u[i], v[i], np.zeros(6)) for i in range(n)]
        sel = t > t[-1] / 2
        e = np.exp(-1j * w * t[sel]) / np.mean(u[sel, 2] * np.exp(-1j * w * t[sel]))
        want = model.frequency_response(np.array([f]), "heave")[0]
        for k, scale in ((0, 1.0), (2, -w * w)):
            got = np.mean(np.array([o[k][2] for o in out])[sel] * e) / scale
            assert abs(got / want - 1) < 5e-3, (f, k, got / want)
