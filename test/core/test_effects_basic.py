"""The reduced-model effects: time stepping against each block's own transfer function."""

import numpy as np
import pytest

from stewart_emulator.core.effects.lowpass import Lowpass
from stewart_emulator.core.effects.platform_filter import PlatformFilter
from stewart_emulator.core.effects.resonance import Resonance
from stewart_emulator.core.effects.gain import Gain
from stewart_emulator.core.effects.rate_limit import RateLimit, rate_limit_df
from stewart_emulator.core.registry import EFFECTS, block_from_dict
from stewart_emulator.errors import ConfigError

LINEAR = [PlatformFilter(fb_hz=5.0), PlatformFilter(fb_hz=1.0), Lowpass(fc_hz=5.0, order=1),
          Lowpass(fc_hz=3.0, order=2), Resonance(freq_hz=6.0, damping=0.3), Gain(k=0.9)]


def steady_response(block, f_hz, dt_s=0.001, mode="state"):
    """Simulate a sine through the block; return output/input at f (last 3 periods)."""
    n_per = int(round(1 / (f_hz * dt_s)))
    periods = 3 + int(np.ceil(4.0 * f_hz))  # >= 4 s to settle (fb = 1 Hz: tau 0.16 s)
    t = np.arange(periods * n_per) * dt_s
    w = 2 * np.pi * f_hz
    u = np.sin(w * t)[:, None]
    du, ddu = w * np.cos(w * t)[:, None], -w * w * np.sin(w * t)[:, None]
    if mode == "state":
        st = block.new_state(dt_s, np.zeros(1))
        out = np.array([st.step(u[i], du[i], ddu[i]) for i in range(len(t))])[:, :, 0]
        y, v, a = out[:, 0], out[:, 1], out[:, 2]
    else:
        y, v, a = (x[:, 0] for x in block.simulate(dt_s, u, du, ddu))
    last = slice(len(t) - 3 * n_per, len(t))
    ph = np.exp(-1j * w * t[last])

    def coef(x):
        return 2 * np.mean(x[last] * ph)

    cu = coef(u[:, 0])
    return coef(y) / cu, coef(v) / cu / (1j * w), coef(a) / cu / (1j * w) ** 2


@pytest.mark.parametrize("block", LINEAR, ids=repr)
@pytest.mark.parametrize("f_hz", [0.5, 2.0, 5.0])
@pytest.mark.parametrize("mode", ["state", "batch"])
def test_linear_block_matches_transfer_function(block, f_hz, mode):
    h, hv, ha = steady_response(block, f_hz, mode=mode)
    expected = complex(block.transfer(np.array(2j * np.pi * f_hz)))
    # position, and velocity / acceleration from the filter states (not differencing)
    for got in (h, hv, ha):
        assert abs(got / expected - 1) < 2e-3


@pytest.mark.parametrize("block", LINEAR[:5], ids=repr)
def test_state_space_equals_analytic_transfer(block):
    a, b, c, d = block.state_space()
    for f in (0.1, 1.0, 5.0, 20.0):
        s = 2j * np.pi * f
        h_ss = c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d
        assert abs(h_ss - block.transfer(np.array(s))) < 1e-9


def test_platform_filter_is_eq1():
    pf = PlatformFilter(fb_hz=5.0)
    h = pf.frequency_response(np.array([5.0]))[0]
    assert abs(abs(h) - 0.5) < 1e-12  # |1/(1+j)^2| = 1/2 at fb
    assert abs(np.degrees(np.angle(h)) + 90.0) < 1e-9


def test_rate_limit_df_and_step():
    rl = RateLimit(max_rate=0.1)
    assert rate_limit_df(1.0, 0.01, 0.1) == 1.0  # A w = 0.063 < 0.1: linear
    df = rate_limit_df(1.0, 0.1, 0.1)  # A w = 0.63 >> 0.1: strongly limited
    assert abs(df) < 0.3 and np.angle(df) < -0.5
    st = rl.new_state(0.01, np.zeros(1))
    y = [st.step(np.array([1.0]), np.zeros(1), np.zeros(1))[0][0] for _ in range(5)]
    assert np.allclose(np.diff([0.0] + y), 0.001)


def test_registry_rejects_bad_blocks():
    with pytest.raises(ConfigError, match="unknown effect"):
        block_from_dict({"effect": "warp_drive"})
    with pytest.raises(ConfigError, match="outside"):
        block_from_dict({"effect": "delay", "tau_s": -0.01})
    with pytest.raises(ConfigError, match="needs parameter"):
        block_from_dict({"effect": "platform_filter"})
    with pytest.raises(ConfigError, match="no parameter"):
        block_from_dict({"effect": "gain", "k": 1.0, "kk": 2})
    with pytest.raises(ConfigError, match="unknown DOF"):
        block_from_dict({"effect": "gain", "k": 1.0, "dofs": ["up"]})
    assert {"platform_filter", "delay", "gain", "lowpass", "resonance",
            "rate_limit"} <= set(EFFECTS)
