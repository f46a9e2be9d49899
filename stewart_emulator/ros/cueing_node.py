"""cueing_node: motion cueing from a vehicle simulator's topics to platform setpoints.

Subscribes the vehicle's motion at the pilot reference point as ``sensor_msgs/Imu``
(``input_topic``, default ``vehicle/imu``; REP-103 body axes: specific force with gravity,
+9.81 m/s^2 on z at rest, and body angular rate; the orientation, when given, is the vehicle's
attitude and lets the washout take gravity out of the specific force exactly), runs a
classical washout (``preset``: a file or a name in ``config/cueing/``; see
``docs/cueing.md``) and publishes ``stewart/setpoint`` (PoseStamped, frame ``frame_id``) at
``rate_hz`` on a fixed grid of stamps, up to the newest vehicle sample (and at least
``input_lag_s`` behind the clock): a late sample is waited for, not held.  Stamps are the
vehicle's (the setpoint at stamp t cues the vehicle's motion at t); a source whose stamps are
off the node's clock by more than
``restamp_after_s`` (a bag replayed by ``player_node``) is moved onto the clock by the offset
of its first message.  No input for ``input_timeout_s``: the vehicle is taken at rest and the
platform washes back to neutral.

``/diagnostics`` counts what the washout limited (tilt rate, tilt angle), the positions it
clipped into Table 1 and the ticks whose speed or acceleration went beyond Table 1 (which the
emulator's envelope then limits), at WARN while any of them grows.  The emulator's safety layer
keeps the last word.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu

from stewart_emulator.core.cueing import CueingLoop, WashoutConfig, load_washout
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.commander import Commander, validate_source
from stewart_emulator.ros.executors import create_identified_subscription
from stewart_emulator.ros.node_base import (
    STREAM_QOS, Diagnostics, Param, clock_ns, declare_all, run_node,
    timer_call_s)

SETPOINT_TOPIC = "stewart/setpoint"

PARAMS = (
    Param("preset", "mpi_table1", "washout preset: a YAML path or a name in config/cueing/",
          read_only=True),
    Param("input_topic", "vehicle/imu", "vehicle motion at the pilot reference point "
          "(sensor_msgs/Imu)", read_only=True),
    Param("input_frame", "", "expected frame_id of the input (empty: any); others are "
          "counted and used", read_only=True),
    Param("use_orientation", True, "take the vehicle's roll and pitch from the input's "
          "orientation when it has one (gravity compensation)", read_only=True),
    Param("rate_hz", 500.0, "setpoint rate (Hz); the emulator's", read_only=True,
          lo=1.0, hi=10000.0),
    Param("input_lag_s", 0.0, "how far behind the clock setpoints are computed, at most "
          "(s); they never run past the newest vehicle sample", read_only=True, lo=0.0,
          hi=1.0),
    Param("input_timeout_s", 0.5, "input silence after which the vehicle is taken at rest (s)",
          read_only=True, lo=0.01, hi=60.0),
    Param("restamp_after_s", 1.0, "input stamps further than this from the clock are moved "
          "onto it by the first message's offset (s)", read_only=True, lo=0.0, hi=1e9),
    Param("frame_id", "platform_neutral", "setpoint frame", read_only=True),
    Param("source", "", "the node whose vehicle motion to take (fully qualified, e.g. "
          "/flight_node); empty: the first that publishes it; setting it hands over"),
)


def imu_from_msg(m: Imu) -> tuple[float, tuple, tuple, tuple | None]:
    """sensor_msgs/Imu -> ``(t_s, f (3,), rate (3,), (roll, pitch) or None)``; the attitude
    is None when the orientation is marked unknown (covariance[0] = -1, REP-145) or is not a
    unit quaternion."""
    a, w, o = m.linear_acceleration, m.angular_velocity, m.orientation
    rp = None
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if m.orientation_covariance[0] != -1.0 and abs(norm - 1.0) < 1e-3:
        # Z-Y-X roll and pitch (core/frames.quat_to_euler, in plain floats: once a message)
        x, y, z, w_ = o.x / norm, o.y / norm, o.z / norm, o.w / norm
        rp = (math.atan2(2 * (w_ * x + y * z), 1 - 2 * (x * x + y * y)),
              math.asin(max(-1.0, min(1.0, 2 * (w_ * y - z * x)))))
    return cv.time_to_s(m.header.stamp), (a.x, a.y, a.z), (w.x, w.y, w.z), rp


class CueingNode(Node):
    EXECUTABLE = "cueing_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "cueing_node", washout: WashoutConfig | None = None,
                 **kwargs) -> None:
        super().__init__(name, **kwargs)
        self._clock_ns = clock_ns(self)  # the node's clock, read cheaply (node_base)
        v = declare_all(self, PARAMS)
        self.cfg = washout if washout is not None else load_washout(v["preset"])
        self.rate_hz, self.input_lag_s = v["rate_hz"], v["input_lag_s"]
        self.frame_id, self.input_frame = v["frame_id"], v["input_frame"]
        self.use_orientation, self.restamp_after_s = v["use_orientation"], v["restamp_after_s"]
        self.loop = CueingLoop(self.cfg, self.rate_hz, timeout_s=v["input_timeout_s"])
        self.frame_mismatch = 0
        self.offset_s: float | None = None
        self._pub = self.create_publisher(PoseStamped, SETPOINT_TOPIC, STREAM_QOS)
        self._sub = create_identified_subscription(self, Imu, v["input_topic"], STREAM_QOS,
                                                   self._on_input_bytes)
        self.commander = Commander(self, [self._sub.topic_name], validate_source(v["source"]),
                                   "vehicle motion")
        self.add_on_set_parameters_callback(self.commander.on_set_parameters)
        self._timer = self.create_timer(1.0 / self.rate_hz, self._on_tick)
        self._seen: dict = {}
        self._diag = Diagnostics(self, self._diag_values, level=self._diag_level)
        self.get_logger().info(
            f"cueing {self.cfg.describe()} at {self.rate_hz:g} Hz, {self.input_lag_s * 1e3:g} ms"
            f" behind the clock: {self._sub.topic_name} -> {self._pub.topic_name}")

    def summary(self) -> str:
        """What the node did (for the log line at stop)."""
        st, ws = self.loop.stats, self.loop.washout.stats
        return (f"received {st.received} vehicle samples, published {st.published} setpoints; "
                f"tilt rate limited {ws.tilt_rate_limited} ticks, positions clipped "
                f"{sum(ws.position_clipped)}, stale {st.stale_ticks}")

    def _now_s(self) -> float:
        return self._clock_ns() * 1e-9

    def _on_input_bytes(self, data: bytes, info) -> None:
        if self.commander.admit(self._sub.topic_name, info):
            self._on_input(deserialize_message(data, Imu))

    def _on_input(self, msg: Imu) -> None:
        t_s, f, w, rp = imu_from_msg(msg)
        if self.input_frame and msg.header.frame_id != self.input_frame:
            self.frame_mismatch += 1
        if self.offset_s is None:
            off = self._now_s() - t_s
            self.offset_s = off if abs(off) > self.restamp_after_s else 0.0
        if not all(math.isfinite(x) for x in (*f, *w)):
            self.loop.stats.out_of_order += 1  # counted with the refused samples
            return
        self.loop.push(t_s + self.offset_s, f, w, rp if self.use_orientation else None)

    def _on_tick(self) -> None:
        if self.loop.started_s is None:  # the grid on the timer's (node_base), at the first tick
            self.loop.start(timer_call_s(self, self._timer) - self.input_lag_s)
        n = self.loop.advance_to(self._now_s() - self.input_lag_s)
        for i in range(n):
            self._pub.publish(cv.pose_to_msg(float(self.loop.out_t_s[i]), self.loop.out_pose[i],
                                             self.frame_id))

    def _diag_values(self) -> dict:
        st, ws = self.loop.stats, self.loop.washout.stats
        return {"preset": self.cfg.name, "rate_hz": self.rate_hz, "received": st.received,
                "published": st.published, "refused_samples": st.out_of_order,
                "stale_ticks": st.stale_ticks, "frame_mismatch": self.frame_mismatch,
                "clock_offset_s": self.offset_s or 0.0, **self.commander.values(),
                **ws.to_dict()}

    def _diag_level(self) -> tuple[int, str]:
        """WARN while the washout or the envelope limits (any counter grew since the last
        report) or the input is stale, else OK."""
        values = self._diag_values()
        keys = ("tilt_rate_limited", "tilt_angle_limited", "position_clipped",
                "velocity_beyond_envelope", "acceleration_beyond_envelope", "stale_ticks")
        fresh = [k for k in keys if values[k] > self._seen.get(k, 0)]
        self._seen = {k: values[k] for k in keys}
        commander = self.commander.level()
        if commander is not None:
            return commander
        if fresh:
            return DiagnosticStatus.WARN, "limiting: " + ", ".join(fresh)
        return DiagnosticStatus.OK, "ok"


def main(args=None) -> int:
    return run_node(CueingNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
