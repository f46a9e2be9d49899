"""Parameter files: ``config/params/<node>.yaml`` reproduce the defaults, and a file gives the
same node configuration as the equivalent ``-p`` flags (both through rcl's argument parser)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from stewart_emulator.io.bag import BagWriter
from stewart_emulator.ros.analyser_node import AnalyserNode
from stewart_emulator.ros.command_node import CommandNode
from stewart_emulator.ros.emulator_node import EmulatorNode
from stewart_emulator.ros.imu_node import ImuNode
from stewart_emulator.ros.node_base import parameter_values
from stewart_emulator.ros.player_node import PlayerNode
from stewart_emulator.ros.recorder_node import RecorderNode
from test.ros.helpers import ros_context

REPO = Path(__file__).resolve().parents[2]
NODES = {c.EXECUTABLE: c for c in (CommandNode, EmulatorNode, ImuNode, AnalyserNode,
                                   RecorderNode, PlayerNode)}
#: Non-default values per node (what a user's file would change).
CHANGED = {
    "command_node": {"signal": "{type: multisine, dof: pitch}", "rate_hz": 200.0,
                     "loop": True, "wait_for_subscribers": 2},
    "emulator_node": {"fb_hz": 3.0, "tau_s": 0.05, "rate_hz": 250.0,
                      "host_vel_max": [0.5, 0.5, 0.4, 0.6, 0.6, 0.8], "frame_id": "base"},
    "imu_node": {"profile": "ideal", "host": "none", "rate_hz": 200.0, "seed": 7},
    "analyser_node": {"dof": "pitch", "window_periods": 2, "output_type": "pose",
                      "output_topic": "stewart/platform/pose", "fb_hz": 5.0},
    "recorder_node": {"topics": ["stewart/setpoint", "/other"], "all": True,
                      "compression": "lz4", "flush_interval_s": 0.5},
    "player_node": {"rate": 2.0, "loop": True, "topics": ["/stewart/setpoint"]},
}


def flow(value) -> str:
    """A value as rcl reads it after ``-p name:=`` (YAML flow style, strings quoted)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=10**6).strip()
    return text[:-3].strip() if text.endswith("\n...") or text.endswith("...") else text


def flags(values: dict) -> list[str]:
    out = []
    for k, v in values.items():
        out += ["-p", f"{k}:={flow(v)}"]
    return out


def file_values(name: str) -> dict:
    doc = yaml.safe_load((REPO / "config" / "params" / f"{name}.yaml").read_text())
    assert list(doc) == ["/**"]  # applies to the node under any name and namespace
    return doc["/**"]["ros__parameters"]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("params") / "bag"
    stamps = 1_700_000_000_000_000_000 + np.arange(20, dtype=np.int64) * 10_000_000
    with BagWriter(path) as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped", stamps,
                       np.zeros((20, 6)), "platform_neutral")
    return path


def required(name: str, tmp_path: Path, tag: str, bag: Path) -> list[str]:
    """The ``-p`` flags a node cannot start without (a bag to write or to play)."""
    if name == "recorder_node":
        return ["-p", f"output:={tmp_path / tag}"]
    if name == "player_node":
        return ["-p", f"bag:={bag}"]
    return []


def build(cls, ctx, tag: str, args: list[str]):
    return cls(name=f"{cls.EXECUTABLE}_{tag}", context=ctx, cli_args=["--ros-args", *args])


def configuration(node) -> dict:
    """Every parameter value (but the recorder's output path, which must differ) and the
    node's effective configuration where it keeps one."""
    vals = {k: v for k, v in parameter_values(node).items() if k != "output"}
    if isinstance(node, EmulatorNode):
        vals["_cfg"] = node.cfg
        vals["_model"] = node.emulator.model.describe()
    if isinstance(node, CommandNode):
        vals["_signal"] = node.signal.describe()
    if isinstance(node, RecorderNode):
        vals["_wanted"] = node.wanted
    return vals


@pytest.mark.parametrize("name", list(NODES))
def test_shipped_params_file_holds_every_default(name):
    cls = NODES[name]
    assert file_values(name) == {p.name: p.default for p in cls.PARAMS}


@pytest.mark.parametrize("name", list(NODES))
def test_params_file_equals_p_flags(name, tmp_path, bag):
    cls, shipped = NODES[name], REPO / "config" / "params" / f"{name}.yaml"
    changed = {**file_values(name), **CHANGED[name]}
    user_file = tmp_path / f"{name}.yaml"
    user_file.write_text(yaml.safe_dump({"/**": {"ros__parameters": changed}}))
    with ros_context() as (ctx, _, add):
        plain = add(build(cls, ctx, "plain", required(name, tmp_path, "a", bag)))
        shipped_node = add(build(cls, ctx, "shipped", [
            "--params-file", str(shipped), *required(name, tmp_path, "b", bag)]))
        from_file = add(build(cls, ctx, "file", [
            "--params-file", str(user_file), *required(name, tmp_path, "c", bag)]))
        from_flags = add(build(cls, ctx, "flags", [
            *flags(CHANGED[name]), *required(name, tmp_path, "d", bag)]))
        cfg = {k: configuration(n) for k, n in (("plain", plain), ("shipped", shipped_node),
                                                ("file", from_file), ("flags", from_flags))}
    assert cfg["shipped"] == cfg["plain"]  # the shipped file is the defaults
    assert cfg["file"] == cfg["flags"]  # a file and the -p flags: one configuration
    for k, v in CHANGED[name].items():
        assert cfg["file"][k] == v and cfg["plain"][k] != v  # and the change took effect
