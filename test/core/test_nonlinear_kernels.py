"""The nonlinear blocks' compiled batch simulations give what their real-time states give."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.core.registry import block_from_dict

CASES = [
    {"effect": "rate_limit", "max_rate": 0.05},
    {"effect": "backlash", "width": 0.003},
    {"effect": "hysteresis", "width": 0.002},
    {"effect": "friction", "freq_hz": 6.0, "damping": 0.7, "coulomb": 0.5},
]


@pytest.mark.parametrize("spec", CASES, ids=[c["effect"] for c in CASES])
def test_batch_simulate_equals_stepping(spec):
    block = block_from_dict(spec)
    dt = 0.002
    t = np.arange(0.0, 4.0, dt)
    x = 0.01 * np.sin(2 * np.pi * 1.3 * t) + 0.004 * np.sin(2 * np.pi * 5.1 * t)
    pos = np.stack([x, -0.5 * x], axis=1)
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    batch = block.simulate(dt, pos, vel, acc)
    state = block.new_state(dt, pos[0])
    steps = [state.step(pos[i], vel[i], acc[i]) for i in range(t.shape[0])]
    for k, name in enumerate(("position", "velocity")):
        stepped = np.array([s[k] for s in steps])
        assert np.allclose(batch[k], stepped, atol=1e-9), name
    # the effect is really there: the output differs from the input
    assert np.max(np.abs(batch[0] - pos)) > 1e-4
