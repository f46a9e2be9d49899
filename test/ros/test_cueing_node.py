"""cueing_node on real DDS: vehicle Imu in, setpoints out, equal to the washout stepped
offline on the same samples; a recorded vehicle run replayed by player_node drives it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu

from stewart_emulator.core.cueing import CueingLoop, load_washout
from stewart_emulator.core.frames import GRAVITY_M_S2 as G
from stewart_emulator.io.bag import BagWriter
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.cueing_node import PARAMS, CueingNode, main
from stewart_emulator.ros.node_base import STREAM_QOS
from stewart_emulator.ros.player_node import PlayerNode
from test.ros.helpers import ros_context, spin_for, spin_until
from test.ros.test_params import file_values


def p(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


class Sink(Node):
    """Collects the setpoints."""

    def __init__(self, ctx):
        super().__init__("sink", context=ctx)
        self.got: list[tuple[float, np.ndarray]] = []
        self.create_subscription(PoseStamped, "stewart/setpoint", self._on, STREAM_QOS)

    def _on(self, m):
        t, pose, _ = cv.msg_to_pose(m)
        self.got.append((t, pose))


def test_params_file_holds_every_default():
    assert file_values("cueing_node") == {q.name: q.default for q in PARAMS}


def test_help_needs_no_ros(capsys):
    assert main(["cueing_node", "--help"]) == 0
    out = capsys.readouterr().out
    assert "preset" in out and "config/params/cueing_node.yaml" in out


def offline(samples, grid_t, rate_hz, start_s, preset="mpi_table1"):
    """The same washout stepped on the same samples and grid, without ROS.

    The inputs are the node's own numbers: each sample's time as the message carried it
    (whole nanoseconds, back to float seconds) and the grid's origin the node chose. Near
    1.8e9 s a float second has a resolution of 2.4e-7 s, so times rounded another way move
    a step's interpolation weights, and the pose by its velocity times that much.
    """
    loop = CueingLoop(load_washout(preset), rate_hz)
    loop.start(start_s)
    for t_s, f, w, rp in samples:
        loop.push(cv.time_to_s(cv.s_to_time(t_s)), f, w, rp)
    # half a tick of slack: the grid's float times and the stamps' whole nanoseconds differ
    n = loop.advance_to(grid_t[-1] + 0.5 / rate_hz)
    keep = loop.out_t_s[:n] > grid_t[0] - 0.5 / rate_hz  # the grid times the sink kept
    assert np.allclose(loop.out_t_s[:n][keep], grid_t, atol=1e-6)
    return loop.out_pose[:n][keep].copy()


def step_samples(t0, rate_hz, n, force):
    """A vehicle at rest, then a step in surge specific force (level: no attitude change)."""
    out = []
    for k in range(n):
        t = t0 + k / rate_hz
        out.append((t, (force if k >= n // 5 else 0.0, 0.0, G), (0.0, 0.0, 0.0), (0.0, 0.0)))
    return out


def imu_msg(t, f, w, rp):
    return cv.imu_to_msg(t, np.asarray(f), np.asarray(w), np.asarray(
        [0.0, 0.0, 0.0, 1.0]) if rp is not None else None, "vehicle_prp", 0.0, 0.0)


def test_live_vehicle_step_gives_the_offline_washout_and_counts_limits():
    rate = 100.0
    with ros_context() as (ctx, ex, add):
        sink = add(Sink(ctx))
        cue = add(CueingNode(context=ctx, parameter_overrides=p(
            rate_hz=rate, input_frame="vehicle_prp")))
        src = add(Node("vehicle", context=ctx))
        pub = src.create_publisher(Imu, "vehicle/imu", STREAM_QOS)
        assert spin_until(ex, lambda: pub.get_subscription_count() >= 1
                          and cue._pub.get_subscription_count() >= 1, 10.0)
        t0 = cue.get_clock().now().nanoseconds * 1e-9
        samples = step_samples(t0, 200.0, 600, 4.0)  # 3 s at 200 Hz, a 0.4 g step at 0.6 s
        i = 0
        end = t0 + 3.3
        while cue.get_clock().now().nanoseconds * 1e-9 < end:
            now = cue.get_clock().now().nanoseconds * 1e-9
            while i < len(samples) and samples[i][0] <= now:
                pub.publish(imu_msg(*samples[i]))
                i += 1
            ex.spin_once(timeout_sec=0.002)
        spin_for(ex, 0.1)
        stats = cue._diag_values()
        start_s = cue.loop.started_s
    got = [(t, x) for t, x in sink.got if samples[0][0] + 0.05 <= t <= samples[-1][0]]
    t_got = np.array([t for t, _ in got])
    assert np.allclose(np.diff(t_got), 1 / rate, atol=1e-6)  # a fixed grid, nothing lost
    ref = offline(samples, t_got, rate, start_s)
    # the node's grid started before the first sample: it held the vehicle at rest there, as
    # the offline loop does before its first sample -> the same numbers, to the last digit
    # but for the order of the same float operations
    assert np.max(np.abs(np.array([x for _, x in got]) - ref)) < 1e-9
    theta = ref[:, 4]
    assert np.max(np.abs(np.diff(theta))) * rate <= math.radians(3.0) * (1 + 1e-9)
    assert stats["tilt_rate_limited"] > 0 and stats["frame_mismatch"] == 0
    assert stats["received"] == len(samples)


def test_player_replays_a_recorded_vehicle_run(tmp_path):
    """A bag of Imu with stamps of long ago: the node moves them onto its clock and cues."""
    rate = 100.0
    bag = tmp_path / "vehicle"
    n = 200
    stamps = 1_600_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 10_000_000
    vals = np.zeros((n, 10))  # accel xyz, gyro xyz, quaternion xyzw
    vals[:, 0] = np.where(np.arange(n) >= 50, 1.0, 0.0)
    vals[:, 2] = G
    vals[:, 9] = 1.0
    with BagWriter(bag) as w:
        w.write_series("/vehicle/imu", "sensor_msgs/msg/Imu", stamps, vals, "vehicle_prp")
    with ros_context() as (ctx, ex, add):
        sink = add(Sink(ctx))
        cue = add(CueingNode(context=ctx, parameter_overrides=p(rate_hz=rate)))
        assert spin_until(ex, lambda: cue._pub.get_subscription_count() >= 1, 10.0)
        player = add(PlayerNode(context=ctx, parameter_overrides=p(
            bag=str(bag), wait_for_subscribers=1)))
        assert spin_until(ex, lambda: player.finished, 10.0)
        spin_for(ex, 0.2)
        offset = cue.offset_s
        received = cue.loop.stats.received
    assert received == n and abs(offset) > 1e8  # stamps of 2020 moved onto today's clock
    t_first = stamps[0] * 1e-9 + offset
    moved = [x for t, x in sink.got if t_first <= t <= t_first + (n - 1) / 100]
    surge = np.array([x[0] for x in moved])
    assert surge.max() > 0.0 and np.all(surge[:40] == 0.0)  # at rest, then the onset
