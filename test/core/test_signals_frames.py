"""Command signals and attitude conventions."""

import numpy as np
import pytest

from stewart_emulator.core import frames
from stewart_emulator.core.signals import (
    Circle, ExpSweep, Replay, Step, check_performable, default_multisine, signal_from_dict)
from stewart_emulator.errors import SignalError


def test_multisine_lines_are_exact_and_acceleration_amplitudes_hold():
    sig = default_multisine("heave", period_s=10.0, n_periods=2, fade_s=1.0)
    t0, t1 = sig.measurement_window_s
    t = np.arange(t0, t1, 0.001)
    _, acc = sig.sample_rates(t)
    spec = np.fft.rfft(acc[:, 2]) / len(t) * 2
    f = np.fft.rfftfreq(len(t), 0.001)
    for fk, ak in zip(sig.freq_hz, sig.accel_amp):
        k = int(np.argmin(np.abs(f - fk)))
        assert abs(f[k] - fk) < 1e-9 and abs(abs(spec[k]) - ak) < 1e-6 * max(ak, 1e-3) + 1e-9
    excited = {int(round(fk * 20)) for fk in sig.freq_hz}  # two periods: bin = 20 f
    others = [abs(spec[k]) for k in range(1, 200) if k not in excited]
    assert max(others) < 1e-9  # nothing between the lines
    assert max(sig.freq_hz) == pytest.approx(7.1)


def test_signals_start_and_end_at_rest():
    for sig in (default_multisine("pitch"), ExpSweep("yaw", accel_amp=1.0), Circle()):
        x = sig.sample(np.array([0.0, sig.duration_s]))
        v, _ = sig.sample_rates(np.array([0.0, sig.duration_s]))
        assert np.allclose(x, 0, atol=1e-9) and np.allclose(v, 0, atol=1e-5)
        check_performable(sig)


def test_unperformable_signals_are_refused():
    with pytest.raises(SignalError, match="outside the MPI platform range"):
        check_performable(Step("heave", 0.3))
    with pytest.raises(SignalError, match="acceleration"):
        check_performable(default_multisine("surge", scale=4.0))
    with pytest.raises(SignalError, match="whole multiple"):
        signal_from_dict({"type": "multisine", "dof": "heave", "freq_hz": [0.123],
                          "accel_amp": [0.1]})
    with pytest.raises(SignalError, match="unknown signal type"):
        signal_from_dict({"type": "zigzag"})


def test_replay_csv(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("t_s,heave,pitch\n0,0,0\n1,0.1,0.01\n2,0,0\n")
    r = Replay.from_csv(p)
    assert r.sample(np.array([0.5]))[0, 2] == pytest.approx(0.05)
    p.write_text("t_s,warp\n0,1\n")
    with pytest.raises(SignalError, match="unknown column"):
        Replay.from_csv(p)


def test_euler_quaternion_round_trip_and_rates():
    rng = np.random.default_rng(1)
    rpy = rng.uniform(-0.6, 0.6, size=(100, 3))
    q = frames.euler_to_quat(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    assert np.allclose(frames.quat_to_euler(q), rpy)
    r = frames.quat_to_matrix(q)
    assert np.allclose(r[5], frames.euler_to_matrix(rpy[5]))
    d = rng.normal(size=(100, 3))
    assert np.allclose(frames.body_rates_to_euler(rpy, frames.euler_rates_to_body(rpy, d)), d)
    # body angular acceleration = d/dt of the body rates (central differences)
    dd = rng.normal(size=3)
    h = 1e-6
    a0, d0 = rpy[0], d[0]
    w = [frames.euler_rates_to_body(a0 + s * h * d0 + 0.5 * (s * h) ** 2 * dd, d0 + s * h * dd)
         for s in (-1, 1)]
    assert np.allclose((w[1] - w[0]) / (2 * h), frames.euler_accel_to_body(a0, d0, dd), atol=1e-5)
    # REP-103 <-> aerospace conversion is its own inverse and flips y, z
    x = np.arange(6.0)
    assert np.allclose(frames.aerospace_to_rep103(frames.aerospace_to_rep103(x)), x)
    assert frames.aerospace_to_rep103(x)[2] == -2.0
