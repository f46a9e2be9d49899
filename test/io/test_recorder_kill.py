"""The real recorder_node, SIGKILLed mid-stream at 1 kHz: ``bag recover`` makes a bag that
rosbags opens, with every message but at most the last 0.1 s; ``bag info`` counts as rosbags."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from stewart_emulator.cli.main import main
from stewart_emulator.io.bag import iter_raw
from stewart_emulator.ros.node_base import STREAM_QOS
from stewart_emulator.ros.recorder_node import RecorderNode
from stewart_emulator.ros.executors import ros_context

REPO = Path(__file__).resolve().parents[2]
RATE_HZ = 1000.0
MAX_LOSS_NS = 100_000_000  # 0.1 s


class Sender(Node):
    """Publishes setpoints stamped with the wall clock; remembers every stamp sent."""

    def __init__(self, **kwargs) -> None:
        super().__init__("kill_test_sender", **kwargs)
        self.pub = self.create_publisher(PoseStamped, "/stewart/setpoint", STREAM_QOS)
        self.sent_ns: list[int] = []

    def send(self) -> None:
        msg = PoseStamped()
        ns = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.header.frame_id = "platform_neutral"
        msg.pose.position.z = 1e-3 * (len(self.sent_ns) % 1000)
        msg.pose.orientation.w = 1.0
        self.pub.publish(msg)
        self.sent_ns.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)


def _spin_until(ex, cond, timeout_s: float) -> bool:
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            return False
        ex.spin_once(timeout_sec=0.005)
    return True


def _stream(ex, sender: Sender, seconds: float, on_time=None) -> None:
    """Publish at RATE_HZ for ``seconds`` (catching up after stalls); ``on_time(t)`` is called
    once, ``t`` s into the stream."""
    t0, k = time.monotonic(), 0
    t_end = t0 + seconds
    while time.monotonic() < t_end:
        while k <= (time.monotonic() - t0) * RATE_HZ:
            sender.send()
            k += 1
        if on_time is not None and time.monotonic() - t0 >= on_time[0]:
            on_time[1]()
            on_time = None
        ex.spin_once(timeout_sec=0.0005)


def _rosbags_stamps(bag: Path) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for c, _, raw in r.messages():
            m = r.deserialize(raw, c.msgtype)
            if hasattr(m, "header"):
                out.setdefault(c.topic, []).append(
                    m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            else:
                out.setdefault(c.topic, []).append(0)
    return out


def test_sigkilled_recorder_recovers_all_but_the_last_0p1_s(tmp_path):
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "stewart_emulator.ros.recorder_node",
                             "--ros-args", "-p", f"output:={killed}"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t_kill: list[int] = []

    def kill() -> None:
        t_kill.append(time.time_ns())
        proc.send_signal(signal.SIGKILL)

    try:
        with ros_context() as (ctx, ex, add):
            rec = add(RecorderNode(context=ctx, parameter_overrides=[
                Parameter("output", value=str(clean))]))
            snd = add(Sender(context=ctx))
            assert _spin_until(ex, lambda: snd.pub.get_subscription_count() >= 2, 60.0), \
                "the recorder subprocess did not subscribe within 60 s"
            _spin_until(ex, lambda: False, 0.5)  # let both reliable connections settle
            _stream(ex, snd, 2.3, on_time=(2.0, kill))  # killed mid-stream, 0.3 s before the end
            proc.wait(timeout=10)
            sent = len(snd.sent_ns)
            assert _spin_until(ex, lambda: rec.received.get("/stewart/setpoint", 0) >= sent,
                               30.0), (rec.received, sent)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert t_kill and proc.returncode == -signal.SIGKILL

    fixed = tmp_path / "fixed"
    assert main(["bag", "recover", str(killed), str(fixed), "--json",
                 str(tmp_path / "rep.json")]) == 0
    rep = json.loads((tmp_path / "rep.json").read_text())
    got = _rosbags_stamps(fixed)["/stewart/setpoint"]
    sent_ns = np.array(snd.sent_ns)
    must_have = sent_ns[sent_ns < t_kill[0] - MAX_LOSS_NS]
    assert len(must_have) > 1500
    assert np.all(np.isin(must_have, got)), (len(must_have), len(got), rep)
    print(f"loss at the kill: {(t_kill[0] - max(got)) * 1e-6:.1f} ms; recovered {len(got)} "
          f"of {np.count_nonzero(sent_ns <= t_kill[0])} sent before it")
    assert len(set(got)) == len(got) and max(got) <= t_kill[0]  # none twice, none after
    assert rep["messages"] == sum(len(v) for v in _rosbags_stamps(fixed).values())
    # the player reads a recovered bag as any other
    assert sum(1 for _ in iter_raw(fixed)) == rep["messages"]

    # bag info counts every topic exactly as rosbags does, on the recorder's own bags
    for bag in (clean, fixed):
        assert main(["bag", "info", str(bag), "--json", str(tmp_path / "info.json")]) == 0
        doc = json.loads((tmp_path / "info.json").read_text())
        theirs = {t: len(v) for t, v in _rosbags_stamps(bag).items()}
        assert {t: v["count"] for t, v in doc["topics"].items() if v["count"]} == theirs
    assert doc["topics"]["/stewart/setpoint"]["count"] == len(got)
    clean_doc = json.loads(subprocess_free_info(clean))
    assert clean_doc["topics"]["/stewart/setpoint"]["count"] == sent
    assert clean_doc["topics"]["/stewart/setpoint"]["rate_hz"] == pytest.approx(RATE_HZ, rel=0.1)


def subprocess_free_info(bag: Path) -> str:
    from stewart_emulator.io.info import bag_info

    return json.dumps(bag_info(bag).to_json())
