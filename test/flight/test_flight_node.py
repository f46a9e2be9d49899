"""flight_node on real DDS: JSBSim paced to the clock (its own grid, caught up by stepping
after a stall, never drifting), the pilot station's motion as ``sensor_msgs/Imu`` equal to
the flight stepped offline, the flight's data recorded, the start held for engaged, the end
held, a pilot's Joy driving the controls; the parameter file and the process."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, Joy
from std_msgs.msg import String

pytest.importorskip("jsbsim")

from stewart_emulator.core.flight import Flight, FlightConfig  # noqa: E402
from stewart_emulator.ros import conversions as cv  # noqa: E402
from stewart_emulator.ros.flight_node import PARAMS, FlightNode, main  # noqa: E402
from stewart_emulator.ros.motion_state import LATCHED_QOS, STATE_TOPIC  # noqa: E402
from stewart_emulator.ros.node_base import STREAM_QOS, parameter_values  # noqa: E402
from test.ros.helpers import ros_context, spin_for, spin_until  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


def p(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


class Sink(Node):
    """Collects the vehicle samples (stamp, 10 floats) and the flight data (stamp, dict)."""

    def __init__(self, ctx):
        super().__init__("sink", context=ctx)
        self.imu: list[tuple[float, list[float]]] = []
        self.data: list[tuple[float, dict]] = []
        self.create_subscription(Imu, "vehicle/imu", self._on_imu, STREAM_QOS)
        self.create_subscription(DiagnosticArray, "vehicle/flight", self._on_data, STREAM_QOS)

    def _on_imu(self, m):
        a, w, o = m.linear_acceleration, m.angular_velocity, m.orientation
        self.imu.append((cv.time_to_s(m.header.stamp),
                         [a.x, a.y, a.z, w.x, w.y, w.z, o.x, o.y, o.z, o.w]))

    def _on_data(self, m):
        (st,) = m.status
        assert st.name == "flight"
        self.data.append((cv.time_to_s(m.header.stamp),
                          {kv.key: float(kv.value) for kv in st.values}))


def offline(cfg: FlightConfig, n_steps: int) -> np.ndarray:
    """The same flight stepped without ROS: its state before and after each step."""
    f = Flight(cfg)
    rows = [f.imu_floats()]
    for _ in range(n_steps):
        f.step()
        rows.append(f.imu_floats())
    return np.array(rows)


def test_paced_to_the_clock_through_a_stall_and_equal_to_the_flight_offline():
    cfg = FlightConfig("c1723", duration_s=30.0)
    with ros_context() as (ctx, ex, add):
        node = add(FlightNode(context=ctx, flight=cfg, parameter_overrides=p(
            start_delay_s=0.25, data_rate_hz=10.0)))
        sink = add(Sink(ctx))
        spin_for(ex, 1.0)
        time.sleep(0.05)  # a 50 ms stall: the executor runs nothing
        spin_for(ex, 1.0)
        now = time.time()
        ex.spin_once(timeout_sec=0.0)
        values = node._diag_values()
    rate = node.rate_hz
    t = np.array([s for s, _ in sink.imu])
    k = np.round((t - t[0]) * rate)
    # every grid point once, in order: the stall's samples were caught up, not skipped
    np.testing.assert_array_equal(k, np.arange(len(t)))
    np.testing.assert_allclose(t - t[0], k / rate, atol=2e-6)  # stamps near 1.8e9 s: 0.2 us
    assert values["max_catchup_steps"] >= 5 and values["late_callbacks"] >= 1
    # model time is the clock's: the newest sample within two periods of now, and the
    # flight has flown exactly the time from its start stamp to the newest
    assert 0.0 <= now - t[-1] < 2.0 / rate
    start = node.signal_start_s
    assert start == pytest.approx(t[0] + 30 / rate, abs=1e-6)  # 0.25 s held: 30 ticks
    assert node.flight.model_time_s == pytest.approx(t[-1] - start, abs=1e-6)
    # the samples are the flight's, held at its first state before it starts
    vals = np.array([v for _, v in sink.imu])
    n_steps = node.flight.steps
    ref = offline(cfg, n_steps)
    np.testing.assert_array_equal(vals[:31], np.repeat(ref[:1], 31, axis=0))
    np.testing.assert_array_equal(vals[30:], ref)
    # the flight data: on the same clock, every 12th step (10 Hz of 120), JSBSim's time
    data_t = np.array([s for s, _ in sink.data])
    assert len(data_t) >= 15
    np.testing.assert_allclose(np.diff(data_t), 12 / rate, atol=2e-6)
    for s, d in sink.data:
        assert d["flight_time_s"] == pytest.approx(s - start, abs=1e-6)
        assert {"altitude_msl_m", "airspeed_cas_m_s", "throttle_cmd_norm"} <= set(d)


def test_starts_once_engaged_and_holds_its_last_state_at_the_end():
    with ros_context() as (ctx, ex, add):
        node = add(FlightNode(context=ctx, flight=FlightConfig("rudder_kick", duration_s=0.5),
                              parameter_overrides=p(start_delay_s=0.0, wait_for_engaged=True,
                                                    wait_for_subscribers=1)))
        sink = add(Sink(ctx))
        state = add(Node("motion_base", context=ctx))
        pub = state.create_publisher(String, STATE_TOPIC, LATCHED_QOS)
        pub.publish(String(data="engaging"))
        spin_for(ex, 0.5)
        assert sink.imu == [] and node.signal_start_s is None  # not engaged: nothing
        t_engaged = time.time()
        pub.publish(String(data="engaged"))
        assert spin_until(ex, lambda: node.finished, 3.0)
        spin_for(ex, 0.3)
    assert node.signal_start_s >= t_engaged - 0.01
    assert node.flight.model_time_s == pytest.approx(0.5, abs=node.dt_s)
    assert node.flight_end_s - node.signal_start_s == pytest.approx(node.flight.model_time_s,
                                                                    abs=1e-6)
    assert node.flight.ended_by == "its duration"
    t = np.array([s for s, _ in sink.imu])
    vals = np.array([v for _, v in sink.imu])
    after = t > node.flight_end_s + 1e-6
    assert after.sum() >= 20  # still published, on the grid ...
    np.testing.assert_array_equal(vals[after], np.repeat(vals[~after][-1:], after.sum(), 0))
    assert sink.data[-1][0] == pytest.approx(node.flight_end_s, abs=1e-6)  # ... data: once


def test_a_pilot_on_a_joystick_drives_the_controls():
    cfg = FlightConfig("", aircraft="c172x", initialize="reset_at_rest", duration_s=60.0)
    with ros_context() as (ctx, ex, add):
        node = add(FlightNode(context=ctx, flight=cfg, parameter_overrides=p(
            start_delay_s=0.0, joy_topic="joy")))
        sink = add(Sink(ctx))
        pilot = add(Node("pilot", context=ctx))
        pub = pilot.create_publisher(Joy, "joy", 10)
        spin_for(ex, 0.3)
        assert spin_until(ex, lambda: pub.get_subscription_count() >= 1, 2.0)
        pub.publish(Joy(axes=[0.3, -0.2, 0.1, 0.8]))
        assert spin_until(ex, lambda: node.joy_received >= 1, 2.0)
        spin_for(ex, 0.3)
    d = sink.data[-1][1]
    assert d["aileron_cmd_norm"] == pytest.approx(0.3)
    assert d["elevator_cmd_norm"] == pytest.approx(-0.2)
    assert d["rudder_cmd_norm"] == pytest.approx(0.1)
    assert d["throttle_cmd_norm"] == pytest.approx(0.5 + 0.5 * 0.8)
    assert sink.data[0][1]["throttle_cmd_norm"] == pytest.approx(0.0)  # before the pilot


def _file_values() -> dict:
    doc = yaml.safe_load((REPO / "config" / "params" / "flight_node.yaml").read_text())
    assert list(doc) == ["/**"]
    return doc["/**"]["ros__parameters"]


def test_params_file_holds_every_default_and_equals_p_flags(tmp_path):
    assert _file_values() == {q.name: q.default for q in PARAMS}
    changed = {"script": "rudder_kick", "duration_s": 2.0, "start_delay_s": 0.5,
               "data_rate_hz": 5.0, "joy_axes": ["fcs/aileron-cmd-norm"], "joy_gains": [2.0],
               "joy_offsets": [0.1]}
    user = tmp_path / "flight.yaml"
    user.write_text(yaml.safe_dump({"/**": {"ros__parameters": {**_file_values(), **changed}}}))
    flags = []
    for key, value in changed.items():
        text = yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...")
        flags += ["-p", f"{key}:={text.strip()}"]
    with ros_context() as (ctx, _, add):
        shipped = add(FlightNode(name="a", context=ctx, cli_args=[
            "--ros-args", "--params-file", str(REPO / "config/params/flight_node.yaml")]))
        plain = add(FlightNode(name="b", context=ctx))
        from_file = add(FlightNode(name="c", context=ctx, cli_args=[
            "--ros-args", "--params-file", str(user)]))
        from_flags = add(FlightNode(name="d", context=ctx, cli_args=["--ros-args", *flags]))
        vals = [parameter_values(n) for n in (shipped, plain, from_file, from_flags)]
        assert from_file.flight.aircraft_name == "737"
        assert from_file.flight.planned_duration_s == 2.0
    assert vals[0] == vals[1]
    assert vals[2] == vals[3]
    for key, value in changed.items():
        assert vals[2][key] == value != vals[1][key]


def test_help_and_a_bad_script_in_its_own_process(capsys):
    assert main(["flight_node", "--help"]) == 0
    out = capsys.readouterr().out
    assert "joy_axes" in out and "config/params/flight_node.yaml" in out
    proc = subprocess.run([sys.executable, "-m", "stewart_emulator.ros.flight_node",
                           "--ros-args", "-p", "script:=no_such_script"], cwd=REPO,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("error: no JSBSim script")
