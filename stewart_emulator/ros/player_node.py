"""player_node: plays a bag back with its original timing.

Parameters: ``bag`` (directory or .mcap), ``rate`` (speed factor, 1.0 = real time), ``clock``
(publish ``/clock`` from the bag's log time, for ``use_sim_time`` listeners), ``loop`` (play
again from the start at the end; without it the node exits when the bag has been played),
``topics`` (subset, names as recorded; empty = all), ``wait_for_subscribers``.  Messages are
republished serialised, as recorded.

Each recorded topic is played relative to the player's namespace: as recorded with no
namespace, and ``/stewart/setpoint`` on ``/sim2/stewart/setpoint`` under ``-r __ns:=/sim2``.
The graph-wide topics (``/clock``, ``/diagnostics``, ``/rosout``, ``/tf``, ``/tf_static``)
stay absolute.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from stewart_emulator.errors import ConfigError
from stewart_emulator.io.bag import iter_raw
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.node_base import STREAM_QOS, Diagnostics, Param, declare_all, run_node
from stewart_emulator.ros.recorder_node import message_class

#: Topics that keep their absolute name whatever the namespace.
GLOBAL_TOPICS = frozenset({"/clock", "/diagnostics", "/rosout", "/tf", "/tf_static"})

PARAMS = (
    Param("bag", "", "bag to play (directory or .mcap; required)", read_only=True),
    Param("rate", 1.0, "speed factor", read_only=True, lo=0.01, hi=100.0),
    Param("clock", False, "publish /clock", read_only=True),
    Param("loop", False, "play again at the end (else the node exits)", read_only=True),
    Param("topics", [""], "topics to play, as recorded (empty: all)", read_only=True),
    Param("wait_for_subscribers", 0,
          "start once every played topic has this many subscribers", read_only=True,
          lo=0, hi=100),
)


def played_name(recorded: str) -> str:
    """The name a recorded topic is published on: relative to the node's namespace, except
    the graph-wide :data:`GLOBAL_TOPICS`."""
    return recorded if recorded in GLOBAL_TOPICS else recorded.lstrip("/")


class PlayerNode(Node):
    EXECUTABLE = "player_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "player_node", **kwargs) -> None:
        super().__init__(name, **kwargs)
        v = declare_all(self, PARAMS)
        bag, self.rate, self.clock, self.loop = v["bag"], v["rate"], v["clock"], v["loop"]
        only = [t for t in v["topics"] if t]
        self.wait_for = v["wait_for_subscribers"]
        if not bag:
            raise ConfigError("player_node needs a 'bag'")
        self.items = [m for m in iter_raw(bag) if not only or m[0] in only]
        if not self.items:
            raise ConfigError(f"bag {bag} has nothing to play")
        self._pubs = {}
        for topic, typ, _, _ in self.items:
            if topic not in self._pubs:
                self._pubs[topic] = self.create_publisher(message_class(typ),
                                                          played_name(topic), STREAM_QOS)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if self.clock else None
        self.published = 0
        self.loops = 0
        self.finished = False
        self._i = 0
        self._log0 = self.items[0][2]
        self._wall0: int | None = None
        self._timer = self.create_timer(0.001, self._on_tick)
        self._diag = Diagnostics(self, lambda: {
            "published": self.published, "total": len(self.items), "finished": self.finished})
        span_s = (self.items[-1][2] - self._log0) * 1e-9
        self.get_logger().info(
            f"playing {bag}: {len(self.items)} messages, {span_s:.1f} s at {self.rate:g}x"
            f"{', looped' if self.loop else ''}{', with /clock' if self.clock else ''}: "
            + ", ".join(p.topic_name for p in self._pubs.values()))

    @property
    def done(self) -> bool:
        """True once the bag has been played (never with ``loop``): the process then ends."""
        return self.finished

    def summary(self) -> str:
        """What the node did (for the log line at stop)."""
        loops = f", {self.loops} full loops" if self.loop else ""
        return f"published {self.published} messages ({len(self.items)} in the bag{loops})"

    def close(self) -> None:
        """Give reliable subscribers up to 1 s to acknowledge what was published."""
        for pub in self._pubs.values():
            pub.wait_for_all_acked(Duration(seconds=1))

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_tick(self) -> None:
        if self.finished:
            return
        if self._wall0 is None:
            if any(p.get_subscription_count() < self.wait_for for p in self._pubs.values()):
                return
            self._wall0 = self._now_ns()
        bag_now = self._log0 + int((self._now_ns() - self._wall0) * self.rate)
        while self._i < len(self.items) and self.items[self._i][2] <= bag_now:
            topic, _, _, data = self.items[self._i]
            self._pubs[topic].publish(data)
            self._i += 1
            self.published += 1
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=cv.s_to_time(bag_now * 1e-9)))
        if self._i >= len(self.items):
            if self.loop:
                self._i = 0
                self.loops += 1
                self._wall0 = self._now_ns()
            else:
                self.finished = True
                self.get_logger().info(f"played {self.published} messages")


def main(args=None) -> int:
    return run_node(PlayerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
