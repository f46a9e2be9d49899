"""The node executables as a user runs them, in terminals: ``--help``, a clean stop on SIGINT
and on SIGTERM with traffic flowing (exit 0, no traceback), start and stop log lines, the
player ending with its bag."""

from __future__ import annotations

import pytest

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import Imu

from stewart_emulator.io.bag import BagWriter, read_topic
from stewart_emulator.ros.node_base import STREAM_QOS
from test.ros.helpers import ros_context, spin_for, spin_until
from test.ros.test_params import NODES

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
RATE = ["-p", "rate_hz:=250.0"]


def exe(name: str) -> list[str]:
    """The installed console script (``.venv/bin/<name>``)."""
    path = BIN / name
    assert path.is_file(), f"{path} is not installed (pip install the package)"
    return [str(path)]


def start(name: str, *ros_args: str, log: Path) -> subprocess.Popen:
    cmd = [*exe(name), "--ros-args", "--params-file",
           str(REPO / "config" / "params" / f"{name}.yaml"), *ros_args]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=open(log, "w"), cwd=log.parent)


def write_bag(path: Path, topic: str, n: int, period_ns: int) -> None:
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * period_ns
    vals = np.zeros((n, 6))
    vals[:, 2] = np.linspace(0.0, 0.01, n)
    with BagWriter(path) as w:
        w.write_series(topic, "geometry_msgs/msg/PoseStamped", stamps, vals, "platform_neutral")


def test_help_is_answered_without_starting_ros_and_a_bad_parameter_is_one_line():
    bad = subprocess.Popen([*exe("emulator_node"), "--ros-args", "-p", "rate_hz:=500"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    procs = {n: subprocess.Popen([*exe(n), "--help"], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for n in NODES}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert out.startswith(f"usage: {name} [--ros-args")
        for p in NODES[name].PARAMS:
            assert f"\n  {p.name} (default {p.default!r}" in out
        assert err == ""  # no node started, nothing logged
    _, err = bad.communicate(timeout=120)
    assert bad.returncode == 2 and err.count("\n") == 1  # an integer for a float parameter
    assert err.startswith("error: ") and "rate_hz" in err


#: The diagnostics value that shows a node handling traffic (a count that must grow).
TRAFFIC = {"command_node": "published", "emulator_node": "setpoints_received",
           "imu_node": "received", "analyser_node": "output_samples",
           "recorder_node": "recorded {ns}/stewart/imu/data", "player_node": "published"}


class Probe(Node):
    """Counts messages on the namespaces' topics and keeps each node's latest diagnostics."""

    TOPICS = {"setpoint": (PoseStamped, "stewart/setpoint"),
              "pose": (PoseStamped, "stewart/platform/pose"),
              "imu": (Imu, "stewart/imu/data"),
              "replay": (PoseStamped, "replay/pose"),
              "once": (PoseStamped, "once/pose")}

    def __init__(self, namespaces, **kwargs) -> None:
        super().__init__("process_probe", **kwargs)
        self.got = {(ns, k): 0 for ns in namespaces for k in self.TOPICS}
        self.diag: dict[str, dict[str, str]] = {}
        for ns in namespaces:
            for key, (typ, name) in self.TOPICS.items():
                self.create_subscription(typ, f"{ns}/{name}",
                                         lambda _m, k=(ns, key): self._count(k), STREAM_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)

    def _count(self, key) -> None:
        self.got[key] += 1

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.diag[st.name] = {kv.key: kv.value for kv in st.values}

    def handled(self, ns: str, node: str, at_least: int) -> bool:
        """The node's diagnostics show at least ``at_least`` messages handled."""
        values = self.diag.get(f"stewart_emulator: {ns[1:]}/{node}", {})
        return int(values.get(TRAFFIC[node].format(ns=ns), 0)) >= at_least


@pytest.mark.slow
def test_every_node_stops_cleanly_on_sigint_and_sigterm_under_traffic(tmp_path):
    """Two pipelines of all six nodes (namespaces /int and /term), started from the shipped
    params files; with messages flowing on every topic, /int gets SIGINT and /term SIGTERM.
    A seventh process, a player without ``loop``, must end by itself with its bag."""
    write_bag(tmp_path / "loop_bag", "/replay/pose", 200, 10_000_000)
    write_bag(tmp_path / "once_bag", "/once/pose", 50, 10_000_000)
    sets = {"/int": signal.SIGINT, "/term": signal.SIGTERM}
    procs: dict[tuple[str, str], subprocess.Popen] = {}
    once = None
    try:
        for ns in sets:
            d = tmp_path / ns[1:]
            d.mkdir()
            common = ["-r", f"__ns:={ns}"]
            for name, extra in (("emulator_node", RATE), ("imu_node", RATE),
                                ("analyser_node", []),
                                ("recorder_node", ["-p", f"output:={d / 'bag'}"]),
                                ("player_node", ["-p", f"bag:={tmp_path / 'loop_bag'}",
                                                 "-p", "loop:=true"]),
                                ("command_node", RATE)):
                procs[(ns, name)] = start(name, *common, *extra, log=d / f"{name}.log")
        once = start("player_node", "-r", "__ns:=/int", "-r", "__node:=once_player", "-p",
                     f"bag:={tmp_path / 'once_bag'}", "-p", "wait_for_subscribers:=1",
                     log=tmp_path / "once_player.log")
        with ros_context() as (ctx, ex, add):
            probe = add(Probe(list(sets), context=ctx))

            def flowing() -> bool:
                return all(probe.got[(ns, k)] >= 50 for ns in sets
                           for k in ("setpoint", "pose", "imu", "replay")) and all(
                    probe.handled(ns, node, 50) for ns in sets for node in TRAFFIC)

            assert spin_until(ex, lambda: flowing() or any(
                p.poll() is not None for p in procs.values()), 90.0), (
                {k: v for k, v in probe.got.items() if v < 50},
                [(ns, n) for ns in sets for n in TRAFFIC if not probe.handled(ns, n, 50)])
            assert not {k: p.returncode for k, p in procs.items() if p.poll() is not None}
            spin_for(ex, 0.5)  # traffic through every node
            before = dict(probe.got)
            for (ns, _), proc in procs.items():
                proc.send_signal(sets[ns])
            t_sig = time.monotonic()
            for proc in procs.values():
                proc.wait(timeout=30)
            stop_s = time.monotonic() - t_sig
            assert once.wait(timeout=30) == 0
            once_got = probe.got[("/int", "once")]
    finally:
        for proc in [*procs.values(), once]:
            if proc is not None and proc.poll() is None:
                proc.kill()
    assert all(before[(ns, k)] >= 50 for ns in sets for k in ("setpoint", "pose", "imu"))
    for (ns, name), proc in procs.items():
        log = (tmp_path / ns[1:] / f"{name}.log").read_text()
        sig = sets[ns].name
        assert proc.returncode == 0, (ns, name, log[-2000:])
        assert "Traceback" not in log and "context is invalid" not in log, (ns, name, log)
        lines = [ln for ln in log.splitlines() if f"[{ns[1:]}.{name}]" in ln]
        assert len(lines) >= 2 and f"stopping ({sig})" in lines[-1], (ns, name, log)
    assert stop_s < 20.0
    # the recorder's bag is complete (metadata written) and holds the namespace's traffic
    for ns in sets:
        bag = tmp_path / ns[1:] / "bag"
        assert (bag / "metadata.yaml").is_file()
        assert len(read_topic(bag, f"{ns}/stewart/setpoint")) > 50
    once_log = (tmp_path / "once_player.log").read_text()
    assert "stopping (done): published 50 messages (50 in the bag)" in once_log, once_log
    assert once_got == 50 and "Traceback" not in once_log
