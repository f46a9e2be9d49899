"""recorder_node: records topics to a rosbag2 MCAP bag (readable by rosbags and ``ros2 bag``).

Parameters: ``output`` (bag directory, must not exist), ``topics`` (names to record; types are
taken from the graph as publishers appear; relative names resolve in the node's namespace, so
the defaults are ``/stewart/...`` with no namespace and ``/NS/stewart/...`` under
``-r __ns:=/NS``; the bag stores the resolved names), ``all`` (also record every other topic
that appears).  Messages are stored as received (serialised, log time = receive time), through
raw subscriptions: nothing is deserialised.  The subscriptions are polled (:func:`~stewart_emulator.ros.executors.drain`) every
``take_interval_s`` (default 0.01 s) rather than waking the executor for each message: a
500 Hz pipeline hands the recorder six messages a tick, and a poll takes them together for a
third of the CPU; the log time is still each message's arrival (rmw's reception
timestamp).  A topic whose publishers all offer best-effort reliability is recorded
best-effort (a reliable reader would match none of them); otherwise reliable.
``flush_interval_s`` (default 0.05 s) bounds how
long a message waits in memory before its chunk is on disk, so after a SIGKILL everything up
to about that long before the kill is readable; ``compression`` is the MCAP chunk
compression (``zstd``, ``lz4`` or ``none``).
"""

from __future__ import annotations

import importlib
import struct

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from stewart_emulator.errors import ConfigError
from stewart_emulator.io.bag import CHUNK_COMPRESSIONS, DEFAULT_FLUSH_INTERVAL_S, BagWriter
from stewart_emulator.ros.executors import create_polled_subscription, drain
from stewart_emulator.ros.node_base import (
    DIAGNOSTICS_TOPIC, Diagnostics, Param, declare_all, run_node)

DEFAULT_TOPICS = ["stewart/setpoint", "stewart/platform/pose", "stewart/platform/twist",
                  "stewart/platform/accel", "stewart/imu/data", "stewart/imu/raw",
                  DIAGNOSTICS_TOPIC]
PARAMS = (
    Param("output", "", "bag directory to create (required)", read_only=True),
    Param("topics", DEFAULT_TOPICS, "topics to record (relative: in the node's namespace)",
          read_only=True),
    Param("all", False, "record every topic that appears", read_only=True),
    Param("flush_interval_s", DEFAULT_FLUSH_INTERVAL_S, "longest wait of a message in memory "
          "before its chunk is written (s): what a SIGKILL may lose", read_only=True,
          lo=0.001, hi=60.0),
    Param("compression", "zstd", "MCAP chunk compression: zstd, lz4 or none", read_only=True),
    Param("take_interval_s", 0.01, "how often the subscriptions are polled (s)",
          read_only=True, lo=0.0005, hi=1.0),
)
RECORD_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST)
#: For topics whose every publisher is best-effort (e.g. a sensor driver's).
RECORD_QOS_BEST_EFFORT = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT,
                                    history=HistoryPolicy.KEEP_LAST)


def message_class(type_name: str):
    """``pkg/msg/Type`` -> the generated Python class; ConfigError if it is not installed."""
    try:
        pkg, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise ConfigError(f"message type {type_name} is not available here") from None


class RecorderNode(Node):
    EXECUTABLE = "recorder_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "recorder_node", **kwargs) -> None:
        super().__init__(name, **kwargs)
        v = declare_all(self, PARAMS)
        out, self.record_all = v["output"], v["all"]
        #: fully qualified names to record (namespace and remapping applied)
        self.wanted = [self.resolve_topic_name(t) for t in v["topics"]]
        if not out:
            raise ConfigError("recorder_node needs an 'output' bag directory")
        if v["compression"] not in CHUNK_COMPRESSIONS:
            raise ConfigError(f"compression must be one of {', '.join(CHUNK_COMPRESSIONS)}, "
                              f"got {v['compression']!r}")
        self.writer = BagWriter(out, flush_interval_s=v["flush_interval_s"],
                                compression=v["compression"])
        self.output = out
        self._wall_clock = not self.get_parameter("use_sim_time").value
        self.received: dict[str, int] = {}
        #: largest header-stamp spacing per stamped topic (ns), and the newest stamp seen
        self.max_gap_ns: dict[str, int] = {}
        self._last_stamp: dict[str, int] = {}
        self._subs = {}
        self._closed = False
        self._discover()
        self._timer = self.create_timer(0.2, self._discover)
        self._take_timer = self.create_timer(v["take_interval_s"], self.take)
        self._diag = Diagnostics(self, lambda: {
            **{f"recorded {k}": v for k, v in self.received.items()},
            # the publishers each recording matched: a runner starts the signal once every
            # stream it needs is matched (discovery under load can take seconds)
            **{f"publishers {k}": self.publisher_count(k) for k in self._subs},
            **{f"largest gap {k} (ms)": round(v * 1e-6, 3) for k, v in self.max_gap_ns.items()}})
        self.get_logger().info(
            f"recording to {out} ({v['compression']}, flushed within "
            f"{v['flush_interval_s']:g} s): {', '.join(self.wanted)}"
            + (" and every other topic" if self.record_all else ""))

    def summary(self) -> str:
        """What the node did (for the log line at stop)."""
        n = sum(self.received.values())
        per = ", ".join(
            f"{t} {c}" + (f" (largest stamp gap {self.max_gap_ns[t] * 1e-6:.1f} ms)"
                          if t in self.max_gap_ns else "")
            for t, c in sorted(self.received.items())) or "no topic seen"
        return f"recorded {n} messages to {self.output} ({per})"

    @property
    def subscribed(self) -> set[str]:
        return set(self._subs)

    def publisher_count(self, topic: str) -> int:
        """Publishers matched by the recording of ``topic`` (0 when not recorded)."""
        sub = self._subs.get(topic)
        return 0 if sub is None else sub.get_publisher_count()

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or not types:
                continue
            if topic not in self.wanted and not (self.record_all and topic != "/rosout"):
                continue
            try:
                cls = message_class(types[0])
            except ConfigError as exc:
                self.get_logger().warning(f"not recording {topic}: {exc}")
                self._subs[topic] = None
                continue
            self.writer.add_topic(topic, types[0])
            self.received[topic] = 0
            stamped = next(iter(cls.get_fields_and_field_types()), None) == "header"
            self._subs[topic] = create_polled_subscription(
                self, cls, topic, self._qos_for(topic),
                lambda data, info, t=topic, h=stamped: self._on_msg(t, data, info, h))

    def _qos_for(self, topic: str) -> QoSProfile:
        """Reliable, unless every publisher of ``topic`` is best-effort; transient local
        when every publisher latches (a state topic: its newest message, sent before the
        recorder subscribed, is recorded too, as ``ros2 bag record`` does)."""
        infos = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
        qos = RECORD_QOS
        if infos and all(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in infos):
            qos = RECORD_QOS_BEST_EFFORT
        if infos and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in infos):
            qos = QoSProfile(depth=qos.depth, reliability=qos.reliability,
                             history=qos.history, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        return qos

    def take(self) -> int:
        """Take and write what every subscription holds now; returns how many."""
        return sum(drain(sub) for sub in self._subs.values() if sub is not None)

    def finish_input(self) -> None:
        """At the stop, before the stop line: what has arrived since the last poll."""
        self.take()

    def _on_msg(self, topic: str, data: bytes, info: dict, stamped: bool) -> None:
        if self._closed:
            return
        # the arrival time when rmw gives it (a poll takes messages up to take_interval_s
        # after they came); the clock's now under simulated time or without it
        rx_ns = info.get("received_timestamp", 0) if self._wall_clock else 0
        self.writer.write(topic, rx_ns or self.get_clock().now().nanoseconds, data)
        self.received[topic] += 1
        if stamped and len(data) >= 12:
            sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
            ns = sec * 1_000_000_000 + nsec
            last = self._last_stamp.get(topic)
            if last is not None and ns - last > self.max_gap_ns.get(topic, 0):
                self.max_gap_ns[topic] = ns - last
            self._last_stamp[topic] = max(ns, last or ns)

    def close(self) -> None:
        """Finish the bag (summary and metadata.yaml)."""
        if not self._closed:
            self.take()  # what has arrived since the last poll
            self._closed = True
            self.writer.close()


def main(args=None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
