"""Fault injection into real nodes on an in-process executor: what comes out stays safe."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from stewart_emulator.core.safety import Envelope
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.io.bag import read_topic, topic_counts
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.node_base import STREAM_QOS
from stewart_emulator.ros.recorder_node import RecorderNode
from test.ros.helpers import ros_context, spin_for, spin_until

RATE_HZ = 250.0
REPO = Path(__file__).resolve().parents[2]


class Injector(Node):
    """Publishes setpoints (good or bad) and collects what the emulator sends out."""

    def __init__(self, **kwargs) -> None:
        super().__init__("fault_injector", **kwargs)
        self.pub = self.create_publisher(PoseStamped, "/stewart/setpoint", STREAM_QOS)
        self.poses: list[tuple[float, np.ndarray, float]] = []
        self.levels: list[tuple[float, int, str]] = []
        self.create_subscription(PoseStamped, "/stewart/platform/pose", self._on_pose,
                                 STREAM_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def send(self, t_s: float, pose, quat=None) -> None:
        msg = cv.pose_to_msg(t_s, np.asarray(pose, float), "platform_neutral")
        if quat is not None:
            o = msg.pose.orientation
            o.x, o.y, o.z, o.w = quat
        self.pub.publish(msg)

    def _on_pose(self, msg: PoseStamped) -> None:
        t_s, pose, qn = cv.msg_to_pose(msg)
        self.poses.append((t_s, pose, qn))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith("emulator_node"):
                self.levels.append((self.now_s(), st.level[0], st.message))


def sine_pose(t_s: float) -> np.ndarray:
    return np.r_[0.05, 0.0, 0.04, 0.0, 0.05, 0.0] * math.sin(2 * math.pi * 0.25 * t_s)


def play(ex, inj, seconds: float, pose_at, rate_hz: float = 200.0) -> None:
    """Publish ``pose_at(t)`` (a list of ``(stamp, pose, quat)`` or None) for ``seconds``."""
    t_end, k, t0 = time.monotonic() + seconds, 0, time.monotonic()
    while time.monotonic() < t_end:
        while k <= (time.monotonic() - t0) * rate_hz:
            for item in pose_at(inj.now_s()) or ():
                inj.send(*item)
            k += 1
        ex.spin_once(timeout_sec=0.002)


def check_outputs(poses, env: Envelope, since_s: float = -math.inf) -> np.ndarray:
    """All poses after ``since_s``: finite, unit quaternion, inside Table 1 and the stroke;
    returns them as an array."""
    sel = [(t, p, q) for t, p, q in poses if t >= since_s]
    p = np.array([x[1] for x in sel])
    assert np.all(np.isfinite(p)) and all(abs(x[2] - 1.0) < 1e-6 for x in sel)
    assert np.all(p >= env.lo - 1e-9) and np.all(p <= env.hi + 1e-9)
    ext = np.abs(env.legs.lengths(p) - env.legs.l0)
    assert np.all(ext <= 0.5 * env.cfg.legs.stroke_m + 1e-9)
    return p


@pytest.fixture
def live():
    with ros_context() as (ctx, ex, add):
        emu = add(EmulatorNode(context=ctx, parameter_overrides=[
            Parameter("rate_hz", value=RATE_HZ), Parameter("fb_hz", value=2.0)]))
        inj = add(Injector(context=ctx))
        assert spin_until(ex, lambda: inj.pub.get_subscription_count() >= 1
                          and emu._pub_pose.get_subscription_count() >= 1
                          and emu.motion.engaged, 10.0)  # risen to neutral (autostart)
        yield ex, emu, inj


def test_nan_absurd_then_silence_stays_safe_and_returns_to_neutral(live):
    ex, emu, inj = live
    env = emu.emulator.envelope
    play(ex, inj, 1.5, lambda t: [(t, sine_pose(t))])
    nan = np.full(6, np.nan)
    play(ex, inj, 0.5, lambda t: [(t, nan), (t + 0.001, np.r_[0, 0, np.inf, 0, 0, 0])])
    play(ex, inj, 0.5, lambda t: [(t, np.r_[3.0, -2.0, 9.0, 2.0, -2.0, 4.0])])
    play(ex, inj, 0.5, lambda t: [(t, np.r_[0.4, 0.4, 0.24, 0.4, 0.4, 0.7]),
                                  (t + 1e-3, np.zeros(6), (0.0, 0.0, 0.0, 2.0))])
    t_stop = inj.now_s()
    spin_for(ex, 4.5)
    p = check_outputs(inj.poses, env)
    late = np.array([x[1] for x in inj.poses if x[0] > t_stop + 4.0])
    assert late.shape[0] > 10 and np.abs(late).max() < 2e-3  # neutral within 4 s of the stop
    rej = emu.rejected
    assert rej["not_finite"] >= 50 and rej["absurd_pose"] >= 50 and rej["bad_quaternion"] >= 50
    st = emu.emulator.safety_stats()
    assert st["envelope_breaches"] == 0 and st["watchdog_trips"] >= 1 and st["limited_ticks"] > 0
    assert np.abs(p).max() > 0.03  # the outputs did move (the check above saw real motion)
    levels = {lvl for _, lvl, _ in inj.levels}
    assert 1 in levels and 2 in levels  # WARN while rejecting/limiting, ERROR on the fade
    assert emu.context.ok()  # still up


def test_rejoin_after_watchdog_without_jump(live):
    ex, emu, inj = live
    play(ex, inj, 1.0, lambda t: [(t, sine_pose(t))])
    spin_for(ex, 1.5)  # silence: the watchdog fades
    assert emu.emulator.watchdog.active
    t_back = inj.now_s()
    play(ex, inj, 3.0, lambda t: [(t, sine_pose(t) + np.r_[0, 0, 0.05, 0, 0, 0])])
    assert not emu.emulator.watchdog.active
    env = emu.emulator.envelope
    p = check_outputs(inj.poses, env, since_s=t_back - 0.5)
    step = np.abs(np.diff(p, axis=0)).max(axis=0)  # per tick
    assert np.all(step <= env.vel / RATE_HZ * 1.001 + 1e-12)  # no jump on the rejoin
    assert np.abs(p[-1, 2] - 0.05) < 0.05


def test_stamps_backwards_future_and_bursts_are_rejected(live):
    ex, emu, inj = live
    play(ex, inj, 0.5, lambda t: [(t, sine_pose(t))])
    play(ex, inj, 0.3, lambda t: [(t - 5.0, np.zeros(6)), (t + 30.0, np.zeros(6))])
    t0 = inj.now_s()
    for k in range(3000):  # a burst: 3000 setpoints at once
        inj.send(t0 + 1e-6 * (k + 1), np.zeros(6))
    play(ex, inj, 1.0, lambda t: [(t, sine_pose(t))])
    rej = emu.rejected
    assert rej["stamp_not_newer"] + rej["stale_stamp"] >= 30 and rej["future_stamp"] >= 30
    assert rej["burst"] >= 500  # (a KEEP_LAST 1000 writer delivers the last 1000 of them)
    check_outputs(inj.poses, emu.emulator.envelope)
    assert emu.emulator.safety_stats()["envelope_breaches"] == 0


def test_invalid_safety_parameters_are_refused(live):
    _, emu, _ = live
    res = emu.set_parameters([Parameter("host_pos_max", value=[0.1] * 5)])[0]
    assert not res.successful and "six values" in res.reason
    res = emu.set_parameters([Parameter("host_pos_min", value=[0.1] * 6)])[0]
    assert not res.successful and "neutral" in res.reason
    res = emu.set_parameters([Parameter("watchdog_timeout_s", value=-1.0)])[0]
    assert not res.successful
    res = emu.set_parameters([Parameter("host_pos_max", value=[1.0, 1.0, 0.1, 0.4, 0.4, 0.7])])
    assert res[0].successful and emu.emulator.envelope.hi[2] == pytest.approx(0.1)


def test_recorder_drops_nothing_at_1khz(tmp_path):
    bag = tmp_path / "bag"
    sig = default_multisine("heave", period_s=2.0, n_periods=2, fade_s=0.5, lines=[1, 3, 7])
    with ros_context() as (ctx, ex, add):
        rec = add(RecorderNode(context=ctx, parameter_overrides=[
            Parameter("output", value=str(bag)), Parameter("topics", value=["/stewart/setpoint"])]))
        cmd = add(CommandNode(context=ctx, signal=sig, parameter_overrides=[
            Parameter("rate_hz", value=1000.0), Parameter("start_delay_s", value=0.2),
            Parameter("wait_for_subscribers", value=1)]))
        assert spin_until(ex, lambda: cmd.published >= 5000, 30.0)
        ex.remove_node(cmd)  # stop publishing, then let the recorder drain
        sent = cmd.published
        assert spin_until(ex, lambda: rec.received.get("/stewart/setpoint", 0) >= sent, 10.0)
        rec.close()
    assert topic_counts(bag)["/stewart/setpoint"] == sent
    ts = read_topic(bag, "/stewart/setpoint")
    assert np.allclose(np.diff(ts.t_s), 1e-3, atol=1e-6)  # every stamp, none twice


def test_sigkilled_recorder_leaves_a_readable_bag(tmp_path):
    bag = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "stewart_emulator.ros.recorder_node",
                             "--ros-args", "-p", f"output:={bag}"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        with ros_context() as (ctx, ex, add):
            inj = add(Injector(context=ctx))
            assert spin_until(ex, lambda: inj.pub.get_subscription_count() >= 1, 20.0)
            spin_for(ex, 0.5)
            play(ex, inj, 3.0, lambda t: [(t, sine_pose(t))], rate_hz=500.0)
            t_kill = inj.now_s()
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    ts = read_topic(bag, "/stewart/setpoint")
    assert ts.t_s.shape[0] > 500
    assert ts.t_s[-1] > t_kill - 1.0  # everything up to the last second is there
    assert np.allclose(ts.values[:, 2], [sine_pose(t)[2] for t in ts.t_s], atol=1e-6)


@pytest.mark.slow
def test_soak_short():
    from stewart_emulator.bench.soak import run_soak

    res = run_soak(20.0, rate_hz=500.0)
    assert res["soak_unsafe_samples"] == 0
    assert res["soak_outputs_checked"] > 100 and res["soak_ticks"] > 1000  # (machine shared)
