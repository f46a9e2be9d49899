"""The pipeline on real DDS: setpoints in, platform motion and IMU out, bags written and read.

The acceptance check of the emulator: its describing function measured from a recorded bag
equals Eq. 9 within 0.1 dB and 1 deg at every excited line up to 7.1 Hz, at 100, 500 and
1000 Hz node rates.
"""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter

from stewart_emulator.core.model import Model
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.io.bag import read_topic, read_topics
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.recorder_node import RecorderNode
from test.ros.helpers import ros_context, spin_for, spin_until

RATES_HZ = (100.0, 500.0, 1000.0)


def lsq_lines(t_s, x, freqs_hz):
    """Complex amplitude at each frequency by least squares on the samples' own stamps."""
    t = t_s - t_s[0]
    cols = [np.ones_like(t)]
    for f in freqs_hz:
        cols += [np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)]
    coef, *_ = np.linalg.lstsq(np.stack(cols, 1), x, rcond=None)
    c = coef[1::2] - 1j * coef[2::2]
    return c * np.exp(-2j * np.pi * np.asarray(freqs_hz) * t_s[0])


def p(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


def run_emulator_pipeline(bag, rate_hz, sig, model):
    """command_node (500 Hz) -> emulator_node (rate_hz) -> recorder_node, one executor."""
    topics = ["/stewart/setpoint", "/stewart/platform/pose"]
    with ros_context() as (ctx, ex, add):
        rec = add(RecorderNode(context=ctx, parameter_overrides=p(output=str(bag),
                                                                    topics=topics)))
        add(EmulatorNode(context=ctx, model=model, parameter_overrides=p(rate_hz=rate_hz)))
        assert spin_until(ex, lambda: "/stewart/platform/pose" in rec.subscribed, 10.0)
        cmd = add(CommandNode(context=ctx, signal=sig, parameter_overrides=p(
            rate_hz=500.0, start_delay_s=0.5, wait_for_subscribers=2, wait_for_engaged=True)))
        assert spin_until(ex, lambda: cmd.finished, sig.duration_s + 15.0)
        spin_for(ex, 0.3)
        rec.close()
        return dict(rec.received), cmd.signal_start_s


@pytest.fixture(scope="module", ids=lambda r: f"{r:g}Hz", params=[
    # the default rate in the quick run; the others in the full one (scripts/test.sh --all)
    r if r == 500.0 else pytest.param(r, marks=pytest.mark.slow) for r in RATES_HZ])
def rate_bag(request, tmp_path_factory):
    rate_hz = request.param
    bag = tmp_path_factory.mktemp(f"pipe{int(rate_hz)}") / "bag"
    sig = default_multisine("heave", period_s=10.0, n_periods=2, fade_s=1.0)
    model = Model.reduced(5.0, 0.035)
    counts, t_start = run_emulator_pipeline(bag, rate_hz, sig, model)
    return bag, rate_hz, sig, model, counts, t_start


def test_recorded_counts_equal_messages_on_disk(rate_bag):
    bag, _, _, _, counts, _ = rate_bag
    for topic, n in counts.items():
        assert len(read_topic(bag, topic)) == n


def test_describing_function_from_bag_equals_eq9(rate_bag):
    bag, rate_hz, sig, model, _, t_start = rate_bag
    series = read_topics(bag, ["/stewart/setpoint", "/stewart/platform/pose"])
    sp, out = series["/stewart/setpoint"], series["/stewart/platform/pose"]
    assert np.allclose(np.diff(out.t_s), 1 / rate_hz, atol=2e-6)  # the tick grid, no gaps
    w0 = t_start + sig.measurement_window_s[0] + sig.period_s  # second period (settled)
    w1 = w0 + sig.period_s
    si = (sp.t_s >= w0) & (sp.t_s < w1 - 1e-6)
    so = (out.t_s >= w0) & (out.t_s < w1 - 1e-6)
    u = lsq_lines(sp.t_s[si], sp.column("heave")[si], sig.freq_hz)
    y = lsq_lines(out.t_s[so], out.column("heave")[so], sig.freq_hz)
    h = y / u
    h_true = model.frequency_response(np.array(sig.freq_hz), "heave")
    err_db = 20 * np.log10(np.abs(h / h_true))
    err_deg = np.degrees(np.angle(h / h_true))
    assert np.max(np.abs(err_db)) < 0.1, err_db
    assert np.max(np.abs(err_deg)) < 1.0, err_deg
    # and the undriven axes stay still
    assert np.max(np.abs(out.column("surge"))) < 1e-12
