"""The real-time core without ROS: exactness at any rate, catch-up after stalls."""

import math

import numpy as np
import pytest

from stewart_emulator.core.emulator import Emulator, InputWait
from stewart_emulator.core.model import Model
from stewart_emulator.core.signals import default_multisine


def run_emulator(rate_hz, sig, model, stall_at_s=None, stall_s=0.0, cmd_rate_hz=500.0):
    """Feed the emulator like the nodes do, with an optional stall of the callback."""
    em = Emulator(model, rate_hz)
    tc = np.arange(0, sig.duration_s + 0.5, 1 / cmd_rate_hz)
    xc = sig.sample(tc)
    em.start(0.0)
    out, j = [], 0
    t_call = 0.0
    while t_call < sig.duration_s:
        t_call += 1 / rate_hz
        if stall_at_s is not None and stall_at_s <= t_call < stall_at_s + 1 / rate_hz:
            t_call += stall_s
        while j < len(tc) and tc[j] <= t_call:
            em.push_setpoint(tc[j], xc[j])
            j += 1
        out += em.advance_to(t_call)
    return em, tc, xc, out


def line_response(t_s, x, f_hz):
    return np.sum(x * np.exp(-2j * np.pi * f_hz * t_s)) / len(t_s)


@pytest.mark.parametrize("rate_hz", [100.0, 500.0, 1000.0])
def test_emulator_matches_eq9_at_any_rate(rate_hz):
    sig = default_multisine("heave", period_s=10.0, n_periods=2, fade_s=1.0)
    model = Model.reduced(5.0, 0.035)
    _, tc, xc, out = run_emulator(rate_hz, sig, model)
    ts = np.array([o.t_s for o in out])
    y = np.array([o.pos[2] for o in out])
    w0 = sig.measurement_window_s[0] + sig.period_s  # skip the first period (settling)
    w1 = w0 + sig.period_s
    so, si = (ts >= w0) & (ts < w1 - 1e-9), (tc >= w0) & (tc < w1 - 1e-9)
    for f in sig.freq_hz:
        h = line_response(ts[so], y[so], f) / line_response(tc[si], xc[si, 2], f)
        h_true = model.frequency_response([f], "heave")[0]
        assert abs(20 * np.log10(abs(h / h_true))) < 0.05, f
        assert abs(np.degrees(np.angle(h / h_true))) < 0.2, f


def test_stall_loses_no_model_time_and_no_delay_shift():
    sig = default_multisine("pitch", period_s=10.0, n_periods=1, fade_s=1.0)
    model = Model.reduced(5.0, 0.035)
    em, tc, xc, out = run_emulator(500.0, sig, model, stall_at_s=5.0, stall_s=0.05)
    ts = np.array([o.t_s for o in out])
    assert np.allclose(np.diff(ts), 0.002, atol=1e-9)  # every tick, no gap
    assert em.stats.max_catchup_ticks >= 25
    ref = Emulator(model, 500.0)
    _, _, _, out_ref = run_emulator(500.0, sig, model)
    y = np.array([o.pos[4] for o in out])
    y_ref = np.array([o.pos[4] for o in out_ref])[: len(y)]
    assert np.max(np.abs(y - y_ref)) < 1e-12
    del ref


def test_underrun_holds_latest_setpoint():
    em = Emulator(Model.from_dict({"name": "g", "blocks": [{"effect": "gain", "k": 1.0}]}), 100,
                  max_input_wait_s=0.1)
    em.start(0.0)
    em.push_setpoint(0.0, np.full(6, 1e-5))  # small: the envelope limiter lets it through
    assert len(em.advance_to(0.05)) == 1  # later ticks wait for their input (a stall) ...
    out = []
    for k in range(6, 26):  # ... missing longer than max_input_wait_s while the emulator runs
        out += em.advance_to(0.01 * k)  # (called every tick): an outage
    # every tick up to the clock, holding the newest value: the output is on time again
    assert [round(o.t_s, 6) for o in out] == [round(0.01 * k, 6) for k in range(1, 26)]
    assert np.allclose(out[14].pos, 1e-5, rtol=1e-3)  # t = 0.15 s: the newest value held
    assert em.stats.underruns > 0
    # past the watchdog's 0.2 s the held value fades towards neutral
    assert np.all(np.abs(out[-1].pos) < 0.9e-5) and em.safety_stats()["watchdog_trips"] == 1


def test_a_stall_waits_for_its_input_and_an_outage_does_not():
    """Input late by less than max_input_wait_s is waited for (the ticks then use the exact
    input); input missing longer, or never sent, does not hold the output back: with no
    setpoint at all every tick is on time (the watchdog holds neutral)."""
    model = Model.from_dict({"name": "g", "blocks": [{"effect": "gain", "k": 1.0}]})
    em = Emulator(model, 100, max_input_wait_s=0.1)
    em.start(0.0)
    for k in range(200):  # 2 s without any input, ticked on time
        out = em.advance_to(0.01 * k)
        assert [round(o.t_s, 6) for o in out] == [round(0.01 * k, 6)]
    assert em.stats.late_ticks == 0 and em.stats.ticks == 200
    em = Emulator(model, 100, max_input_wait_s=0.1)
    em.start(0.0)
    for k in range(10):
        em.push_setpoint(0.01 * k, np.full(6, 1e-6 * k))
        em.advance_to(0.01 * k)
    assert em.advance_to(0.15) == []  # a 60 ms stall of the input: the ticks wait
    for k in range(10, 16):
        em.push_setpoint(0.01 * k, np.full(6, 1e-6 * k))
    out = em.advance_to(0.155)
    assert [round(o.t_s, 6) for o in out] == [round(0.01 * k, 6) for k in range(10, 16)]
    assert np.allclose([o.pos[0] for o in out], [1e-6 * k for k in range(10, 16)], rtol=1e-3)
    assert em.stats.underruns == 0  # the exact input, nothing held


def _fed_until(em: Emulator, t_end_s: float, dt_s: float) -> None:
    """Setpoints (small ramps) and calls every ``dt_s`` up to ``t_end_s``, on time."""
    for k in range(round(t_end_s / dt_s) + 1):
        em.push_setpoint(k * dt_s, np.full(6, 1e-6 * k * dt_s), 1.0, k * dt_s)
        em.advance_to(k * dt_s)


def test_a_frozen_machine_waits_for_the_senders_backlog():
    """The whole machine stops for 0.6 s (the emulator and its sender with it).  The
    emulator's timer runs first when it resumes, before the sender's backlog has arrived:
    the wait for the input starts again then (its own stall is no outage of the sender), so
    the backlog is taken, every tick with its exact input, and the watchdog does not fade."""
    model = Model.from_dict({"name": "g", "blocks": [{"effect": "gain", "k": 1.0}]})
    em = Emulator(model, 500.0)
    _fed_until(em, 1.0, 0.002)
    ticks = em.stats.ticks
    assert em.advance_to(1.6) == []  # resumed: the timer first; the input is 0.6 s old
    for k in range(501, 801):  # the sender's backlog, published as it resumes
        em.push_setpoint(k * 0.002, np.full(6, 1e-6 * k * 0.002))
    out = em.advance_to(1.601)
    assert len(out) == 300 and em.stats.ticks == ticks + 300
    assert np.allclose([o.pos[0] for o in out], [1e-6 * o.t_s for o in out], rtol=1e-6)
    assert em.safety_stats()["watchdog_trips"] == 0 and em.stats.underruns == 0
    assert em.input_wait.stalls == 1 and abs(em.input_wait.max_gap_s - 0.6) < 1e-9


def test_a_frozen_machine_whose_sender_stays_silent_fades():
    """After the same stall, input that does not arrive within max_input_wait_s of the
    emulator running again is an outage: the ticks go on time, the watchdog fades."""
    model = Model.from_dict({"name": "g", "blocks": [{"effect": "gain", "k": 1.0}]})
    em = Emulator(model, 500.0, max_input_wait_s=0.25)
    _fed_until(em, 1.0, 0.002)
    waited = [len(em.advance_to(1.6 + 0.002 * k)) for k in range(125)]  # < 0.25 s: waiting
    assert sum(waited) == 0
    late = em.advance_to(1.6 + 0.252)  # 0.252 s after it resumed: no input, an outage
    assert abs(late[-1].t_s - 1.852) < 1e-9 and len(late) == 426
    assert em.safety_stats()["watchdog_trips"] == 1
    # kept beside the trip: no setpoint for 0.852 s, the emulator itself stopped 0.6 s
    assert em.trip_evidence == [pytest.approx((0.852, 0.6))]
    assert em.safety_stats()["watchdog_trip_silence_ms"] == "852"
    # the outage stays one: a stall of the emulator's own during it does not hold the
    # output back again (each held it 0.25 s and piled late ticks in a pipeline run)
    assert len(em.advance_to(1.852 + 0.02)) == 10 and em.input_wait.stalls == 2
    assert [len(em.advance_to(1.872 + 0.002 * k)) for k in range(1, 6)] == [1] * 5
    # a gap between calls of two periods and a timer's jitter is no stall of its own
    em = Emulator(model, 500.0)
    _fed_until(em, 0.5, 0.0045)
    assert em.input_wait.stalls == 0 and abs(em.input_wait.max_gap_s - 0.0045) < 1e-9


def test_a_stall_late_in_the_wait_adds_only_itself():
    """The wait counts the emulator's running time: a 10 ms stall of its own 0.24 s into a
    silence moves the outage 10 ms later, not a whole max_input_wait_s."""
    model = Model.from_dict({"name": "g", "blocks": [{"effect": "gain", "k": 1.0}]})
    em = Emulator(model, 500.0, max_input_wait_s=0.25)
    _fed_until(em, 1.0, 0.002)
    held = sum(len(em.advance_to(1.0 + 0.002 * k)) for k in range(1, 121))  # to 1.24
    assert held == 0 and len(em.advance_to(1.25)) == 0  # the stall: 1.24 -> 1.25
    ran = [len(em.advance_to(1.25 + 0.002 * k)) for k in range(1, 11)]  # to 1.27
    # more than 0.25 s of running time without input first at 1.262: an outage, and the
    # ticks catch up to the clock at once, then run on time
    assert ran == [0, 0, 0, 0, 0, 131, 1, 1, 1, 1] and em.input_wait.stalls == 1


def test_a_clock_that_goes_back_starts_the_wait_afresh():
    wait = InputWait(0.25, 0.002)
    wait.ready_until(10.0, 10.0)
    wait.ready_until(10.6, 10.0)  # a stall: the wait counts from 10.6
    assert wait.wait_from_s == pytest.approx(10.6)
    assert wait.ready_until(1.0, 0.5) == 1.0  # a restart earlier: 0.5 s late is an outage
    assert wait.wait_from_s == -math.inf


def test_resync_after_long_suspension():
    em = Emulator(Model.reduced(5.0, 0.0), 100, max_catchup_s=1.0, max_input_wait_s=0.1)
    em.start(0.0)
    em.advance_to(0.5)
    out = em.advance_to(100.0)
    assert em.stats.resyncs == 1
    out += em.advance_to(100.2)  # no input: every tick on time
    assert len(out) == 21 and abs(out[0].t_s - 100.0) < 1e-9  # the grid restarted at 100 s
    late = em.advance_to(160.0047)  # another suspension, woken off the grid
    assert em.stats.resyncs == 2 and abs(late[0].t_s - 160.0) < 1e-9  # its phase kept
    assert [round(o.t_s, 6) for o in em.advance_to(160.03)] == [160.01, 160.02, 160.03]


@pytest.mark.parametrize("rate_hz", [100.0, 250.0, 500.0])
def test_realtime_fractional_delay_within_the_band(rate_hz):
    """The node path realises a delay that is no whole number of ticks as the batch model
    does (causal cubic Lagrange): at 7.1 Hz within 0.05 dB and 0.1 deg of e^(-s tau), with
    setpoints at the tick rate (linear interpolation lost 0.22 dB at 100 Hz)."""
    from stewart_emulator.core.signals import Multisine

    tau = 0.0373  # 3.73 ticks at 100 Hz
    sig = Multisine("heave", (7.1,), (0.2,), period_s=10.0, n_periods=2, fade_s=1.0)
    model = Model.from_dict({"name": "d", "blocks": [{"effect": "delay", "tau_s": tau}]})
    _, tc, xc, out = run_emulator(rate_hz, sig, model, cmd_rate_hz=rate_hz)
    ts = np.array([o.t_s for o in out])
    y = np.array([o.pos[2] for o in out])
    w0 = sig.measurement_window_s[0] + sig.period_s
    so, si = (ts >= w0) & (ts < w0 + sig.period_s - 1e-9), (tc >= w0) & (tc < w0 + sig.period_s
                                                                          - 1e-9)
    h = line_response(ts[so], y[so], 7.1) / line_response(tc[si], xc[si, 2], 7.1)
    h_true = np.exp(-2j * np.pi * 7.1 * tau)
    assert abs(20 * np.log10(abs(h / h_true))) < 0.05
    assert abs(np.degrees(np.angle(h / h_true))) < 0.1
