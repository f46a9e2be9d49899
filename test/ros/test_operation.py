"""The motion base as an operator runs it, on real DDS (issue 24, docs/operation.md).

One commander: a rogue publisher on the setpoint topic leaves the platform where the
commander puts it, and is named; a handover by a real parameter service call cross-fades.
Lifecycle: every transition through the real ``lifecycle_msgs`` services and the motion it
makes (inside Table 1: peak speed and acceleration per DOF from the published twist and
accel); the emergency stop from engaged, engaging and parking; every refused request
answered, the node alive afterwards.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from stewart_emulator.core.model import Model
from stewart_emulator.core.safety.limits import MPI_AXIS_LIMITS
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.imu_node import ImuNode
from stewart_emulator.ros.motion_state import ESTOP_TOPIC, LATCHED_QOS, STATE_TOPIC
from test.ros.helpers import ros_context, spin_for, spin_until

RATE_HZ = 200.0
VEL_MAX = np.asarray(MPI_AXIS_LIMITS.vel_max)
ACC_MAX = np.asarray(MPI_AXIS_LIMITS.acc_max)
SETTLED_HEAVE = -0.22


def p(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


class Probe(Node):
    """Watches the platform (pose, twist, accel), the state topic and the emulator's
    diagnostics, and sends what an operator sends (services, the e-stop topic)."""

    def __init__(self, context, name: str = "operator") -> None:
        super().__init__(name, context=context)
        self.poses, self.vels, self.accs, self.states, self.diags = [], [], [], [], []
        self.create_subscription(PoseStamped, "/stewart/platform/pose", self._pose, 5000)
        self.create_subscription(TwistStamped, "/stewart/platform/twist", self._twist, 5000)
        self.create_subscription(AccelStamped, "/stewart/platform/accel", self._acc, 5000)
        self.create_subscription(String, STATE_TOPIC, lambda m: self.states.append(
            (time.monotonic(), m.data)), LATCHED_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._diag, 50)
        self.estop_pub = self.create_publisher(Bool, ESTOP_TOPIC, LATCHED_QOS)
        self.change = self.create_client(ChangeState, "/emulator_node/change_state")
        self.get = self.create_client(GetState, "/emulator_node/get_state")
        self.estop = self.create_client(Trigger, "/emulator_node/estop")
        self.reset = self.create_client(Trigger, "/emulator_node/reset")
        self.set_params = self.create_client(SetParameters, "/emulator_node/set_parameters")
        self.handover = self.create_client(Trigger, "/emulator_node/handover")

    def _pose(self, m):
        t, pose, _ = cv.msg_to_pose(m)
        self.poses.append((t, pose))

    def _twist(self, m):
        self.vels.append(cv.vec6_from_twist(m))

    def _acc(self, m):
        self.accs.append(cv.vec6_from_accel(m))

    def _diag(self, m):
        for st in m.status:
            if st.name.endswith("emulator_node"):
                self.diags.append((int.from_bytes(st.level, "little") if isinstance(
                    st.level, bytes) else int(st.level), st.message,
                    {kv.key: kv.value for kv in st.values}))

    def heave_since(self, t0_s: float) -> np.ndarray:
        return np.array([[t, x[2]] for t, x in self.poses if t >= t0_s])


def call(ex, client, request, timeout_s: float = 5.0):
    """A real service call, spun on the test's executor; the response (fails on timeout)."""
    assert spin_until(ex, client.service_is_ready, 10.0), client.srv_name
    fut = client.call_async(request)
    assert spin_until(ex, fut.done, timeout_s), f"no answer from {client.srv_name}"
    return fut.result()


def transition(ex, probe, tid: int) -> bool:
    return call(ex, probe.change, ChangeState.Request(transition=Transition(id=tid))).success


def lifecycle_label(ex, probe) -> str:
    return call(ex, probe.get, GetState.Request()).current_state.label


def assert_inside_table1(probe, since_s: float, until_s: float = np.inf) -> tuple:
    """Peak |v| and |a| per DOF of what was published in [since, until]: inside Table 1."""
    v = np.array([x for t, x in probe.vels if since_s <= t <= until_s])
    a = np.array([x for t, x in probe.accs if since_s <= t <= until_s])
    assert len(v) and len(a)
    pv, pa = np.abs(v).max(axis=0), np.abs(a).max(axis=0)
    assert np.all(pv <= VEL_MAX + 1e-9), pv
    assert np.all(pa <= ACC_MAX + 1e-9), pa
    return pv, pa


def first_time(probe, since_s: float, cond) -> float | None:
    return next((t for t, x in probe.poses if t >= since_s and cond(x)), None)


@pytest.fixture
def manual():
    """An emulator that waits for the operator (autostart false), and the operator."""
    with ros_context() as (ctx, ex, add):
        emu = add(EmulatorNode(context=ctx, parameter_overrides=p(
            rate_hz=RATE_HZ, autostart=False)))
        probe = add(Probe(ctx))
        assert spin_until(ex, lambda: emu._pub_pose.get_subscription_count() >= 1
                          and probe.change.service_is_ready(), 10.0)
        yield ex, emu, probe


def test_lifecycle_transitions_and_their_motion(manual):
    ex, emu, probe = manual
    assert lifecycle_label(ex, probe) == "unconfigured"
    spin_for(ex, 0.2)
    assert abs(probe.poses[-1][1][2] - SETTLED_HEAVE) < 1e-12  # unconfigured: settled
    # engage while unconfigured: refused (not a transition from there), the node answers on
    assert not transition(ex, probe, Transition.TRANSITION_ACTIVATE)
    assert lifecycle_label(ex, probe) == "unconfigured"
    assert transition(ex, probe, Transition.TRANSITION_CONFIGURE)
    assert lifecycle_label(ex, probe) == "inactive" and emu.motion.state == "parked"
    # a setpoint while parked: refused (counted), nothing moves
    pub = probe.create_publisher(PoseStamped, "/stewart/setpoint", 100)
    assert spin_until(ex, lambda: pub.get_subscription_count() >= 1, 5.0)
    for k in range(20):
        pub.publish(cv.pose_to_msg(time.time(), np.r_[0, 0, 0.05, 0, 0, 0], "platform_neutral"))
        spin_for(ex, 0.005)
    spin_for(ex, 0.1)
    assert emu.rejected["not_engaged"] >= 15
    assert abs(probe.poses[-1][1][2] - SETTLED_HEAVE) < 1e-12
    probe.destroy_publisher(pub)
    # engage: the rise from settled to neutral, inside Table 1
    t_engage = probe.poses[-1][0]
    assert transition(ex, probe, Transition.TRANSITION_ACTIVATE)
    assert lifecycle_label(ex, probe) == "active"
    assert spin_until(ex, lambda: emu.motion.engaged, 10.0)
    spin_for(ex, 0.1)
    t_neutral = first_time(probe, t_engage, lambda x: abs(x[2]) < 1e-9)
    rise_s = t_neutral - t_engage
    # the quintic profile at half of Table 1's 0.3 m/s: 1.875 * 0.22 / 0.15 = 2.75 s
    assert 2.7 < rise_s < 2.85, rise_s
    pv, pa = assert_inside_table1(probe, t_engage)
    assert 0.14 < pv[2] <= 0.15 + 1e-6 and pa[2] < 0.5 * ACC_MAX[2]
    assert any(s == "engaging" for _, s in probe.states) and probe.states[-1][1] == "engaged"
    # activate while active: refused, the node lives on and answers
    assert not transition(ex, probe, Transition.TRANSITION_ACTIVATE)
    assert lifecycle_label(ex, probe) == "active" and emu.refusals >= 2
    # park: back to settled
    t_park = probe.poses[-1][0]
    assert transition(ex, probe, Transition.TRANSITION_DEACTIVATE)
    assert spin_until(ex, lambda: emu.motion.state == "parked", 10.0)
    spin_for(ex, 0.1)
    t_settled = first_time(probe, t_park, lambda x: abs(x[2] - SETTLED_HEAVE) < 1e-9)
    assert 2.7 < t_settled - t_park < 2.9
    assert_inside_table1(probe, t_park)
    assert lifecycle_label(ex, probe) == "inactive"
    # cleanup, then shutdown
    assert transition(ex, probe, Transition.TRANSITION_CLEANUP)
    assert lifecycle_label(ex, probe) == "unconfigured"
    assert transition(ex, probe, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert lifecycle_label(ex, probe) == "finalized" and emu.done
    # the state went to /diagnostics too
    spin_for(ex, 1.1)
    assert any(d[2].get("lifecycle_state") == "finalized" for d in probe.diags)


def _engage(ex, emu, probe):
    assert transition(ex, probe, Transition.TRANSITION_CONFIGURE)
    assert transition(ex, probe, Transition.TRANSITION_ACTIVATE)


def _stop_measured(ex, emu, probe, t_stop: float) -> dict:
    """After an emergency stop at ``t_stop``: time to rest, peak deceleration, then settled
    and latched."""
    assert spin_until(ex, lambda: emu.motion.phase == "latched", 15.0)
    spin_for(ex, 0.1)
    v = [(t, x) for t, x in probe.vels if t >= t_stop]
    rest = next(t for t, x in v if np.all(np.abs(x) < 1e-9))
    pv, pa = assert_inside_table1(probe, t_stop)
    assert abs(probe.poses[-1][1][2] - SETTLED_HEAVE) < 1e-9
    assert lifecycle_label(ex, probe) == "inactive"
    print(f"emergency stop: at rest {1e3 * (rest - t_stop):.0f} ms after the request, peak "
          f"|a| {np.round(pa, 3).tolist()} m/s^2 (rad/s^2), peak |v| {np.round(pv, 3).tolist()}")
    return {"time_to_rest_s": rest - t_stop, "peak_acc": pa}


def _refuse_then_reset(ex, emu, probe):
    # engage during the stop: refused
    assert not transition(ex, probe, Transition.TRANSITION_ACTIVATE)
    assert emu.motion.latched and lifecycle_label(ex, probe) == "inactive"
    # the stop is released and reset: parked; then engage works
    probe.estop_pub.publish(Bool(data=False))
    assert spin_until(ex, lambda: not emu.estop_pressed, 5.0)
    r = call(ex, probe.reset, Trigger.Request())
    assert r.success, r.message
    assert emu.motion.state == "parked"
    assert transition(ex, probe, Transition.TRANSITION_ACTIVATE)
    assert spin_until(ex, lambda: emu.motion.state == "engaging", 2.0)


def test_emergency_stop_from_engaged_by_service(manual):
    ex, emu, probe = manual
    _engage(ex, emu, probe)
    assert spin_until(ex, lambda: emu.motion.engaged, 10.0)
    # the platform moving: a commander's heave sine
    pub = probe.create_publisher(PoseStamped, "/stewart/setpoint", 1000)
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        now = time.time()
        pub.publish(cv.pose_to_msg(now, np.r_[0, 0, 0.1 * np.sin(2 * np.pi * 0.5 * now),
                                               0, 0, 0], "platform_neutral"))
        spin_for(ex, 0.005)
    moving = np.abs(probe.vels[-1][1][2])
    t_stop = probe.poses[-1][0]
    r = call(ex, probe.estop, Trigger.Request())
    assert r.success and "emergency stop" in r.message
    # a second press changes nothing
    assert call(ex, probe.estop, Trigger.Request()).success
    # setpoints keep coming: ignored while stopped
    for _ in range(20):
        pub.publish(cv.pose_to_msg(time.time(), np.r_[0, 0, 0.1, 0, 0, 0], "platform_neutral"))
        spin_for(ex, 0.005)
    m = _stop_measured(ex, emu, probe, t_stop)
    # braking at 0.9 of Table 1's 2 m/s^2: v / 1.8 s to rest (plus a tick and the call)
    assert m["peak_acc"][2] <= 0.9 * ACC_MAX[2] + 1e-9
    assert m["time_to_rest_s"] < moving / 1.8 + 0.2
    # while latched the reset refuses once the button still reads pressed
    probe.estop_pub.publish(Bool(data=True))
    assert spin_until(ex, lambda: emu.estop_pressed, 5.0)
    r = call(ex, probe.reset, Trigger.Request())
    assert not r.success and "still reads true" in r.message
    _refuse_then_reset(ex, emu, probe)
    spin_for(ex, 1.1)
    assert any(d[0] == 2 and "emergency stop" in d[1] for d in probe.diags)


def test_emergency_stop_from_engaging_by_topic(manual):
    ex, emu, probe = manual
    _engage(ex, emu, probe)
    spin_for(ex, 1.2)  # half way up, at speed
    assert emu.motion.state == "engaging" and abs(probe.vels[-1][1][2]) > 0.1
    t_stop = probe.poses[-1][0]
    probe.estop_pub.publish(Bool(data=True))  # the latched button
    assert spin_until(ex, lambda: emu.motion.state == "estop", 2.0)
    m = _stop_measured(ex, emu, probe, t_stop)
    assert m["time_to_rest_s"] < 0.15 / 1.8 + 0.2
    _refuse_then_reset(ex, emu, probe)


def test_emergency_stop_from_parking(manual):
    ex, emu, probe = manual
    _engage(ex, emu, probe)
    assert spin_until(ex, lambda: emu.motion.engaged, 10.0)
    assert transition(ex, probe, Transition.TRANSITION_DEACTIVATE)
    spin_for(ex, 1.2)
    assert emu.motion.state == "parking"
    t_stop = probe.poses[-1][0]
    r = call(ex, probe.estop, Trigger.Request())
    assert r.success
    m = _stop_measured(ex, emu, probe, t_stop)
    assert m["time_to_rest_s"] < 0.15 / 1.8 + 0.2
    # a reset while nothing is latched, after this one: refused
    _refuse_then_reset(ex, emu, probe)
    r = call(ex, probe.reset, Trigger.Request())
    assert not r.success and "no emergency stop" in r.message


class Rogue(Node):
    """A second publisher on the setpoint topic: a constant +8 cm heave at 100 Hz, stamped
    on the clock, while ``on``."""

    def __init__(self, context) -> None:
        super().__init__("rogue", context=context)
        self.pub = self.create_publisher(PoseStamped, "/stewart/setpoint", 1000)
        self.on = False
        self.sent = 0
        self.create_timer(0.01, self._tick)

    def _tick(self):
        if self.on:
            self.pub.publish(cv.pose_to_msg(time.time(), np.r_[0, 0, 0.08, 0, 0, 0],
                                            "platform_neutral"))
            self.sent += 1


def commander_reference(cmd: CommandNode, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """The platform the commander alone asks for: its own setpoint stream (stamps and poses
    of every sample it published) through the model offline."""
    k = np.arange(cmd.published)
    t = cmd._t0 + k / cmd.rate_hz
    u = np.array([cmd._pose_at(int(i)) for i in k])
    y, _, _ = model.simulate(t - t[0], u)
    return t, y


def test_rogue_publisher_moves_nothing_and_is_named():
    model = Model.reduced(5.0, 0.035)
    sig = default_multisine("heave", period_s=8.0, n_periods=2, fade_s=1.0)
    with ros_context() as (ctx, ex, add):
        emu = add(EmulatorNode(context=ctx, model=model, parameter_overrides=p(
            rate_hz=RATE_HZ)))
        probe = add(Probe(ctx))
        rogue = add(Rogue(ctx))
        cmd = add(CommandNode(context=ctx, signal=sig, parameter_overrides=p(
            rate_hz=RATE_HZ, start_delay_s=0.5, wait_for_subscribers=1,
            wait_for_engaged=True)))
        assert spin_until(ex, lambda: cmd.signal_start_s is not None, 15.0)
        spin_for(ex, 3.0)
        rogue.on = True
        t_on = time.time()
        spin_for(ex, 8.0)
        rogue.on = False
        t_off = time.time()
        assert spin_until(ex, lambda: cmd.finished, sig.duration_s + 10.0)
        spin_for(ex, 1.2)
        values = emu._diag_values()
    assert rogue.sent >= 700
    assert emu.commander.name == "/command_node"
    ignored = emu.commander.ignored["/rogue"]
    assert ignored.messages == rogue.sent or ignored.messages >= rogue.sent - 2
    assert "/rogue" in values["ignored_publishers"] and values["ignored_messages"] >= 700
    # the platform over the rogue's window: where the commander puts it
    t_ref, y_ref = commander_reference(cmd, model)
    pose = np.array([[t, *x] for t, x in probe.poses])
    w = (pose[:, 0] >= t_on) & (pose[:, 0] <= t_off + 0.1)
    ref = np.interp(pose[w, 0], t_ref, y_ref[:, 2])
    err = pose[w, 3] - ref
    assert np.abs(err).max() < 1e-3, np.abs(err).max()  # the line: under 1 mm
    assert np.abs(err).max() < 1e-5  # in fact the commander's stream alone, exactly
    # jitter (rms second difference) unchanged: the platform's against the reference's
    jit = np.sqrt(np.mean(np.diff(pose[w, 3], 2) ** 2))
    jit_ref = np.sqrt(np.mean(np.diff(ref, 2) ** 2))
    assert abs(jit / jit_ref - 1.0) < 0.02, (jit, jit_ref)
    # named on /diagnostics (WARN while the rogue publishes), no watchdog, nothing rejected
    warn = [d for d in probe.diags if d[0] == 1 and "/rogue" in d[1]]
    assert warn, [d[:2] for d in probe.diags]
    assert values["watchdog_trips"] == 0 or all(
        float(t) > cmd.signal_start_s + sig.duration_s
        for t in str(values["watchdog_trip_times_s"]).split(",") if t)
    assert sum(v for k, v in emu.rejected.items() if k != "not_engaged") == 0


def set_source(ex, probe, name: str):
    req = SetParameters.Request(parameters=[ParameterMsg(name="source", value=ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value=name))])
    return call(ex, probe.set_params, req).results[0]


class Holder(Node):
    """A commander that holds one pose at 200 Hz."""

    def __init__(self, context, name: str, heave: float) -> None:
        super().__init__(name, context=context)
        self.pub = self.create_publisher(PoseStamped, "/stewart/setpoint", 1000)
        self.heave = heave
        self.create_timer(0.005, lambda: self.pub.publish(cv.pose_to_msg(
            time.time(), np.r_[0, 0, self.heave, 0, 0, 0], "platform_neutral")))


def test_handover_by_service_crossfades_and_a_handover_to_nobody_is_refused():
    with ros_context() as (ctx, ex, add):
        emu = add(EmulatorNode(context=ctx, parameter_overrides=p(
            rate_hz=RATE_HZ, source="/holder_a")))
        probe = add(Probe(ctx))
        add(Holder(ctx, "holder_a", 0.02))
        add(Holder(ctx, "holder_b", -0.03))
        assert spin_until(ex, lambda: emu.motion.engaged, 10.0)
        spin_for(ex, 1.5)
        assert abs(probe.poses[-1][1][2] - 0.02) < 1e-4  # obeys a, ignores b
        assert "/holder_b" in emu.commander.ignored
        r = set_source(ex, probe, "/nobody")
        assert not r.successful and "publishes nothing" in r.reason
        r = set_source(ex, probe, "holder_b")
        assert not r.successful and "fully qualified" in r.reason
        t_h = probe.poses[-1][0]
        # (the limiter brought the engaged platform onto holder_a's pose: a step at
        # engagement; across the handover it is never needed)
        limited = emu.emulator.safety_stats()["limited_ticks"]
        r = set_source(ex, probe, "/holder_b")
        assert r.successful, r.reason
        spin_for(ex, 1.5)
        assert emu.commander.name == "/holder_b" and "/holder_a" in emu.commander.ignored
        limited = emu.emulator.safety_stats()["limited_ticks"] - limited
        # ~/handover (Trigger): to the one other publisher; with two others it is refused
        holder_c = add(Holder(ctx, "holder_c", 0.01))
        assert spin_until(ex, lambda: "/holder_c" in emu.commander.publishers(), 5.0)
        r = call(ex, probe.handover, Trigger.Request())
        assert not r.success and "2 other nodes" in r.message, r.message
        ex.remove_node(holder_c)
        holder_c.destroy_node()
        assert spin_until(ex, lambda: "/holder_c" not in emu.commander.publishers(), 5.0)
        r = call(ex, probe.handover, Trigger.Request())
        assert r.success and "/holder_a" in r.message, r.message
        assert emu.commander.name == "/holder_a"
        spin_for(ex, 1.5)
        assert abs(probe.poses[-1][1][2] - 0.02) < 1e-4
    h = probe.heave_since(t_h)
    h = h[h[:, 0] <= t_h + 1.5]
    assert abs(h[-1, 1] + 0.03) < 1e-4  # follows b
    # smooth: speed and acceleration inside Table 1, the limiter never needed
    assert_inside_table1(probe, t_h)
    assert limited == 0, (limited, emu.emulator.limiter.stats.by_reason, emu.rejected, emu.emulator.guard.limited)
    # it took the cross-fade's time (0.5 s ramp through the 5 Hz filter), not a tick
    t_half = h[np.argmax(h[:, 1] < -0.005), 0]
    assert 0.2 < t_half - t_h < 0.8


def test_imu_obeys_one_platform_publisher():
    """imu_node's platform input: a second node publishing poses is ignored and named."""
    with ros_context() as (ctx, ex, add):
        emu = add(EmulatorNode(context=ctx, parameter_overrides=p(rate_hz=RATE_HZ)))
        imu = add(ImuNode(context=ctx, parameter_overrides=p(rate_hz=RATE_HZ,
                                                             profile="ideal")))
        rogue = add(Node("fake_platform", context=ctx))
        pub = rogue.create_publisher(PoseStamped, "/stewart/platform/pose", 1000)
        assert spin_until(ex, lambda: emu.motion.engaged
                          and pub.get_subscription_count() >= 1, 10.0)
        spin_for(ex, 0.5)
        for _ in range(100):
            pub.publish(cv.pose_to_msg(time.time(), np.r_[0, 0, 0.2, 0, 0, 0], "x"))
            spin_for(ex, 0.005)
        spin_for(ex, 0.3)
    assert imu.commander.name == "/emulator_node"
    assert imu.commander.ignored["/fake_platform"].messages >= 95


def test_cueing_node_obeys_one_vehicle_publisher():
    """cueing_node's vehicle input: a second node publishing vehicle motion is ignored and
    named; the washout sees only the first."""
    from sensor_msgs.msg import Imu

    from stewart_emulator.ros.cueing_node import CueingNode

    def imu(fz: float) -> Imu:
        return cv.imu_to_msg(time.time(), np.r_[0.0, 0.0, fz], np.zeros(3),
                             np.r_[0.0, 0.0, 0.0, 1.0], "vehicle_prp", 0.0, 0.0)

    with ros_context() as (ctx, ex, add):
        cue = add(CueingNode(context=ctx, parameter_overrides=p(rate_hz=RATE_HZ)))
        sim = add(Node("flight_sim", context=ctx))
        other = add(Node("other_sim", context=ctx))
        pubs = [n.create_publisher(Imu, "/vehicle/imu", 1000) for n in (sim, other)]
        assert spin_until(ex, lambda: all(q.get_subscription_count() for q in pubs), 10.0)
        pubs[0].publish(imu(9.81))
        spin_for(ex, 0.1)
        for _ in range(100):
            pubs[0].publish(imu(9.81))
            pubs[1].publish(imu(20.0))  # a 1 g surge of heave: would be a strong cue
            spin_for(ex, 0.005)
        spin_for(ex, 0.2)
        values = cue._diag_values()
    assert cue.commander.name == "/flight_sim"
    assert cue.commander.ignored["/other_sim"].messages == 100
    assert "/other_sim: 100" in values["ignored_publishers"]
    assert values["received"] == 101  # the washout's input: the commander's samples only


def test_without_publisher_identity_two_publishers_are_refused_not_mixed():
    """Under rclpy's own executor no GID comes with a message: while two nodes publish
    setpoints the emulator takes none (ERROR), and takes them again once one is left."""
    with ros_context(kind="single") as (ctx, ex, add):
        emu = add(EmulatorNode(context=ctx, parameter_overrides=p(rate_hz=RATE_HZ)))
        a = add(Holder(ctx, "holder_a", 0.02))
        add(Holder(ctx, "holder_b", -0.03))
        assert spin_until(ex, lambda: emu.motion.engaged, 15.0)
        spin_for(ex, 1.0)
        assert emu.commander.ambiguous > 50 and emu.emulator.guard.accepted == 0
        assert emu._diag_level()[0] == 2
        assert abs(emu.emulator._last.pos[2]) < 1e-12  # neutral: nothing taken
        ex.remove_node(a)
        a.destroy_node()
        spin_for(ex, 1.5)
        assert emu.emulator.guard.accepted > 50
        assert abs(emu.emulator._last.pos[2] + 0.03) < 2e-3  # the one left
