"""player_node: plays a bag back with its original timing.

Parameters: ``bag`` (directory or .mcap), ``rate`` (speed factor, 1.0 = real time), ``clock``
(publish ``/clock`` from the bag's log time, for ``use_sim_time`` listeners), ``loop``,
``topics`` (subset; empty = all).  Messages are republished serialised, as recorded.
"""

from __future__ import annotations

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from stewart_emulator.errors import ConfigError
from stewart_emulator.io.bag import iter_raw
from stewart_emulator.ros.node_base import STREAM_QOS, Diagnostics, declare, run_node
from stewart_emulator.ros.recorder_node import message_class
from stewart_emulator.ros import conversions as cv


class PlayerNode(Node):
    def __init__(self, name: str = "player_node", **kwargs) -> None:
        super().__init__(name, **kwargs)
        bag = declare(self, "bag", "", "bag to play", read_only=True)
        self.rate = declare(self, "rate", 1.0, "speed factor", read_only=True, lo=0.01, hi=100.0)
        self.clock = declare(self, "clock", False, "publish /clock", read_only=True)
        self.loop = declare(self, "loop", False, "play again at the end", read_only=True)
        only = [t for t in declare(self, "topics", [""], "topics to play (empty: all)",
                                   read_only=True) if t]
        self.wait_for = declare(self, "wait_for_subscribers", 0,
                                "start once every played topic has this many subscribers",
                                read_only=True, lo=0, hi=100)
        if not bag:
            raise ConfigError("player_node needs a 'bag'")
        self.items = [m for m in iter_raw(bag) if not only or m[0] in only]
        if not self.items:
            raise ConfigError(f"bag {bag} has nothing to play")
        self._pubs = {}
        for topic, typ, _, _ in self.items:
            if topic not in self._pubs:
                self._pubs[topic] = self.create_publisher(message_class(typ), topic, STREAM_QOS)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if self.clock else None
        self.published = 0
        self.finished = False
        self._i = 0
        self._log0 = self.items[0][2]
        self._wall0: int | None = None
        self._timer = self.create_timer(0.001, self._on_tick)
        self._diag = Diagnostics(self, "stewart_emulator: player_node", lambda: {
            "published": self.published, "total": len(self.items), "finished": self.finished})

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
                self._wall0 = self._now_ns()
            else:
                self.finished = True
                self.get_logger().info(f"played {self.published} messages")


def main(args=None) -> int:
    return run_node(PlayerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
