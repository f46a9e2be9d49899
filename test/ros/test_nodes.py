"""Individual nodes on real DDS: stalls, the IMU at rest, parameter validation, the player."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter

from stewart_emulator.core.model import Model
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.io.bag import read_topic, read_topics
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.imu_node import ImuNode
from stewart_emulator.ros.player_node import PlayerNode
from stewart_emulator.ros.recorder_node import RecorderNode
from test.ros.helpers import ros_context, spin_for, spin_until


def p(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


def test_executor_stall_loses_no_model_time_and_shifts_no_delay(tmp_path):
    """A 50 ms sleep inside the executor: every tick is still published on the grid, and the
    output equals the model run offline on the recorded setpoints."""
    bag = tmp_path / "bag"
    sig = default_multisine("pitch", period_s=10.0, n_periods=1, fade_s=1.0)
    model = Model.reduced(5.0, 0.035)
    topics = ["/stewart/setpoint", "/stewart/platform/pose"]
    with ros_context() as (ctx, ex, add):
        rec = add(RecorderNode(context=ctx, parameter_overrides=p(output=str(bag),
                                                                    topics=topics)))
        emu = add(EmulatorNode(context=ctx, model=model, parameter_overrides=p(rate_hz=500.0)))
        assert spin_until(ex, lambda: "/stewart/platform/pose" in rec.subscribed, 10.0)
        cmd = add(CommandNode(context=ctx, signal=sig, parameter_overrides=p(
            rate_hz=500.0, start_delay_s=0.5, wait_for_subscribers=2, wait_for_engaged=True)))
        stalls = []

        def stall():
            if not stalls and cmd.signal_start_s is not None:
                stalls.append(time.monotonic())
                time.sleep(0.05)

        timer = emu.create_timer(4.0, stall)
        assert spin_until(ex, lambda: cmd.finished, sig.duration_s + 15.0)
        spin_for(ex, 0.2)
        timer.cancel()
        rec.close()
        stats = emu.emulator.stats
    # the stall really happened and several missed ticks were integrated at once (fewer than
    # 25: ticks whose delayed input had already arrived ran as the setpoints came in)
    assert stalls and stats.max_catchup_ticks >= 5
    s = read_topics(bag, topics)
    sp, out = s["/stewart/setpoint"], s["/stewart/platform/pose"]
    assert np.allclose(np.diff(out.t_s), 0.002, atol=2e-6)  # no tick lost
    assert abs(np.diff(sp.t_s).max() - 0.002) < 2e-6
    y_ref, _, _ = model.simulate(sp.t_s - sp.t_s[0], sp.values)
    ref = np.interp(out.t_s, sp.t_s, y_ref[:, 4])
    m = (out.t_s > sp.t_s[0] + 0.2) & (out.t_s <= sp.t_s[-1])  # where the record has input
    # a one-tick shift would leave ~1e-4 here; resampling the input on the tick grid ~5e-7
    assert np.max(np.abs(out.column("pitch")[m] - ref[m])) < 5e-6  # no delay shift


def test_imu_at_rest_reads_gravity_and_noise(tmp_path):
    bag = tmp_path / "bag"
    with ros_context() as (ctx, ex, add):
        rec = add(RecorderNode(context=ctx, parameter_overrides=p(
            output=str(bag), topics=["/stewart/imu/data"])))
        emu = add(EmulatorNode(context=ctx, parameter_overrides=p(rate_hz=200.0)))
        add(ImuNode(context=ctx, parameter_overrides=p(profile="mpi_imu", rate_hz=200.0)))
        assert spin_until(ex, lambda: "/stewart/imu/data" in rec.subscribed, 10.0)
        assert spin_until(ex, lambda: emu.motion.engaged, 10.0)  # the rise from settled
        t_rest = emu.emulator.model_time_s + 0.2  # the host's response to the rise has ended
        spin_for(ex, 2.2)
        rec.close()
    imu = read_topic(bag, "/stewart/imu/data")
    imu = imu.window(t_rest, np.inf)
    assert len(imu) > 200
    fz = imu.column("accel_z_m_s2")
    assert abs(fz.mean() - 9.81) < 0.01
    assert 0.03 < fz.std() < 0.06  # ADIS16355-like noise, 0.046 m/s^2 rms
    assert abs(imu.column("rate_x_rad_s").mean()) < 0.005


def test_emulator_refuses_invalid_parameters_and_applies_valid_ones():
    with ros_context() as (ctx, ex, add):
        emu = add(EmulatorNode(context=ctx))
        res = emu.set_parameters([Parameter("fb_hz", value=-1.0)])
        assert not res[0].successful
        res = emu.set_parameters([Parameter("model", value="/nonexistent/model.yaml")])
        assert not res[0].successful and "cannot read" in res[0].reason
        res = emu.set_parameters([Parameter("tau_s", value=0.05)])
        assert res[0].successful
        assert abs(emu.emulator.model.delay_s()[0] - 0.05) < 1e-12


def test_command_node_refuses_a_signal_the_platform_cannot_perform():
    proc = subprocess.run(
        [sys.executable, "-m", "stewart_emulator.ros.command_node", "--ros-args", "-p",
         "signal:='{type: step, dof: heave, amplitude: 0.4}'"],
        capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "outside the MPI platform range" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_player_replays_a_bag_with_its_timing(tmp_path):
    src, dst = tmp_path / "src", tmp_path / "dst"
    from stewart_emulator.io.bag import BagWriter

    n = 300
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 5_000_000
    vals = np.zeros((n, 6))
    vals[:, 2] = np.linspace(0, 0.1, n)
    with BagWriter(src) as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped", stamps, vals,
                       "platform_neutral")
    with ros_context() as (ctx, ex, add):
        rec = add(RecorderNode(context=ctx, parameter_overrides=p(
            output=str(dst), topics=["/stewart/setpoint"])))
        got = []
        listener = add(rec.__class__.__mro__[1]("listener", context=ctx))
        listener.create_subscription(PoseStamped, "/stewart/setpoint", got.append, 1000)
        player = add(PlayerNode(context=ctx, parameter_overrides=p(
            bag=str(src), rate=2.0, wait_for_subscribers=2)))
        t0 = time.monotonic()
        assert spin_until(ex, lambda: player.finished, 20.0)
        wall = time.monotonic() - t0
        spin_for(ex, 0.3)
        rec.close()
    assert len(got) == n
    assert 0.6 < wall < 2.5  # 1.5 s of data at 2x speed
    back = read_topic(dst, "/stewart/setpoint")
    assert np.allclose(back.values, vals, atol=1e-12)  # values survive the round trip
