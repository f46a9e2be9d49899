"""emulator_node: applies the chosen platform model to the setpoint stream at a fixed rate.

Subscribes ``stewart/setpoint`` (PoseStamped); publishes ``stewart/platform/{pose,twist,accel}``
for every tick of the model grid (stamps = model time), so a late timer callback publishes the
missed ticks rather than losing them.  The names are relative: ``/stewart/...`` with no
namespace, ``/NS/stewart/...`` under ``-r __ns:=/NS``.

Parameters: ``model`` (YAML path; empty = reduced model from ``fb_hz`` and ``tau_s``),
``fb_hz``, ``tau_s``, ``rate_hz`` (read-only), ``frame_id``; safety (see ``docs/safety.md``):
``host_pos_min``/``host_pos_max`` (6 values, m and rad), ``host_vel_max``, ``host_acc_max``,
``watchdog_timeout_s``, ``model_ramp_s``, ``stamp_future_tol_s``, ``stamp_stale_s``,
``max_setpoint_rate_hz``.  Changes are validated (an invalid value is refused with a reason)
and applied without a jump.  ``/diagnostics`` carries every safety counter, at WARN while
limiting or rejecting and at ERROR while the watchdog holds the output at neutral.

A motion base for the host (docs/operation.md): a ROS 2 managed (lifecycle) node.
Unconfigured and inactive it holds the settled pose (``settled_pose``) and takes no setpoints;
``activate`` engages (rises to neutral inside Table 1, then follows its commander);
``deactivate`` parks (back to settled); an emergency stop (service ``~/estop``, or ``true``
on the latched topic ``stewart/estop``) brakes from any state, settles and latches until
``~/reset``.  ``autostart`` (default true) configures and engages at start.  It obeys
one commander (``source``, or the first publisher whose setpoint it took,
``ros/commander.py``); every other publisher is ignored, counted and named.  The state is
published on ``stewart/motion_base/state`` (latched) and on ``/diagnostics``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from lifecycle_msgs.msg import Transition
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from stewart_emulator.core.emulator import Emulator
from stewart_emulator.core.model import Model
from stewart_emulator.core.safety import (
    SRS_HOST_LIMITS, AxisLimits, EnvelopeConfig, GuardConfig, SafetyConfig, WatchdogConfig)
from stewart_emulator.core.safety.motion_base import MotionBaseConfig, Refused
from stewart_emulator.errors import ConfigError, StewartError
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.budget import emulator_budget
from stewart_emulator.ros.commander import Commander, validate_source
from stewart_emulator.ros.executors import create_identified_subscription
from stewart_emulator.ros.motion_state import ESTOP_TOPIC, LATCHED_QOS, STATE_TOPIC
from stewart_emulator.ros.node_base import (
    STREAM_QOS, Diagnostics, Param, accept, clock_ns, declare_all, refuse, run_node,
    timer_call_s)

SETPOINT_TOPIC = "stewart/setpoint"
POSE_TOPIC, TWIST_TOPIC, ACCEL_TOPIC = (f"stewart/platform/{k}" for k in ("pose", "twist",
                                                                          "accel"))

MODEL_PARAMS = (
    Param("model", "", "model YAML path; empty: fb_hz and tau_s"),
    Param("fb_hz", 5.0, "platform filter break frequency (Hz)", lo=0.01, hi=1000.0),
    Param("tau_s", 0.035, "model delay (s)", lo=0.0, hi=10.0),
    Param("rate_hz", 500.0, "tick rate (Hz)", read_only=True, lo=1.0, hi=10000.0),
    Param("frame_id", "platform_neutral", "frame of the outputs"),
)
#: Safety parameters (docs/safety.md); arrays have six entries, surge .. yaw.
SAFETY = (
    Param("host_pos_min", [float(x) for x in SRS_HOST_LIMITS.pos_lo],
          "host range, low end per DOF (m, rad)"),
    Param("host_pos_max", [float(x) for x in SRS_HOST_LIMITS.pos_hi],
          "host range, high end per DOF (m, rad)"),
    Param("host_vel_max", [float(x) for x in SRS_HOST_LIMITS.vel_max],
          "host speed per DOF (m/s, rad/s)"),
    Param("host_acc_max", [float(x) for x in SRS_HOST_LIMITS.acc_max],
          "host acceleration per DOF (m/s2, rad/s2)"),
    Param("watchdog_timeout_s", 0.2, "input starvation before fading to neutral (s)",
          lo=0.01, hi=60.0),
    Param("model_ramp_s", 0.5, "cross-fade time of a model change (s)", lo=0.0, hi=10.0),
    Param("stamp_future_tol_s", 0.5, "largest setpoint stamp ahead of the clock (s)",
          lo=0.0, hi=60.0),
    Param("stamp_stale_s", 5.0, "largest setpoint stamp behind the clock (s)",
          lo=0.01, hi=600.0),
    Param("max_setpoint_rate_hz", 5000.0, "largest setpoint arrival rate (Hz)",
          lo=1.0, hi=1e6),
)
SAFETY_PARAMS = frozenset(p.name for p in SAFETY)
#: Operation (docs/operation.md).
OPERATION = (
    Param("source", "", "the node whose setpoints to obey (fully qualified, e.g. "
          "/command_node); empty: the first whose setpoint is taken; setting it hands over"),
    Param("autostart", True, "configure and engage at start (false: wait for the lifecycle "
          "transitions)", read_only=True),
    Param("settled_pose", list(MotionBaseConfig().settled),
          "settled pose relative to neutral, surge .. yaw (m, rad)", read_only=True),
    Param("engage_speed_frac", MotionBaseConfig().speed_frac,
          "part of each DOF's speed and acceleration limit a rise or a lowering uses",
          read_only=True, lo=0.05, hi=1.0),
    Param("estop_decel_frac", MotionBaseConfig().estop_frac,
          "part of each DOF's acceleration limit an emergency stop brakes with",
          read_only=True, lo=0.05, hi=1.0),
)
PARAMS = MODEL_PARAMS + SAFETY + OPERATION + (
    Param("max_input_wait_s", 0.25, "how long a tick waits for its setpoint after a stall "
          "before holding the newest (s)", read_only=True, lo=0.0, hi=1.0),
)


@dataclass(frozen=True)
class EmulatorConfig:
    model_path: str
    fb_hz: float
    tau_s: float
    rate_hz: float
    frame_id: str

    def model(self) -> Model:
        if self.model_path:
            return Model.load(self.model_path)
        return Model.reduced(self.fb_hz, self.tau_s, name=f"reduced-fb{self.fb_hz:g}")


def safety_from_values(values: dict) -> SafetyConfig:
    """A :class:`SafetyConfig` from the node's safety parameter values; raises ConfigError."""
    host = AxisLimits(*(tuple(float(x) for x in values[k])
                        for k in ("host_pos_min", "host_pos_max", "host_vel_max",
                                  "host_acc_max")))
    guard = GuardConfig(future_tol_s=float(values["stamp_future_tol_s"]),
                        stale_s=float(values["stamp_stale_s"]),
                        max_rate_hz=float(values["max_setpoint_rate_hz"]))
    return SafetyConfig(envelope=EnvelopeConfig(host=host), guard=guard,
                        watchdog=WatchdogConfig(float(values["watchdog_timeout_s"])),
                        model_ramp_s=float(values["model_ramp_s"]))


def motion_config(values: dict) -> MotionBaseConfig:
    """The motion base's configuration from the node's parameter values."""
    settled = [float(x) for x in values["settled_pose"]]
    if len(settled) != 6:
        raise ConfigError(f"settled_pose needs six values (surge .. yaw), got {len(settled)}")
    frac = float(values["engage_speed_frac"])
    return MotionBaseConfig(settled=tuple(settled), speed_frac=frac, acc_frac=frac,
                            brake_frac=frac, estop_frac=float(values["estop_decel_frac"]))


class EmulatorNode(LifecycleNode):
    EXECUTABLE = "emulator_node"
    PARAMS = PARAMS

    def __init__(self, name: str = "emulator_node", model: Model | None = None,
                 **kwargs) -> None:
        super().__init__(name, **kwargs)
        self._clock_ns = clock_ns(self)  # the node's clock, read cheaply (node_base)
        v = declare_all(self, PARAMS)
        self.cfg = EmulatorConfig(model_path=v["model"], fb_hz=v["fb_hz"], tau_s=v["tau_s"],
                                  rate_hz=v["rate_hz"], frame_id=v["frame_id"])
        self.safety_values = {p.name: v[p.name] for p in SAFETY}
        first = model if model is not None else self.cfg.model()
        self.budget = emulator_budget(first, self.cfg.rate_hz)
        self.budget.check("emulator_node")  # refuse a rate this machine cannot hold
        self.emulator = Emulator(first, self.cfg.rate_hz, max_input_wait_s=v["max_input_wait_s"],
                                 safety=safety_from_values(self.safety_values))
        self.motion = self.emulator.attach_motion_base(motion_config(v))
        self.received = 0
        self.callback_errors = 0
        self._level_seen: dict = {}
        self.add_on_set_parameters_callback(self._on_set)
        self._pub_pose = self.create_publisher(PoseStamped, POSE_TOPIC, STREAM_QOS)
        self._pub_twist = self.create_publisher(TwistStamped, TWIST_TOPIC, STREAM_QOS)
        self._pub_accel = self.create_publisher(AccelStamped, ACCEL_TOPIC, STREAM_QOS)
        # the wire is bytes both ways (conversions.Wire): no message objects per tick
        self._wire = cv.Wire(self.cfg.frame_id)
        self.published = 0
        #: the longest one tick's three publishes took (s): DDS blocking shows here
        self.max_publish_s = 0.0
        sub = create_identified_subscription(self, PoseStamped, SETPOINT_TOPIC,
                                             STREAM_QOS, self._on_setpoint)
        self.commander = Commander(self, [sub.topic_name], validate_source(v["source"]),
                                   "setpoints")
        self._setup_operation(v["autostart"])
        # the model's clock starts at the first tick, not here: the executor starts spinning
        # a few hundred ms after the node is built, and those ticks would all be late
        self._timer = self.create_timer(1.0 / self.cfg.rate_hz, self._on_timer)
        self._diag = Diagnostics(self, self._diag_values,
                                 level=self._diag_level)
        self.get_logger().info(
            f"emulating {self.emulator.model.describe()} at {self.cfg.rate_hz:g} Hz: "
            f"{sub.topic_name} -> {self._pub_pose.topic_name.rsplit('/', 1)[0]}/"
            "{pose,twist,accel}; "
            f"obeying {self.commander.source or 'the first publisher'}; watchdog "
            f"{self.safety_values['watchdog_timeout_s']:g} s; budget: {self.budget.describe()}")

    # -- operation (docs/operation.md) ---------------------------------------------------
    def _setup_operation(self, autostart: bool) -> None:
        """The lifecycle's guard, the e-stop service and topic, the latched state."""
        # a transition not valid from the current state is refused with a reason: rclpy's
        # own callback raises RCLError inside the service, which ends the node's spin
        srv = self._service_change_state
        srv.callback = self._on_change_state
        self._pub_state = self.create_publisher(String, STATE_TOPIC, LATCHED_QOS)
        self._state_seen = -1
        self.refusals = 0
        self.not_engaged_logged = False
        self.create_service(Trigger, "~/estop", self._on_estop_service)
        self.create_service(Trigger, "~/reset", self._on_reset_service)
        self.create_service(Trigger, "~/handover", self._on_handover_service)
        self.create_subscription(Bool, ESTOP_TOPIC, self._on_estop_topic, LATCHED_QOS)
        self.estop_pressed = False
        self.shutting_down = False
        self._publish_state()
        if autostart:
            self.trigger_configure()
            self.trigger_activate()

    @property
    def done(self) -> bool:
        """Shut down and at rest: run_node ends the process."""
        return self.shutting_down and self.motion.at_rest and not self.motion.engaged

    def lifecycle_state(self) -> str:
        """The lifecycle state's label (``unconfigured``, ``inactive``, ``active``, ...)."""
        return self._state_machine.current_state[1]

    def refuse_request(self, what: str, reason: str) -> str:
        """One log line for a refused request; returns the reason (for a response)."""
        self.refusals += 1
        line = f"{what} refused: {reason}"
        self.get_logger().warning(line)
        return line

    def _on_change_state(self, req, resp):
        """``~/change_state`` that answers every request: a transition the state machine
        does not have from its current state is refused (success false, one log line)."""
        sm = self._state_machine
        available = {t[0]: t[1] for t in sm.available_transitions}
        by_label = {lbl: tid for tid, lbl in available.items()}
        tid = by_label.get(req.transition.label) if req.transition.label else \
            req.transition.id
        if tid not in available:
            asked = req.transition.label or f"transition {req.transition.id}"
            self.refuse_request(asked, f"not a transition from {self.lifecycle_state()} "
                                f"(available: {', '.join(sorted(by_label)) or 'none'})")
            resp.success = False
            return resp
        resp.success = self._trigger(tid) == TransitionCallbackReturn.SUCCESS
        return resp

    def _trigger(self, transition_id: int):
        trig = {Transition.TRANSITION_CONFIGURE: self.trigger_configure,
                Transition.TRANSITION_CLEANUP: self.trigger_cleanup,
                Transition.TRANSITION_ACTIVATE: self.trigger_activate,
                Transition.TRANSITION_DEACTIVATE: self.trigger_deactivate}.get(transition_id)
        if trig is None:  # the shutdown transitions (one per state)
            return self.trigger_shutdown()
        return trig()

    def _motion_request(self, what: str, fn) -> TransitionCallbackReturn:
        try:
            fn()
        except Refused as exc:
            self.refuse_request(what, str(exc))
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f"{what}: {self.motion.describe()}")
        self._publish_state()
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state) -> TransitionCallbackReturn:
        return self._motion_request("configure", self.motion.configure)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        return self._motion_request("cleanup", self.motion.cleanup)

    def on_activate(self, state) -> TransitionCallbackReturn:
        return self._motion_request("engage", self.motion.engage)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        if self.motion.state == "estop":  # stopping or stopped already: inactive it is
            return TransitionCallbackReturn.SUCCESS
        return self._motion_request("park", self.emulator.park)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """Park first when engaged; the process ends once the platform is at rest."""
        if self.motion.state in ("engaging", "engaged"):
            self._motion_request("park", self.emulator.park)
        self.shutting_down = True
        return TransitionCallbackReturn.SUCCESS

    def emergency_stop(self, reason: str) -> bool:
        """Stop from any state (docs/operation.md); False when one is already under way."""
        started = self.emulator.estop(reason)
        if started:
            self.get_logger().error(f"EMERGENCY STOP ({reason}): braking at "
                                    f"{self.motion.cfg.estop_frac:g} of Table 1's "
                                    "acceleration, then settling; engage refused until reset")
            if self.lifecycle_state() == "active":
                self.trigger_deactivate()  # the lifecycle follows: inactive
            self._publish_state()
        return started

    def _on_estop_service(self, req, resp):
        started = self.emergency_stop("service call")
        resp.success = True
        resp.message = (f"emergency stop: {self.motion.describe()}" if started else
                        f"emergency stop already {self.motion.describe()}")
        return resp

    def _on_estop_topic(self, msg) -> None:
        self.estop_pressed = bool(msg.data)
        if self.estop_pressed:
            self.emergency_stop(f"{ESTOP_TOPIC} true")

    def _on_reset_service(self, req, resp):
        if self.estop_pressed:
            resp.success = False
            resp.message = self.refuse_request("reset", f"{ESTOP_TOPIC} still reads true "
                                               "(release the stop first)")
            return resp
        try:
            self.motion.reset()
        except Refused as exc:
            resp.success = False
            resp.message = self.refuse_request("reset", str(exc))
            return resp
        self.get_logger().info("emergency stop reset: parked (engage with activate)")
        self._publish_state()
        resp.success, resp.message = True, "reset: parked"
        return resp

    def _on_handover_service(self, req, resp):
        """``~/handover``: obey the one other node that publishes setpoints now (a second
        simulator started to take over); refused when there is none or more than one (then
        name it with the ``source`` parameter)."""
        others = sorted(self.commander.publishers() - {self.commander.name})
        if len(others) != 1:
            resp.success = False
            resp.message = self.refuse_request("handover", (
                f"{len(others)} other nodes publish setpoints ({', '.join(others) or 'none'}); "
                "name the new commander with the parameter 'source'"))
            return resp
        res = self.set_parameters([Parameter("source", value=others[0])])[0]
        resp.success = res.successful
        resp.message = (f"obeying {others[0]}" if res.successful else
                        self.refuse_request("handover", res.reason))
        return resp

    def _publish_state(self) -> None:
        """The motion state on the latched topic, when it changed."""
        if self.motion.transitions != self._state_seen:
            self._state_seen = self.motion.transitions
            self._pub_state.publish(String(data=self.motion.describe()))
            if self.motion.engaged:
                self.not_engaged_logged = False

    def summary(self) -> str:
        """What the node did (for the log line at stop)."""
        s, st = self.emulator.stats, self.emulator.safety_stats()
        rejected = sum(self.rejected.values())
        ignored = self.commander.values()
        return (f"{s.ticks} ticks ({s.late_ticks} late), {self.received} setpoints received "
                f"({rejected} rejected, {ignored['ignored_messages']} ignored from other "
                f"publishers), {s.late_callbacks} late callbacks, {st['watchdog_trips']} "
                f"watchdog trips, {st['envelope_breaches']} envelope breaches; "
                f"{self.motion.describe()}")

    @property
    def rejected(self) -> dict[str, int]:
        """Rejected setpoints by reason."""
        return self.emulator.guard.rejected

    def _now_s(self) -> float:
        return self._clock_ns() * 1e-9

    # -- parameters -----------------------------------------------------------------------
    def _on_set(self, params) -> object:
        changes = {p.name: p.value for p in params}
        try:
            new, model = self._model_change(changes)
            safety = self._safety_change(changes)
            if "source" in changes:
                self.commander.hand_over(str(changes["source"]))
                self.emulator.hand_over(self._now_s())
        except (StewartError, TypeError, ValueError) as exc:
            return refuse(str(exc))
        if model is not None:
            try:
                emulator_budget(model, self.cfg.rate_hz, n=40,
                                settle_s=0.0).check("the new model")
            except StewartError as exc:
                return refuse(str(exc))
            self.cfg = new
            self.emulator.set_model(model)
            self.get_logger().info(f"model now {model.describe()}")
        if safety is not None:
            self.emulator.set_safety(safety)
            self.get_logger().info("safety limits updated")
        self.cfg = dataclasses.replace(self.cfg, frame_id=new.frame_id)
        if self._wire.frame_id != new.frame_id:
            self._wire = cv.Wire(new.frame_id)
        return accept()

    def _model_change(self, changes: dict) -> tuple[EmulatorConfig, Model | None]:
        cfg = self.cfg
        new = EmulatorConfig(
            model_path=str(changes.get("model", cfg.model_path)),
            fb_hz=float(changes.get("fb_hz", cfg.fb_hz)),
            tau_s=float(changes.get("tau_s", cfg.tau_s)),
            rate_hz=cfg.rate_hz,
            frame_id=str(changes.get("frame_id", cfg.frame_id)))
        touched = {"model", "fb_hz", "tau_s"} & set(changes)
        return new, (new.model() if touched else None)

    def _safety_change(self, changes: dict) -> SafetyConfig | None:
        touched = set(SAFETY_PARAMS) & set(changes)
        if not touched:
            return None
        values = {**self.safety_values, **{k: changes[k] for k in touched}}
        for k in ("host_pos_min", "host_pos_max", "host_vel_max", "host_acc_max"):
            if len(list(values[k])) != 6:
                raise ConfigError(f"{k} needs six values (surge .. yaw), got {len(values[k])}")
        safety = safety_from_values(values)
        self.safety_values = values
        return safety

    # -- data -----------------------------------------------------------------------------
    def _on_setpoint(self, data: bytes, info) -> None:
        self.received += 1
        if not self.commander.admit(SETPOINT_TOPIC, info):
            return
        if not self.motion.engaged:
            self.emulator.refuse("not_engaged")  # counted: rejected_not_engaged
            if not self.not_engaged_logged:
                self.not_engaged_logged = True
                self.get_logger().warning(f"setpoints refused while {self.motion.describe()}"
                                          " (engage with the lifecycle's activate)")
            return
        try:
            t_s, pose, qnorm = self._wire.pose_from_bytes(data)
        except (ValueError, OverflowError, FloatingPointError):
            t_s, pose, qnorm = float("nan"), None, float("nan")
        if pose is None or not self.emulator.push_setpoint(t_s, pose, qnorm, self._now_s()):
            if pose is None:
                self.callback_errors += 1
            return
        if self.emulator.started:
            self._on_tick()  # ticks that waited for this input run now, not at the next timer

    def _on_timer(self) -> None:
        if not self.emulator.started:  # the model's grid on the timer's (node_base)
            self.emulator.start(timer_call_s(self, self._timer))
        self._on_tick()
        if self.motion.transitions != self._state_seen:
            self._publish_state()

    def _on_tick(self) -> None:
        wire = self._wire
        for tick in self.emulator.advance_to(self._now_s()):
            t, p, v = tick.t_s, tick.pos, tick.vel
            t0 = time.perf_counter()
            self._pub_pose.publish(wire.pose_bytes(t, p))
            self._pub_twist.publish(wire.twist_bytes(t, p, v))
            self._pub_accel.publish(wire.accel_bytes(t, p, v, tick.acc))
            self.max_publish_s = max(self.max_publish_s, time.perf_counter() - t0)
            self.published += 1

    def _diag_values(self) -> dict:
        s = self.emulator.stats
        return {"rate_hz": self.cfg.rate_hz, "model": self.emulator.model.describe(),
                "ticks": s.ticks, "late_ticks": s.late_ticks,
                "late_callbacks": s.late_callbacks,
                "max_catchup_ticks": s.max_catchup_ticks, "underruns": s.underruns,
                "resyncs": s.resyncs, "setpoints_received": self.received,
                "published_per_topic": self.published,
                "max_publish_ms": round(1e3 * self.max_publish_s, 3),
                # the emulator's own longest stall (between two of its calls with a tick due)
                "max_stall_ms": round(1e3 * self.emulator.input_wait.max_gap_s, 1),
                "max_stall_end_s": round(self.emulator.input_wait.max_gap_end_s, 3),
                "stalls": self.emulator.input_wait.stalls,
                # the newest tick's stamp minus the clock: within a tick while it keeps up
                "model_time_drift_ms": round(1e3 * (self.emulator.model_time_s - self._now_s()),
                                             3),
                "callback_errors": self.callback_errors,
                "motion_state": self.motion.describe(),
                "lifecycle_state": self.lifecycle_state(),
                "estop_latched": int(self.motion.latched), "refused_requests": self.refusals,
                **self.commander.values(), **self.emulator.safety_stats()}

    def _diag_level(self) -> tuple[int, str]:
        """ERROR while the watchdog holds the output (or on a breach), WARN while limiting or
        when setpoints were rejected or limited since the last report, else OK."""
        st = self.emulator.safety_stats()
        counters = {k: v for k, v in st.items() if isinstance(v, int) and (
            k.startswith(("rejected_", "setpoint_", "limited_")))}
        fresh = sorted(k for k, v in counters.items() if v > self._level_seen.get(k, 0))
        self._level_seen = counters
        if self.motion.latched:
            return DiagnosticStatus.ERROR, f"emergency stop: {self.motion.describe()}"
        commander = self.commander.level()
        if commander is not None and commander[0] >= 2:  # ERROR: input refused as ambiguous
            return commander
        if st["envelope_breaches"]:
            return DiagnosticStatus.ERROR, f"{st['envelope_breaches']} envelope breaches"
        if st["watchdog_active"]:
            return DiagnosticStatus.ERROR, (f"watchdog: no setpoints for {st['starved_s']:.2f} s;"
                                            " output fading to / holding neutral")
        if commander is not None:
            return commander
        if st["limiting_now"] or fresh:
            what = ", ".join(fresh) or "tracking"
            return DiagnosticStatus.WARN, f"limiting/rejecting: {what}"
        return DiagnosticStatus.OK, self.motion.describe()


def main(args=None) -> int:
    return run_node(EmulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
