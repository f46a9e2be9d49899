"""imu_node: what an IMU on the host cabin measures.

Subscribes the emulated platform motion (``stewart/platform/{pose,twist,accel}``), applies the
host motion stage (``host``: preset ``srs`` or ``none``) and the sensor profile (``profile``:
``mpi_imu``, ``srs_imu``, ``ideal``), and publishes ``sensor_msgs/Imu`` on ``stewart/imu/data``
at ``rate_hz`` (frame ``imu_link``): specific force with gravity (+9.81 m/s^2 on z at rest) and
body angular rate.  A profile with a raw output (``srs_imu``) also publishes
``stewart/imu/raw``.  Topic names are relative: ``/stewart/...`` with no namespace, moved by
``-r __ns:=/NS``.  Samples are computed ``input_lag_s`` behind the clock so that the
platform samples they need have arrived; stamps are the time each value holds for.  The
platform topics are polled at each tick (:func:`~stewart_emulator.ros.executors.drain`),
not delivered one wake-up a message: the lag covers the wait.
"""

from __future__ import annotations

from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu

from stewart_emulator.core.imu import VirtualImu, host_model, profile
from stewart_emulator.core.model import Model
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.commander import Commander, validate_source
from stewart_emulator.ros.executors import PolledGroup, create_identified_subscription, drain
from stewart_emulator.ros.node_base import (
    STREAM_QOS, Diagnostics, Param, clock_ns, declare_all, run_node,
    timer_call_s)

PLATFORM_TOPIC = "stewart/platform/{}"
IMU_TOPIC = "stewart/imu/{}"

PARAMS = (
    Param("host", "srs", "host motion: a preset (srs or none) or a model YAML path",
          read_only=True),
    Param("profile", "mpi_imu", "mpi_imu, srs_imu or ideal", read_only=True),
    Param("rate_hz", 500.0, "output rate (Hz)", read_only=True, lo=1.0, hi=10000.0),
    Param("seed", 1, "noise seed", read_only=True, lo=0, hi=2**31 - 1),
    Param("input_lag_s", 0.005, "how far behind the clock samples are computed (s)",
          read_only=True, lo=0.0, hi=1.0),
    Param("frame_id", "imu_link", "IMU frame", read_only=True),
    Param("source", "", "the node whose platform motion to measure (fully qualified, e.g. "
          "/emulator_node); empty: the first that publishes it; setting it hands over"),
)


def host_from_parameter(value: str) -> Model:
    """The ``host`` parameter: a preset name, or the path of a model YAML."""
    if value.endswith((".yaml", ".yml")):
        return host_model(Model.load(value).to_dict())
    return host_model(value)


class ImuNode(Node):
    EXECUTABLE = "imu_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "imu_node", host: Model | None = None, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self._clock_ns = clock_ns(self)  # the node's clock, read cheaply (node_base)
        v = declare_all(self, PARAMS)
        host_name, prof = v["host"], profile(v["profile"])
        self.rate_hz, seed = v["rate_hz"], v["seed"]
        self.input_lag_s, self.frame_id = v["input_lag_s"], v["frame_id"]
        host_m = host if host is not None else host_from_parameter(host_name)
        self.imus = {"data": VirtualImu(host_m, prof, self.rate_hz, seed)}
        if prof.has_raw:
            self.imus["raw"] = VirtualImu(host_m, prof, self.rate_hz, seed + 1, raw=True)
        self._var = (prof.accel_noise_m_s2 ** 2, prof.gyro_noise_rad_s ** 2)
        self._pubs = {k: self.create_publisher(Imu, IMU_TOPIC.format(k), STREAM_QOS)
                      for k in self.imus}
        self.published = {k: 0 for k in self.imus}
        #: samples published more than one period after their time (plus the input lag)
        self.late = {k: 0 for k in self.imus}
        self._period_s = 1.0 / self.rate_hz
        self.received = 0
        #: the time of the first sample (s): the first tick's due time minus the input lag
        #: (None until then: the stages' clock starts at the first tick, see _on_tick)
        self.clock_start_s: float | None = None
        self._wire = cv.Wire(self.frame_id)
        self.callback_errors = 0
        group = PolledGroup()
        self._subs = [create_identified_subscription(
            self, typ, PLATFORM_TOPIC.format(kind), STREAM_QOS,
            lambda m, info, k=kind: self._on_platform(k, m, info), polled=True, group=group)
            for kind, typ in (("pose", PoseStamped), ("twist", TwistStamped),
                              ("accel", AccelStamped))]
        self._topics = {k: s.topic_name for k, s in zip(("pose", "twist", "accel"),
                                                         self._subs)}
        # one commander for the three topics: one node publishes them all
        self.commander = Commander(self, list(self._topics.values()),
                                   validate_source(v["source"]), "platform motion")
        self.add_on_set_parameters_callback(self.commander.on_set_parameters)
        self._timer = self.create_timer(1.0 / self.rate_hz, self._on_tick)
        self._diag = Diagnostics(self, level=self._diag_level, values=lambda: {
            "profile": prof.name, "host": host_m.describe(), "received": self.received,
            "inputs_matched": min(s.get_publisher_count() for s in self._subs),
            **self.commander.values(), **{
                f"published_{k}": v for k, v in self.published.items()},
            **{f"late_{k}": v for k, v in self.late.items()}})
        self.get_logger().info(
            f"IMU {prof.name} on host {host_m.describe()} at {self.rate_hz:g} Hz, "
            f"{self.input_lag_s * 1e3:g} ms behind the clock, frame {self.frame_id}: "
            f"{self.resolve_topic_name('stewart/platform')}/{{pose,twist,accel}} -> "
            + ", ".join(p.topic_name for p in self._pubs.values()))

    def summary(self) -> str:
        """What the node did (for the log line at stop)."""
        out = ", ".join(f"{k} {n} ({self.late[k]} late)" for k, n in self.published.items())
        return f"received {self.received} platform messages; published IMU samples: {out}"

    def _now_s(self) -> float:
        return self._clock_ns() * 1e-9

    def _diag_level(self) -> tuple[int, str]:
        return self.commander.level() or (0, "ok")

    def _on_platform(self, kind: str, data: bytes, info=None) -> None:
        self.received += 1
        if not self.commander.admit(self._topics[kind], info):
            return
        try:
            if kind == "pose":
                t_s, vals, _ = self._wire.pose_from_bytes(data)
            else:
                t_s, vals = self._wire.vec6_from_bytes(kind, data)
        except ValueError:
            self.callback_errors += 1
            return
        for imu in self.imus.values():
            imu.push_platform(kind, t_s, vals)

    def _on_tick(self) -> None:
        for sub in self._subs:
            drain(sub)
        t = self._now_s() - self.input_lag_s
        if self.clock_start_s is None:  # not when built: the executor starts spinning later
            t0 = self.clock_start_s = timer_call_s(self, self._timer) - self.input_lag_s
            for imu in self.imus.values():  # the samples on the timer's grid (node_base)
                imu.start(t0)
        late_s, encode, var = self._period_s + 1e-9, self._wire.imu_values_bytes, self._var
        for key, imu in self.imus.items():
            pub = self._pubs[key]
            samples = imu.advance_floats(t)  # plain floats: no array per sample
            for t_s, values in samples:
                if t - t_s > late_s:
                    self.late[key] += 1
                pub.publish(encode(t_s, values, *var))
            self.published[key] += len(samples)


def main(args=None) -> int:
    return run_node(ImuNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
