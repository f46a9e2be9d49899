"""A vehicle simulator's stand-in: publishes the vehicle motion of a
:class:`~stewart_emulator.core.signals.VehicleMotion` as ``sensor_msgs/Imu`` at the pilot
reference point (``vehicle/imu``, frame ``vehicle_prp``): specific force with gravity, body
rate and the vehicle's attitude, on a fixed grid of stamps ``t0 + k / rate_hz``, after a
neutral hold of ``start_delay_s``; every missed sample after a late callback is published with
its own stamp.  ``finished`` turns true after the signal.  Used by ``stewart-emulator omct``
(it has no executable of its own: a user's simulator takes its place).
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Imu

from stewart_emulator.core.frames import GRAVITY_M_S2, euler_to_quat
from stewart_emulator.core.signals import VehicleMotion
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.motion_state import EngagedGate
from stewart_emulator.ros.node_base import STREAM_QOS, Param, declare_all

VEHICLE_TOPIC = "vehicle/imu"

PARAMS = (
    Param("rate_hz", 500.0, "publish rate (Hz)", read_only=True, lo=1.0, hi=10000.0),
    Param("start_delay_s", 1.0, "rest before the motion starts (s)", read_only=True,
          lo=0.0, hi=60.0),
    Param("wait_for_subscribers", 0, "start once this many subscribers are matched",
          read_only=True, lo=0, hi=100),
    Param("frame_id", "vehicle_prp", "frame of the pilot reference point", read_only=True),
    Param("wait_for_engaged", False, "start only once the motion base reports engaged "
          "(stewart/motion_base/state)", read_only=True),
)


class VehicleNode(Node):
    EXECUTABLE = "vehicle_node"
    PARAMS = PARAMS

    def __init__(self, motion: VehicleMotion, name: str = "vehicle_node", **kwargs) -> None:
        super().__init__(name, **kwargs)
        v = declare_all(self, PARAMS)
        self.motion = motion
        self.rate_hz, self.start_delay_s = v["rate_hz"], v["start_delay_s"]
        self.wait_for, self.frame_id = v["wait_for_subscribers"], v["frame_id"]
        self.finished = False
        self.published = 0
        self._pub = self.create_publisher(Imu, VEHICLE_TOPIC, STREAM_QOS)
        # the whole motion on the publishing grid, computed once (the timer only indexes it)
        n = int(np.ceil(motion.duration_s * self.rate_hz)) + 1
        f, w, rpy = motion.imu(np.arange(n) / self.rate_hz)
        self._table = (f, w, euler_to_quat(rpy[:, 0], rpy[:, 1], rpy[:, 2]))
        self._rest = (np.array([0.0, 0.0, GRAVITY_M_S2]), np.zeros(3),
                      np.array([0.0, 0.0, 0.0, 1.0]))
        self._t0: float | None = None
        self._k = 0
        self._gate = EngagedGate(self) if v["wait_for_engaged"] else None
        self._timer = self.create_timer(1.0 / self.rate_hz, self._on_tick)
        self.get_logger().info(f"vehicle {motion.describe()} ({motion.duration_s:.0f} s) at "
                               f"{self.rate_hz:g} Hz on {self._pub.topic_name}")

    @property
    def signal_start_s(self) -> float | None:
        """Stamp (s) of the motion's t = 0 (None before the start): on the grid, the start
        delay rounded to whole ticks."""
        if self._t0 is None:
            return None
        return self._t0 + round(self.start_delay_s * self.rate_hz) / self.rate_hz

    def stop(self) -> None:
        """Publish nothing more (the motion has been sent)."""
        self._timer.cancel()

    def summary(self) -> str:
        return f"published {self.published} vehicle samples"

    def _on_tick(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if self._t0 is None:
            if self._pub.get_subscription_count() < self.wait_for or (
                    self._gate is not None and not self._gate.open):
                return
            self._t0 = now
        due = int(np.floor((now - self._t0) * self.rate_hz + 1e-9)) - self._k + 1
        if due <= 0:
            return
        lead = int(round(self.start_delay_s * self.rate_hz))  # grid ticks before the motion
        f, w, q = self._table
        for _ in range(due):
            k = self._k
            self._k += 1
            i = k - lead
            vals = self._rest if i < 0 or i >= f.shape[0] else (f[i], w[i], q[i])
            self._pub.publish(cv.imu_to_msg(self._t0 + k / self.rate_hz, *vals, self.frame_id,
                                            0.0, 0.0))
            self.published += 1
        if self._k - lead >= f.shape[0] and not self.finished:
            self.finished = True
