"""Safety layer without ROS: envelope, limiter, setpoint guard, watchdog, model-change ramp."""

import dataclasses
import math

import numpy as np
import pytest

from stewart_emulator.core.emulator import Emulator
from stewart_emulator.core.kinematics import Kinematics, pose_rates_to_rate
from stewart_emulator.core.model import Model
from stewart_emulator.core.safety import (
    MPI_AXIS_LIMITS, SRS_HOST_LIMITS, AxisLimits, Envelope, EnvelopeConfig, GuardConfig,
    Limiter, SafetyConfig, SetpointGuard)
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.errors import ConfigError

RATE_HZ = 500.0


def feed(em, pose_at, t_end_s, t_start_s=0.0, cmd_hz=500.0):
    """Drive ``em`` like the node does: setpoints at ``cmd_hz`` (None = nothing sent)."""
    out, t = [], t_start_s
    while t < t_end_s - 1e-12:
        t += 1.0 / cmd_hz
        x = pose_at(t)
        if x is not None:
            em.push_setpoint(t, x, now_s=t)
        out += em.advance_to(t)
    return out


def arrays(out):
    return tuple(np.array([getattr(o, k) for o in out]) for k in ("t_s", "pos", "vel", "acc"))


def assert_inside_and_smooth(env, out, dt_s=1.0 / RATE_HZ):
    _, p, v, a = arrays(out)
    bad = [env.breach(*s) for s in zip(p, v, a)]
    assert [b for b in bad if b] == []
    # no jumps: position moves at most vel_max per tick, velocity at most acc_max per tick
    assert np.all(np.abs(np.diff(p, axis=0)) <= env.vel * dt_s * 1.001 + 1e-12)
    assert np.all(np.abs(np.diff(v, axis=0)) <= env.acc * dt_s * 1.001 + 1e-12)


def test_envelope_is_table1_inside_host():
    env = Envelope()
    assert np.allclose(env.hi[:3], [0.465, 0.430, 0.250])  # Table 1 halves
    assert env.hi[3] == pytest.approx(math.radians(25.9))  # SRS roll binds (MPI: 28 deg)
    assert env.leg_check


def test_leg_state_matches_kinematics():
    env, kin = Envelope(), Kinematics()
    rng = np.random.default_rng(3)
    for _ in range(5):
        p, v, a = rng.normal(0, 0.08, 6), rng.normal(0, 0.2, 6), rng.normal(0, 1.0, 6)
        ls = env.legs.state(p, v, a)
        rate, rate_dot = pose_rates_to_rate(p, v, a)
        assert np.allclose(ls.length_m, kin.leg_lengths(p), atol=1e-12)
        assert np.allclose(ls.vel_m_s, kin.leg_rates(p, rate), atol=1e-12)
        assert np.allclose(ls.acc_m_s2, kin.leg_accelerations(p, rate, rate_dot), atol=1e-9)
        assert np.allclose(ls.jac @ v, ls.vel_m_s, atol=1e-12)


def test_feasible_trajectory_passes_bit_for_bit():
    sig = default_multisine("pitch", period_s=10.0, n_periods=1, fade_s=1.0)
    t = np.arange(0.0, sig.duration_s, 1 / RATE_HZ)
    x = sig.sample(t)
    v, a = sig.sample_rates(t)
    lim = Limiter(Envelope(), 1 / RATE_HZ)
    for i in range(t.shape[0]):
        p_o, v_o, a_o = lim.step(x[i], v[i], a[i])
        assert np.array_equal(p_o, x[i]) and np.array_equal(v_o, v[i])
    assert lim.stats.limited_ticks == 0


@pytest.mark.parametrize("kind", ["steps", "big_sines", "noise"])
def test_absurd_inputs_stay_inside_envelope_without_jumps(kind):
    rng = np.random.default_rng({"steps": 1, "big_sines": 2, "noise": 3}[kind])
    env = Envelope()
    steps = rng.uniform(2 * env.lo, 2 * env.hi, size=(20, 6))
    freqs = np.array([0.3, 0.5, 1.0, 2.0, 3.0, 7.0])
    pose_at = {
        "steps": lambda t: steps[int(t / 0.4) % 20],
        "big_sines": lambda t: 0.5 * np.sin(2 * np.pi * freqs * t),
        "noise": lambda t: rng.normal(0.0, 0.3, 6),
    }[kind]
    em = Emulator(Model.reduced(5.0, 0.035), RATE_HZ)
    em.start(0.0)
    out = feed(em, pose_at, 6.0)
    assert_inside_and_smooth(em.envelope, out)
    st = em.safety_stats()
    assert st["limited_ticks"] > 100 and st["envelope_breaches"] == 0


def test_guard_counts_every_reason():
    g = SetpointGuard(GuardConfig(max_rate_hz=100.0))
    z = np.zeros(6)
    assert g.check(1.0, z, 1.0, now_s=1.0).accepted
    assert not g.check(1.1, np.full(6, np.nan), 1.0, now_s=1.1).accepted
    assert not g.check(1.1, z, 1.2, now_s=1.1).accepted
    assert not g.check(0.9, z, 1.0, now_s=1.1).accepted
    assert not g.check(5.0, z, 1.0, now_s=1.1).accepted
    assert not g.check(1.105, z, 1.0, now_s=7.0).accepted
    assert g.check(1.1, z, 1.0, now_s=1.1).accepted
    assert not g.check(1.10001, z, 1.0, now_s=1.101).accepted  # 10 us after: too dense
    assert not g.check(1.11, np.r_[0, 0, 5.0, 0, 0, 0], 1.0, now_s=1.11).accepted
    assert g.rejected == {"not_finite": 1, "bad_quaternion": 1, "stamp_not_newer": 1,
                          "future_stamp": 1, "stale_stamp": 1, "burst": 1, "absurd_pose": 1}
    res = g.check(1.12, np.r_[0, 0, 0.3, 0, 0, 0], 1.0, now_s=1.12)  # outside, not absurd
    assert res.accepted and res.points[-1][1][2] == pytest.approx(0.125)  # clipped + limited
    assert g.limited["clipped_pose"] == 1 and g.limited["jump_limited"] == 1
    res = g.check(2.0, np.zeros(6), 1.0, now_s=2.0)  # a gap: hold, then the new pose
    assert len(res.points) == 2 and res.points[0][1][2] == pytest.approx(0.125)
    assert g.limited["gap"] == 2  # 1.0 -> 1.1 and 1.12 -> 2.0


def test_guard_rejects_a_burst_of_arrivals():
    g = SetpointGuard(GuardConfig(max_rate_hz=1000.0))
    ok = [g.check(1.0 + 1e-3 * k, np.zeros(6), 1.0, now_s=1.0).accepted for k in range(300)]
    assert sum(ok) == 100 and g.rejected["burst"] == 200  # 1000 Hz x 0.1 s window


def test_watchdog_fades_to_neutral_and_rejoins_without_jump():
    em = Emulator(Model.reduced(5.0, 0.035), RATE_HZ)
    em.start(0.0)
    sine = lambda t: np.r_[0.1, 0, 0.08, 0, 0.1, 0] * math.sin(2 * math.pi * 0.2 * t + 1.0)  # noqa
    out = feed(em, sine, 3.0)
    assert em.safety_stats()["limited_ticks"] < 600  # only the start-up from rest
    out_stop = feed(em, lambda t: None, 8.0, t_start_s=3.0)
    assert em.watchdog.active and em.watchdog.trips == 1
    t, p, _, _ = arrays(out_stop)
    assert np.abs(p[-1]).max() < 1e-4 and np.all(np.abs(p[t > 7.0]) < 1e-3)  # neutral in 4 s
    out_back = feed(em, sine, 14.0, t_start_s=8.0)
    assert not em.watchdog.active and not em.limiter.tracking  # rejoined, passing again
    assert_inside_and_smooth(em.envelope, out + out_stop + out_back)
    assert em.safety_stats()["limited_fade"] > 0


@pytest.mark.parametrize("ramp_s", [0.5, 0.0])
def test_model_change_is_ramped(ramp_s):
    safety = SafetyConfig(model_ramp_s=ramp_s)
    em = Emulator(Model.reduced(5.0, 0.0), RATE_HZ, safety=safety)
    em.start(0.0)
    sine = lambda t: np.r_[0, 0, 0.05, 0, 0, 0] * math.sin(2 * math.pi * 0.5 * t)  # noqa
    out = feed(em, sine, 2.0)
    gained = Model.from_dict({"name": "g", "blocks": [
        {"effect": "platform_filter", "fb_hz": 5.0}, {"effect": "gain", "k": 1.6}]})
    em.set_model(gained)
    out += feed(em, sine, 4.0, t_start_s=2.0)
    jumps = em.safety_stats().get("limited_jump", 0)
    if ramp_s > 0:
        assert jumps == 0  # the cross-fade alone kept the output continuous
    else:
        assert jumps > 0  # without it the limiter had to catch a jump
    assert_inside_and_smooth(em.envelope, out)


def test_tighter_host_limits_are_approached_smoothly():
    em = Emulator(Model.reduced(5.0, 0.0), RATE_HZ)
    em.start(0.0)
    hold = lambda t: np.r_[0, 0, 0.15, 0, 0, 0]  # noqa: E731
    out = feed(em, hold, 3.0)
    host = dataclasses.replace(SRS_HOST_LIMITS, pos_hi=(1.0, 1.0, 0.05, 0.4, 0.4, 0.7))
    em.set_safety(SafetyConfig(envelope=EnvelopeConfig(host=host)))
    out += feed(em, hold, 6.0, t_start_s=3.0)
    assert out[-1].pos[2] <= 0.05 and out[-1].pos[2] > 0.04
    _, p, v, _ = arrays(out)
    assert np.all(np.abs(np.diff(v, axis=0)) <= em.envelope.acc / RATE_HZ * 1.001)


def test_invalid_limits_are_refused():
    with pytest.raises(ConfigError):
        AxisLimits((0.1,) * 6, (0.2,) * 6, (1,) * 6, (1,) * 6)  # neutral outside
    with pytest.raises(ConfigError):
        dataclasses.replace(MPI_AXIS_LIMITS, vel_max=(0.3,) * 5)
    with pytest.raises(ConfigError):
        SafetyConfig(model_ramp_s=-1.0)


def test_guard_accepts_the_backlog_of_a_stalled_executor():
    """A 2 s stall delivers 1000 queued setpoints at once, stamped on their 2 ms grid: all
    are accepted (a flood of fresh stamps is still a burst, see the test above)."""
    g = SetpointGuard(GuardConfig(max_rate_hz=1000.0))
    ok = [g.check(1.0 + 2e-3 * k, np.zeros(6), 1.0, now_s=3.0 + 1e-5 * k).accepted
          for k in range(1000)]
    assert all(ok) and g.rejected["burst"] == 0
