"""flight_node: a JSBSim flight as the vehicle simulator of the motion-cueing chain.

Loads an aircraft and a script (``script``: one JSBSim ships, by name -- ``c1723``,
``737_cruise_steady_turn``, ``rudder_kick`` -- or a file; ``aircraft`` flies another
aircraft, a shipped name or a user's directory), steps the flight model paced to the node's
clock at its own rate (the script's ``dt``, or ``rate_hz``) and publishes the pilot
station's motion on ``vehicle/imu`` (``sensor_msgs/Imu``, frame ``frame_id``): specific
force with gravity (m/s^2, +9.81 on z at rest), body rate (rad/s) in REP-103 body axes and
the attitude of the body in local ENU, so that ``cueing_node`` takes it unchanged
(``core/flight.py`` converts JSBSim's FRD/NED feet).  Stamps are the clock's grid
``t0 + k / rate``: after a stall the flight model steps every missed ``dt`` at once, each
sample with its own stamp, so model time never drifts from the clock.

Before the flight starts the node waits for ``wait_for_subscribers`` and, with
``wait_for_engaged``, for the motion base to report ``engaged``; then it holds the flight's
first state for ``start_delay_s`` (a simulator's freeze: the washout settles on it) and
flies.  ``finished`` turns true when the script ends (or ``duration_s`` has flown); the last
state is then held.  The flight's own figures (altitude, speeds, angles, controls; SI, the
keys of ``core/flight.FLIGHT_DATA``) go out on ``vehicle/flight`` as
``diagnostic_msgs/DiagnosticArray`` (one status, ``name`` ``flight``, stamped like the
samples) at ``data_rate_hz`` while it flies, so a recording keeps them.  With ``joy_topic``
set, a pilot's ``sensor_msgs/Joy`` drives JSBSim properties (axis i:
``joy_offsets[i] + joy_gains[i] * axes[i]`` into ``joy_axes[i]``) before each step.

Needs the optional extra ``flight`` (``pip install '.[flight]'``: JSBSim).
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Joy

from stewart_emulator.core.flight import LOG_WARN, Flight, FlightConfig
from stewart_emulator.errors import ConfigError
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.motion_state import EngagedGate
from stewart_emulator.ros.node_base import (
    STREAM_QOS, Diagnostics, Param, clock_ns, declare_all, run_node, timer_call_s)

VEHICLE_TOPIC = "vehicle/imu"
FLIGHT_TOPIC = "vehicle/flight"
#: The flight data's status name in its DiagnosticArray.
FLIGHT_STATUS = "flight"
#: At most this much model time (s) is caught up in one callback (the rest in the next).
MAX_CATCHUP_S = 2.0

PARAMS = (
    Param("script", "c1723", "JSBSim script: a shipped name (c1723, rudder_kick, ...) or a "
          "file; empty: fly aircraft from initialize", read_only=True),
    Param("aircraft", "", "aircraft instead of the script's: a shipped name or a directory "
          "NAME holding NAME.xml (empty: the script's)", read_only=True),
    Param("initialize", "", "initial conditions: a reset file of the aircraft (empty: the "
          "script's)", read_only=True),
    Param("root_dir", "", "JSBSim data root (empty: the one the jsbsim package ships)",
          read_only=True),
    Param("rate_hz", 0.0, "flight model rate (Hz); 0: the script's dt", read_only=True,
          lo=0.0, hi=10000.0),
    Param("start_s", 0.0, "model time stepped at load, before the flight starts (s)",
          read_only=True, lo=0.0, hi=100000.0),
    Param("duration_s", 0.0, "how long to fly from start_s (s); 0: to the script's end",
          read_only=True, lo=0.0, hi=1e7),
    Param("properties", "", "JSBSim properties set once the flight is initialised, in "
          "JSBSim's units: 'name=value, name=value' (e.g. turbulence: "
          "'atmosphere/turb-type=3, atmosphere/turbulence/milspec/severity=4')",
          read_only=True),
    Param("start_delay_s", 1.0, "hold of the flight's first state before it flies (s)",
          read_only=True, lo=0.0, hi=600.0),
    Param("wait_for_subscribers", 0, "start once this many subscribers of vehicle/imu are "
          "matched", read_only=True, lo=0, hi=100),
    Param("wait_for_engaged", False, "start only once the motion base reports engaged "
          "(stewart/motion_base/state)", read_only=True),
    Param("frame_id", "vehicle_prp", "frame of the pilot station (the IMU messages)",
          read_only=True),
    Param("data_rate_hz", 20.0, "rate of the flight data on vehicle/flight (Hz)",
          read_only=True, lo=0.1, hi=10000.0),
    Param("joy_topic", "", "sensor_msgs/Joy with the pilot's controls (empty: none)",
          read_only=True),
    Param("joy_axes", ["fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm",
                       "fcs/throttle-cmd-norm"],
          "JSBSim property each Joy axis drives ('' leaves an axis unused)", read_only=True),
    Param("joy_gains", [1.0, 1.0, 1.0, 0.5], "gain per Joy axis", read_only=True),
    Param("joy_offsets", [0.0, 0.0, 0.0, 0.5], "offset per Joy axis", read_only=True),
)


def flight_config(v: dict) -> FlightConfig:
    """The node's parameters -> :class:`FlightConfig`."""
    return FlightConfig(script=v["script"], aircraft=v["aircraft"], initialize=v["initialize"],
                        rate_hz=v["rate_hz"], start_s=v["start_s"],
                        duration_s=v["duration_s"], root_dir=v["root_dir"],
                        properties=v["properties"])


class FlightNode(Node):
    EXECUTABLE = "flight_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "flight_node", flight: FlightConfig | None = None,
                 **kwargs) -> None:
        super().__init__(name, **kwargs)
        self._clock_ns = clock_ns(self)
        self._events_seen: set[str] = set()
        self.jsbsim_warnings = 0
        v = declare_all(self, PARAMS)
        self.flight = Flight(flight if flight is not None else flight_config(v),
                             log=self._on_jsbsim_log)
        self.rate_hz, self.dt_s = self.flight.rate_hz, self.flight.dt_s
        self.start_delay_s, self.wait_for = v["start_delay_s"], v["wait_for_subscribers"]
        self.frame_id = v["frame_id"]
        self._lead = int(round(self.start_delay_s * self.rate_hz))  # grid ticks held
        self._data_every = max(1, int(round(self.rate_hz / v["data_rate_hz"])))
        self._max_due = max(1, int(MAX_CATCHUP_S * self.rate_hz))
        self._wire = cv.Wire(self.frame_id)
        self._pub = self.create_publisher(Imu, VEHICLE_TOPIC, STREAM_QOS)
        self._pub_data = self.create_publisher(DiagnosticArray, FLIGHT_TOPIC, STREAM_QOS)
        self._joy = self._joy_mapping(v)
        self._joy_axes: list[float] | None = None
        self.joy_received = 0
        if v["joy_topic"]:
            self.create_subscription(Joy, v["joy_topic"], self._on_joy, QoSProfile(
                depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._gate = EngagedGate(self) if v["wait_for_engaged"] else None
        self._values = self.flight.imu_floats()  # the state published next
        self._t0: float | None = None
        self._k = 0
        self.published = 0
        self.data_published = 0
        self._data_final = False
        self.finished = False
        self.late_callbacks = 0
        self.max_catchup_steps = 0
        self.step_s_total = 0.0
        self.step_s_max = 0.0
        self._timer = self.create_timer(1.0 / self.rate_hz, self._on_tick)
        self._diag = Diagnostics(self, self._diag_values)
        self.get_logger().info(
            f"flight {self.flight.describe()} -> {self._pub.topic_name} (frame {self.frame_id})"
            f", data on {self._pub_data.topic_name}; held {self.start_delay_s:g} s at start"
            + (", waits for engaged" if self._gate else ""))

    # -- times -------------------------------------------------------------------------------
    @property
    def signal_start_s(self) -> float | None:
        """Stamp (s) of the flight's model time 0 (None before the start)."""
        return None if self._t0 is None else self._t0 + self._lead / self.rate_hz

    @property
    def flight_end_s(self) -> float | None:
        """Stamp (s) of the flight's last state (None until it has finished)."""
        if not self.finished or self.signal_start_s is None:
            return None
        return self.signal_start_s + self.flight.steps / self.rate_hz

    @property
    def data_rate_hz(self) -> float:
        """The rate the flight data is published at (Hz): every n-th step's."""
        return self.rate_hz / self._data_every

    def summary(self) -> str:
        steps = max(self.flight.steps, 1)
        return (f"published {self.published} vehicle samples and {self.data_published} flight "
                f"data messages; flew {self.flight.model_time_s:.2f} s of model time"
                + (f" (ended: {self.flight.ended_by})" if self.finished else "")
                + f", {1e6 * self.step_s_total / steps:.0f} us a JSBSim step")

    # -- inputs ------------------------------------------------------------------------------
    def _joy_mapping(self, v: dict) -> list[tuple[int, str, float, float]]:
        axes, gains, offs = list(v["joy_axes"]), list(v["joy_gains"]), list(v["joy_offsets"])
        if not (len(axes) == len(gains) == len(offs)):
            raise ConfigError("joy_axes, joy_gains and joy_offsets need one entry per axis "
                              f"(got {len(axes)}, {len(gains)}, {len(offs)})")
        out = []
        for i, (prop, g, o) in enumerate(zip(axes, gains, offs)):
            if prop:
                self.flight.require(prop)
                out.append((i, prop, float(g), float(o)))
        return out

    def _on_joy(self, msg: Joy) -> None:
        self._joy_axes = list(msg.axes)
        self.joy_received += 1

    def _apply_joy(self) -> None:
        axes = self._joy_axes
        for i, prop, gain, offset in self._joy:
            if i < len(axes) and math.isfinite(axes[i]):
                self.flight.set_property(prop, offset + gain * axes[i])

    def _on_jsbsim_log(self, level: int, text: str) -> None:
        first = text.splitlines()[0]
        if level >= LOG_WARN:
            self.jsbsim_warnings += 1
            self.get_logger().warning(f"JSBSim: {first}")
        elif "(Event " in first:  # a script event fired: a line the first time it does
            event = first.split(" executed at")[0]
            if event not in self._events_seen:
                self._events_seen.add(event)
                self.get_logger().info(f"JSBSim: {first}")

    # -- the tick ----------------------------------------------------------------------------
    def _ready(self) -> bool:
        return (self._pub.get_subscription_count() >= self.wait_for
                and (self._gate is None or self._gate.open))

    def _on_tick(self) -> None:
        now = self._clock_ns() * 1e-9
        if self._t0 is None:
            if not self._ready():
                return
            self._t0 = timer_call_s(self, self._timer)  # the grid on the timer's (node_base)
        due = int(math.floor((now - self._t0) * self.rate_hz + 1e-9)) - self._k + 1
        if due <= 0:
            return
        if due > 1:
            self.late_callbacks += 1
            self.max_catchup_steps = max(self.max_catchup_steps, due - 1)
        for _ in range(min(due, self._max_due)):
            self._publish_next()

    def _publish_next(self) -> None:
        """The sample at grid point ``k``: held before the flight, the flight's state after
        one more step while it flies, its last state once it has ended."""
        k = self._k
        self._k += 1
        i = k - self._lead  # flight steps this sample is after
        if i > 0 and not self.finished:
            if self._joy_axes is not None:
                self._apply_joy()
            t0 = time.perf_counter()
            self.flight.step()
            dt = time.perf_counter() - t0
            self.step_s_total += dt
            self.step_s_max = max(self.step_s_max, dt)
            self._values = self.flight.imu_floats()
            if self.flight.finished:
                self.finished = True
                self.get_logger().info(f"flight ended ({self.flight.ended_by}) after "
                                       f"{self.flight.model_time_s:.2f} s; holding its last "
                                       "state")
        t = self._t0 + k / self.rate_hz
        self._pub.publish(self._wire.imu_values_bytes(t, self._values, 0.0, 0.0))
        self.published += 1
        fresh = i >= 0 and i == self.flight.steps  # a state of the flight's, not a hold
        if (fresh and i % self._data_every == 0) or (self.finished and not self._data_final):
            self._data_final = self.finished
            self._publish_data(self.signal_start_s + self.flight.steps / self.rate_hz)

    def _publish_data(self, t_s: float) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = cv.s_to_time(t_s)
        arr.header.frame_id = self.frame_id
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=FLIGHT_STATUS,
                              message="ended: " + self.flight.ended_by if self.finished
                              else "flying", hardware_id=f"jsbsim {self.flight.aircraft_name}")
        st.values = [KeyValue(key=k, value=f"{v:.10g}") for k, v in self.flight.data().items()]
        arr.status = [st]
        self._pub_data.publish(arr)
        self.data_published += 1

    def _diag_values(self) -> dict:
        steps = max(self.flight.steps, 1)
        start = self.signal_start_s
        newest = None if self._t0 is None else self._t0 + (self._k - 1) / self.rate_hz
        return {"aircraft": self.flight.aircraft_name, "script": self.flight.cfg.script,
                "rate_hz": self.rate_hz, "published": self.published,
                "data_published": self.data_published, "steps": self.flight.steps,
                "model_time_s": round(self.flight.model_time_s, 6),
                "planned_duration_s": self.flight.planned_duration_s,
                "signal_start_s": start, "flight_end_s": self.flight_end_s,
                "finished": self.finished, "ended_by": self.flight.ended_by,
                "late_callbacks": self.late_callbacks,
                "max_catchup_steps": self.max_catchup_steps,
                "step_us_mean": round(1e6 * self.step_s_total / steps, 2),
                "step_us_max": round(1e6 * self.step_s_max, 1),
                "model_time_drift_ms": (None if newest is None else
                                        round(1e3 * (newest - self._clock_ns() * 1e-9), 3)),
                "joy_received": self.joy_received, "jsbsim_warnings": self.jsbsim_warnings}


def main(args=None) -> int:
    return run_node(FlightNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
