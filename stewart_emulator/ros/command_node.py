"""command_node: publishes pose setpoints of a command signal at a fixed rate.

Signals (``core/signals.py``): multisines in the acceleration domain, exponential sweeps, a
horizontal circle, steps, CSV replay — given as a ``signal`` parameter in YAML flow form, e.g.
``--ros-args -p "signal:='{type: multisine, dof: heave}'"`` (quoted, so that rcl reads it as
a string), or as a ``scenario`` file's signal list.  A signal the MPI platform cannot perform
(Table 1) is refused at start with one line.

Publishes ``stewart/setpoint`` (relative: ``/stewart/setpoint``, or inside the node's
namespace).  Stamps lie on a fixed grid ``t0 + k / rate_hz``; after a late callback every
missed sample is published with its own stamp.  When the signal ends the node holds the
neutral pose and sets ``finished``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node

from stewart_emulator.core.signals import Signal, check_performable, signal_from_dict
from stewart_emulator.errors import ConfigError
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.motion_state import EngagedGate
from stewart_emulator.ros.node_base import (
    STREAM_QOS, Diagnostics, Param, clock_ns, declare_all, run_node, timer_call_s)

SETPOINT_TOPIC = "stewart/setpoint"

PARAMS = (
    Param("signal", "{type: multisine, dof: heave}",
          "signal as a YAML mapping (core/signals.py types)"),
    Param("scenario", "", "scenario YAML whose signals to play (overrides signal)"),
    Param("rate_hz", 500.0, "publish rate (Hz)", read_only=True, lo=1.0, hi=10000.0),
    Param("start_delay_s", 1.0, "neutral hold before the signal starts (s)", lo=0.0, hi=60.0),
    Param("loop", False, "repeat the signal"),
    Param("frame_id", "platform_neutral", "setpoint frame"),
    Param("wait_for_subscribers", 0, "start only once this many subscribers are matched",
          lo=0, hi=100),
    Param("wait_for_engaged", False, "start only once the motion base reports engaged "
          "(stewart/motion_base/state)", read_only=True),
)


def signal_from_parameters(signal_text: str, scenario_path: str) -> Signal:
    """The signal named by the node's parameters; raises ConfigError / SignalError."""
    if scenario_path:
        from stewart_emulator.core.scenario import load_scenario

        return load_scenario(scenario_path).signal
    if not signal_text:
        raise ConfigError("command_node needs a 'signal' (YAML mapping) or a 'scenario' file")
    try:
        spec = yaml.safe_load(signal_text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"signal parameter is not valid YAML: {exc}".splitlines()[0]) from None
    return signal_from_dict(spec, base_dir=Path.cwd())


class CommandNode(Node):
    EXECUTABLE = "command_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "command_node", signal: Signal | None = None,
                 **kwargs) -> None:
        super().__init__(name, **kwargs)
        self._clock_ns = clock_ns(self)  # the node's clock, read cheaply (node_base)
        v = declare_all(self, PARAMS)
        self.rate_hz, self.start_delay_s = v["rate_hz"], v["start_delay_s"]
        self.loop, self.frame_id, self.wait_for = v["loop"], v["frame_id"], v[
            "wait_for_subscribers"]
        self.signal = (signal if signal is not None
                       else signal_from_parameters(v["signal"], v["scenario"]))
        check_performable(self.signal)
        self.finished = False
        self.published = 0
        #: samples published more than one period after their stamp (a late timer, a stall)
        self.late = 0
        self._pub = self.create_publisher(PoseStamped, SETPOINT_TOPIC, STREAM_QOS)
        self._wire = cv.Wire(self.frame_id)
        self._t0: float | None = None
        self._k = 0
        self._block: tuple[int, list] | None = None
        self._gate = EngagedGate(self) if v["wait_for_engaged"] else None
        self._timer = self.create_timer(1.0 / self.rate_hz, self._on_tick)
        self._diag = Diagnostics(self, lambda: {
            "signal": self.signal.describe(), "published": self.published, "late": self.late,
            "finished": self.finished, "signal_start_s": self.signal_start_s})
        self.get_logger().info(
            f"commanding {self.signal.describe()} ({self.signal.duration_s:.1f} s"
            f"{', looped' if self.loop else ''}) at {self.rate_hz:g} Hz on "
            f"{self._pub.topic_name} after {self.start_delay_s:g} s"
            + (f" and {self.wait_for} subscribers" if self.wait_for else ""))

    def summary(self) -> str:
        """What the node did (for the log line at stop)."""
        state = "finished" if self.finished else ("running" if self._t0 is not None
                                                  else "not started")
        return f"published {self.published} setpoints ({self.late} late); signal {state}"

    def _now_s(self) -> float:
        return self._clock_ns() * 1e-9

    #: samples of the signal computed at once, ahead of the ticks (a block per second at
    #: 500 Hz): the timer only looks them up
    BLOCK = 512

    def _pose_at(self, k: int) -> list[float]:
        """The pose (m, rad) of grid sample ``k``: zero before the signal and after it
        (unless looped)."""
        b = k // self.BLOCK
        if self._block is None or self._block[0] != b:
            ks = b * self.BLOCK + np.arange(self.BLOCK)
            ts = ks / self.rate_hz - self.start_delay_s
            if self.loop:
                ts = np.where(ts > 0, np.mod(ts, self.signal.duration_s), ts)
            poses = self.signal.sample(np.clip(ts, 0.0, None)) * (ts >= 0)[:, None]
            poses[ts > self.signal.duration_s] = 0.0
            self._block = (b, poses.tolist())
        return self._block[1][k - b * self.BLOCK]

    @property
    def signal_start_s(self) -> float:
        """Stamp (s) at which the signal's t = 0 is commanded (None before the start)."""
        return None if self._t0 is None else self._t0 + self.start_delay_s

    def _on_tick(self) -> None:
        now = self._now_s()
        if self._t0 is None:
            if self._pub.get_subscription_count() < self.wait_for or (
                    self._gate is not None and not self._gate.open):
                return
            self._t0 = timer_call_s(self, self._timer)  # the stamps on the timer's grid
        due = int(np.floor((now - self._t0) * self.rate_hz + 1e-9)) - self._k + 1
        if due <= 0:
            return
        ks = range(self._k, self._k + due)
        self._k += due
        t0, rate, wire = self._t0, self.rate_hz, self._wire
        for k in ks:
            ti = t0 + k / rate
            self._pub.publish(wire.pose_bytes(ti, self._pose_at(k)))
            self.published += 1
        self.late += sum(1 for k in ks if now - (t0 + k / rate) > 1.0 / rate + 1e-9)
        ts = t0 + (self._k - 1) / rate - self.signal_start_s
        if not self.loop and ts > self.signal.duration_s and not self.finished:
            self.finished = True
            self.get_logger().info("signal finished; holding neutral")


def main(args=None) -> int:
    return run_node(CommandNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
