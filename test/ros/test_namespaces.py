"""Namespaces: every node's topics are relative, so ``-r __ns:=/NS`` moves them all; with no
namespace they are the interface's ``/stewart/...`` names (what the runner records)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu

from stewart_emulator.core.signals import default_multisine
from stewart_emulator.io.bag import list_topics, read_topic
from stewart_emulator.ros import conversions as cv
from stewart_emulator.ros.analyser_node import AnalyserNode
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.imu_node import ImuNode
from stewart_emulator.ros.node_base import STREAM_QOS
from stewart_emulator.ros.player_node import PlayerNode
from stewart_emulator.ros.recorder_node import RecorderNode
from stewart_emulator.ros.runner import PIPELINE_TOPICS
from test.ros.helpers import ros_context, spin_for, spin_until

RATE_HZ = 100.0
#: The interface's topics (INTERFACE.md) and the analyser's own.
INTERFACE = {"/stewart/setpoint", "/stewart/platform/pose", "/stewart/platform/twist",
             "/stewart/platform/accel", "/stewart/imu/data", "/diagnostics",
             "/stewart/analysis/describing_function",
             # the motion base's state and its e-stop input (docs/operation.md)
             "/stewart/motion_base/state", "/stewart/estop"}
GRAPH_WIDE = {"/diagnostics", "/parameter_events", "/rosout", "/clock"}


def ns_args(ns: str | None) -> list[str]:
    return ["--ros-args", "-r", f"__ns:={ns}"] if ns else []


def all_nodes(ctx, add, ns, tmp_path, bag):
    p = Parameter
    return [add(cls(context=ctx, cli_args=ns_args(ns), parameter_overrides=over))
            for cls, over in ((CommandNode, []), (EmulatorNode, []), (ImuNode, []),
                              (AnalyserNode, []),
                              (RecorderNode, [p("output", value=str(tmp_path / f"r{ns}"))]),
                              (PlayerNode, [p("bag", value=str(bag))]))]


def topic_names(nodes) -> set[str]:
    return ({pub.topic_name for n in nodes for pub in n.publishers}
            | {sub.topic_name for n in nodes for sub in n.subscriptions})


def test_names_resolve_to_the_interface_and_move_with_the_namespace(tmp_path):
    from stewart_emulator.io.bag import BagWriter

    bag = tmp_path / "src"
    with BagWriter(bag) as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped",
                       np.array([1, 2], dtype=np.int64) * 10**9, np.zeros((2, 6)), "x")
    with ros_context() as (ctx, _, add):
        plain = topic_names(all_nodes(ctx, add, None, tmp_path, bag))
        moved = all_nodes(ctx, add, "/sim2", tmp_path, bag)
        sim2 = topic_names(moved)
        wanted = moved[4].wanted
    assert plain - GRAPH_WIDE == INTERFACE - {"/diagnostics"}
    assert set(PIPELINE_TOPICS) <= plain  # what the in-process runner records
    assert sim2 - GRAPH_WIDE == {"/sim2" + t for t in INTERFACE - {"/diagnostics"}}
    assert "/diagnostics" in sim2  # stays absolute (one graph-wide aggregator)
    assert set(wanted) == {"/sim2/stewart/setpoint", "/sim2/stewart/platform/pose",
                           "/sim2/stewart/platform/twist", "/sim2/stewart/platform/accel",
                           "/sim2/stewart/imu/data", "/sim2/stewart/imu/raw", "/diagnostics"}


class Probe(Node):
    """Listens to both namespaces' platform and IMU outputs, and to the un-namespaced names."""

    def __init__(self, **kwargs) -> None:
        super().__init__("ns_probe", **kwargs)
        self.poses = {k: [] for k in ("/a", "/b", "")}
        self.imu = {k: [] for k in ("/a", "/b", "")}
        for ns in self.poses:
            self.create_subscription(PoseStamped, f"{ns}/stewart/platform/pose",
                                     lambda m, k=ns: self.poses[k].append(cv.msg_to_pose(m)[1]),
                                     STREAM_QOS)
            self.create_subscription(Imu, f"{ns}/stewart/imu/data",
                                     lambda m, k=ns: self.imu[k].append(m), STREAM_QOS)


def test_two_namespaced_pipelines_in_one_graph_do_not_cross(tmp_path):
    """/a drives heave, /b drives pitch, on one executor and real DDS: each emulator, IMU and
    recorder sees only its own namespace's traffic."""
    sig = {"/a": default_multisine("heave", period_s=2.0, n_periods=3, fade_s=0.5,
                                   lines=[1, 3]),
           "/b": default_multisine("pitch", period_s=2.0, n_periods=3, fade_s=0.5,
                                   lines=[1, 3])}
    p = Parameter
    with ros_context() as (ctx, ex, add):
        probe = add(Probe(context=ctx))
        nodes = {}
        for ns in ("/a", "/b"):
            args = ns_args(ns)
            nodes[ns] = dict(
                rec=add(RecorderNode(context=ctx, cli_args=args, parameter_overrides=[
                    p("output", value=str(tmp_path / ns[1:])),
                    p("topics", value=["stewart/setpoint", "stewart/platform/pose"])])),
                emu=add(EmulatorNode(context=ctx, cli_args=args,
                                     parameter_overrides=[p("rate_hz", value=RATE_HZ)])),
                imu=add(ImuNode(context=ctx, cli_args=args, parameter_overrides=[
                    p("rate_hz", value=RATE_HZ), p("profile", value="ideal")])))
        assert spin_until(ex, lambda: all(len(n["rec"].subscribed) == 2
                                          for n in nodes.values()), 15.0)
        for ns in ("/a", "/b"):
            nodes[ns]["cmd"] = add(CommandNode(
                context=ctx, cli_args=ns_args(ns), signal=sig[ns], parameter_overrides=[
                    p("rate_hz", value=RATE_HZ), p("start_delay_s", value=0.2),
                    p("wait_for_subscribers", value=2), p("wait_for_engaged", value=True)]))
        assert spin_until(ex, lambda: all(n["cmd"].published > 150 for n in nodes.values()),
                          20.0)
        spin_for(ex, 0.3)
        for n in nodes.values():
            n["rec"].close()
        setpoints = {ns: n["emu"].received for ns, n in nodes.items()}
        sent = {ns: n["cmd"].published for ns, n in nodes.items()}
        graph = {t for t, _ in probe.get_topic_names_and_types()}
        unspaced = {t: probe.count_publishers(t) + probe.count_subscribers(t)
                    for t in INTERFACE - {"/diagnostics"}}
        matched = {ns: probe.count_publishers(f"{ns}/stewart/setpoint") for ns in nodes}
    # each emulator got its own command node's setpoints only (not both streams)
    for ns in ("/a", "/b"):
        assert matched[ns] == 1
        assert 0 < setpoints[ns] <= sent[ns] + 1
    assert not probe.poses[""] and not probe.imu[""]  # nothing on the un-namespaced names
    # the probe's own two un-namespaced subscriptions are all there is on /stewart/...
    assert sum(unspaced.values()) == 2 and unspaced["/stewart/platform/pose"] == 1
    assert {"/a/stewart/imu/data", "/b/stewart/platform/twist"} <= graph
    a, b = np.array(probe.poses["/a"]), np.array(probe.poses["/b"])
    b = b[np.argmax(np.abs(b[:, 2]) < 1e-12):]  # after the rise from settled (engaged)
    assert np.abs(a[:, 2]).max() > 1e-3 and np.abs(a[:, 4]).max() < 1e-12  # /a: heave only
    assert np.abs(b[:, 4]).max() > 1e-3 and np.abs(b[:, 2]).max() < 1e-12  # /b: pitch only
    ia = np.array([m.angular_velocity.y for m in probe.imu["/a"]])
    ib = np.array([m.angular_velocity.y for m in probe.imu["/b"]])
    assert np.abs(ia).max() < 1e-9 < np.abs(ib).max()  # the IMUs follow their own platform
    for ns, dof, other in (("a", "heave", "pitch"), ("b", "pitch", "heave")):
        topics = set(list_topics(tmp_path / ns))
        assert topics == {f"/{ns}/stewart/setpoint", f"/{ns}/stewart/platform/pose"}
        sp = read_topic(tmp_path / ns, f"/{ns}/stewart/setpoint")
        assert np.abs(sp.column(dof)).max() > 1e-3 and np.abs(sp.column(other)).max() == 0.0


def test_in_process_runner_records_its_namespace(tmp_path):
    """``run_scenario(namespace=...)``: the same pipeline, every topic (and so the bag's
    names) under the namespace; ``/diagnostics`` stays absolute."""
    import yaml

    from stewart_emulator.core.scenario import load_scenario
    from stewart_emulator.resources import config_path
    from stewart_emulator.ros.runner import run_scenario

    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({
        "name": "tiny", "model": str(config_path("models", "mpi_reduced_fb5.yaml")),
        "rate_hz": 100, "command_rate_hz": 100, "host": "none",
        "imu": {"profile": "ideal", "rate_hz": 100, "seed": 1}, "lead_s": 0.2, "tail_s": 0.2,
        "signals": [{"type": "multisine", "dof": "heave", "period_s": 2.0, "n_periods": 1,
                     "fade_s": 0.5, "lines": [1, 3]}]}))
    res = run_scenario(load_scenario(path), tmp_path / "bag", namespace="/run1")
    topics = set(list_topics(res.bag))
    assert {"/run1" + t for t in PIPELINE_TOPICS} <= topics
    assert not {t for t in topics if t.startswith("/stewart")} and "/diagnostics" in topics
    assert all(res.recorded[f"/run1{t}"] > 50 for t in PIPELINE_TOPICS)
