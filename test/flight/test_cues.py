"""The cue-fidelity figures (analysis/cues.py) against cases whose answer is known: a cabin
that is the vehicle scaled and delayed (gain, phase, coherence, rms, correlation), a cabin
that reverses for a known time (false cues), the washout re-run (tilt), a pose with known
extremes (Table 1 use), counters (clipping); and a report written from a recorded bag."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stewart_emulator.analysis.cues import (
    CHANNELS, Thresholds, clipping, cue_fidelity, envelope_use, excited_band, false_cues,
    washout_tilt)
from stewart_emulator.core.cueing import CueingLoop, load_washout
from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.frames import GRAVITY_M_S2 as G, euler_to_quat
from stewart_emulator.core.safety import MPI_AXIS_LIMITS
from stewart_emulator.core.series import TimeSeries
from stewart_emulator.errors import AnalysisError

IMU_FIELDS = tuple(f for _, f, _ in CHANNELS) + ("qx", "qy", "qz", "qw")
T0 = 1_800_000_000.0  # stamps as the pipeline's (s since the epoch)


def imu_series(t, values6, rpy=None, topic="/vehicle/imu"):
    rpy = np.zeros((t.size, 3)) if rpy is None else rpy
    q = euler_to_quat(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    return TimeSeries(t, np.column_stack([values6, q]), IMU_FIELDS, topic)


def motion(t, f0_hz, amp):
    """Each channel a sine at its own frequency (heave about 1 g)."""
    out = np.column_stack([a * np.sin(2 * np.pi * f * (t - T0) + 0.3 * j)
                           for j, (f, a) in enumerate(zip(f0_hz, amp))])
    out[:, 2] += G
    return out


FREQ = (0.5, 0.4, 0.6, 0.3, 0.45, 0.35)
AMP = (1.0, 0.8, 0.6, 0.2, 0.15, 0.1)  # m/s^2, rad/s


def test_a_scaled_delayed_cabin_reads_its_gain_phase_and_coherence():
    k, tau = 0.6, 0.1
    tv = T0 + np.arange(0, 60, 1 / 120)  # the vehicle at 120 Hz, the cabin at 500 Hz
    tc = T0 + np.arange(0, 60, 1 / 500)
    veh = imu_series(tv, motion(tv, FREQ, AMP))
    cab_vals = motion(tc - tau, FREQ, AMP)
    cab_vals[:, 2] -= G
    cab_vals *= k
    cab_vals[:, 2] += G
    cab = imu_series(tc, cab_vals, topic="/stewart/imu/data")
    res = cue_fidelity(veh, cab, (T0 + 5, T0 + 55))
    for c, f0, a in zip(res.channels, FREQ, AMP):
        sp = c.spectrum
        assert c.excited and sp.band_hz[0] <= f0 <= sp.band_hz[1], c.name
        assert sp.band_gain == pytest.approx(k, rel=0.01), c.name
        assert sp.band_phase_deg == pytest.approx(-360 * f0 * tau, abs=1.0), c.name
        assert sp.band_coherence > 0.99
        assert c.rms_vehicle == pytest.approx(a / math.sqrt(2), rel=0.01)
        assert c.rms_cabin == pytest.approx(k * a / math.sqrt(2), rel=0.01)
        # |k e^{-jwt} - 1|: the error's rms
        err = abs(k * np.exp(-2j * np.pi * f0 * tau) - 1) * a / math.sqrt(2)
        assert c.rms_error == pytest.approx(err, rel=0.02)
        assert c.correlation == pytest.approx(math.cos(2 * np.pi * f0 * tau), abs=0.01)
        assert c.false_cue_share < 0.02 * (1 + (c.name == "surge"))
    js = json.loads(json.dumps(res.to_json()))
    assert set(js["channels"]) == {c for c, _, _ in CHANNELS}
    assert js["channels"]["surge"]["lines"]["freq_hz"]


def test_false_cues_count_the_opposite_cue_beyond_the_threshold():
    grid = 50.0
    v = np.ones(500)
    c = 0.5 * np.ones(500)
    c[100:150] = -0.3   # 1.0 s opposite, beyond a 0.17 threshold
    c[300:310] = -0.1   # opposite but below it: not a false cue
    c[400:420] = -0.25  # 0.4 s more
    share, secs, longest, peak = false_cues(v, c, 0.17, grid)
    assert secs == pytest.approx(1.4) and share == pytest.approx(70 / 500)
    assert longest == pytest.approx(1.0) and peak == pytest.approx(0.3)
    assert false_cues(v, v, 0.17, grid) == (0.0, 0.0, 0.0, 0.0)


def test_the_excited_band_holds_the_vehicles_power():
    f = np.linspace(0, 25, 101)
    p = np.where((f > 1.0) & (f < 2.0), 1.0, 1e-6)
    lo, hi = excited_band(f, p)
    assert 1.0 <= lo <= 1.3 and 1.7 <= hi <= 2.0


def test_the_tilt_is_the_washouts_own_and_its_rate_stays_at_the_limit():
    wo = load_washout("mpi_table1")
    rate = 100.0
    tv = T0 + np.arange(0, 20, 1 / 120)
    f = np.zeros((tv.size, 6))
    f[:, 2] = G
    f[tv > T0 + 2, 0] = 3.0  # a sustained 0.3 g surge: tilt at the 3 deg/s rate limit
    veh = imu_series(tv, f)
    loop = CueingLoop(wo, rate)
    loop.start(T0)
    sp_t, sp_pose = [], []
    for i, t in enumerate(tv):
        loop.push(t, f[i, :3], f[i, 3:], (0.0, 0.0))
        n = loop.advance_to(t)
        sp_t += list(loop.out_t_s[:n])
        sp_pose += [p.copy() for p in loop.out_pose[:n]]
    setpoint = TimeSeries(np.array(sp_t), np.array(sp_pose), DOFS, "/stewart/setpoint")
    tilt, pose = washout_tilt(wo, veh, setpoint)
    # the node's own washout (to 1e-5: stamps near 1.8e9 s carry 2e-7 s of rounding, which
    # the step at 2 s turns into 1e-4 m/s^2 of input at one tick)
    np.testing.assert_allclose(pose, setpoint.values, atol=1e-5)
    cab = imu_series(T0 + np.arange(0, 20, 1 / 100), np.tile([0, 0, G, 0, 0, 0], (2000, 1)),
                     topic="/stewart/imu/data")  # a cabin at rest: only the tilt matters here
    res = cue_fidelity(veh, cab, (T0 + 1, T0 + 19), setpoint=setpoint, washout=wo)
    tf = res.tilt.figures()
    assert res.tilt.resim_max_error < 1e-5
    assert tf["pitch"]["max_rate_deg_s"] == pytest.approx(3.0, rel=1e-6)  # rate limited
    assert tf["pitch"]["time_above_threshold_s"] == 0.0
    assert tf["pitch"]["max_angle_deg"] > 5.0 and tf["roll"]["max_rate_deg_s"] < 1e-9
    strict = cue_fidelity(veh, cab, (T0 + 1, T0 + 19), setpoint=setpoint, washout=wo,
                          thresholds=Thresholds(tilt_rate_deg_s=2.0))
    assert strict.tilt.figures()["pitch"]["time_above_threshold_s"] > 1.0


def test_envelope_use_and_clipping_counters():
    t = T0 + np.arange(0, 10, 0.002)
    pose = np.zeros((t.size, 6))
    w = 2 * np.pi * 0.5
    pose[:, 2] = -0.125 * np.sin(w * (t - T0))  # heave: half the -0.25 m side, both ways
    ts = TimeSeries(t, pose, DOFS, "/stewart/platform/pose")
    use = {e.dof: e for e in envelope_use(ts, (T0, T0 + 10))}
    lim = MPI_AXIS_LIMITS
    assert use["heave"].position == pytest.approx(max(0.125 / lim.pos_hi[2],
                                                      0.125 / -lim.pos_lo[2]), rel=1e-3)
    assert use["heave"].velocity == pytest.approx(0.125 * w / lim.vel_max[2], rel=1e-3)
    assert use["heave"].acceleration == pytest.approx(0.125 * w * w / lim.acc_max[2], rel=1e-3)
    assert use["surge"].position == 0.0
    clip = clipping({"emulator": {"limited_ticks": "3"}, "cueing": {"position_clipped": "5"}},
                    {"emulator": {"limited_ticks": "10"},
                     "cueing": {"position_clipped": "9", "position_clipped_heave": "9"}})
    assert clip["in_window"]["emulator.limited_ticks"] == 7
    assert clip["in_window"]["cueing.position_clipped"] == 4
    assert clip["in_window"]["cueing.position_clipped_heave"] == 9


def test_too_short_a_window_is_refused():
    tv = T0 + np.arange(0, 2, 1 / 120)
    veh = imu_series(tv, motion(tv, FREQ, AMP))
    with pytest.raises(AnalysisError, match="too short"):
        cue_fidelity(veh, veh, (T0, T0 + 0.5))
