"""A recording's outputs before its first setpoint are no part of the measurement (the motion
base rises from settled before it takes its commander's setpoints, docs/operation.md)."""

from __future__ import annotations

import numpy as np

from stewart_emulator.analysis.measurement import make_run, measure
from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.core.signals import default_multisine


def test_outputs_before_the_first_setpoint_change_nothing():
    sig = default_multisine("heave", period_s=10.0, n_periods=2, fade_s=1.0)
    t_sp = 3.0 + np.arange(0.0, sig.duration_s, 0.01)
    sp = TimeSeries(t_sp, sig.sample(t_sp - 3.0), DOFS, "/stewart/setpoint")
    # the pose: the setpoint 20 ms later, and before the first setpoint a rise from -0.22 m
    t_out = np.arange(0.0, t_sp[-1], 0.01)
    x = sig.sample(np.clip(t_out - 3.02, 0.0, None)) * (t_out >= 3.02)[:, None]
    rise = t_out < 2.75
    x[rise, 2] = -0.22 * (1 - (t_out[rise] / 2.75) ** 3)
    whole = TimeSeries(t_out, x, DOFS, "/stewart/platform/pose")
    cropped = whole.since(float(t_sp[0]))
    assert cropped.t_s[0] >= t_sp[0] and len(cropped) < len(whole)
    assert whole.since(-1.0) is whole
    a = measure([make_run(sp, whole, "heave")], "heave").dfs[0]
    b = measure([make_run(sp, cropped, "heave")], "heave").dfs[0]
    assert np.array_equal(a.gain, b.gain) and np.array_equal(a.phase_deg, b.phase_deg)
    # and the response is what it is: the 20 ms delay, unit gain
    assert np.allclose(a.gain, 1.0, atol=1e-3)
    assert np.allclose(a.phase_deg, -360.0 * a.freq_hz * 0.02, atol=0.5)
