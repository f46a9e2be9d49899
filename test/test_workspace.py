"""The ROS 2 workspace path: colcon builds the package in a workspace, the install space holds
what ``ros2 run`` and ``ros2 launch`` need, and ``emulator_node`` found through the ament index
starts from the install space and publishes.  Also: package.xml, setup.cfg and the launch file.

colcon, catkin_pkg and ament_index_python come from PyPI (the ``test`` extra of setup.py, which
``scripts/setup.sh`` installs); without colcon the build test is skipped, saying so.
"""

from __future__ import annotations

import ast
import configparser
import importlib.util
import os
import re
import shutil
import signal
import site
import subprocess
import sys
import types
from pathlib import Path

import pytest

#: builds and starts nodes (or runs the real pipeline): one at a time (test/conftest.py)
pytestmark = pytest.mark.realtime

REPO = Path(__file__).resolve().parents[1]
PKG = "stewart_emulator"
NODES = ("command_node", "emulator_node", "imu_node", "analyser_node", "recorder_node",
         "player_node", "flight_node")
MODEL_NAME = "mpi-reduced-fb5"  # config/models/mpi_reduced_fb5.yaml, read from the share
#: What a colcon build of the package needs from the source tree (setup.py's data_files).
SOURCES = ("package.xml", "setup.py", "setup.cfg", "resource", PKG, "config", "launch",
           "msg_schemas")


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """A workspace with the package (copied: the shared tree stays clean) built by colcon;
    returns the package's install prefix."""
    pytest.importorskip("colcon_core", reason="colcon is not installed: pip install "
                        "'.[test]' (colcon-core, colcon-ros, ...) to test the workspace path")
    pytest.importorskip("colcon_ros", reason="colcon-ros is not installed")
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / PKG
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}"
           f"{os.environ.get('PATH', '')}", "COLCON_HOME": str(ws / ".colcon")}
    proc = subprocess.run([sys.executable, "-m", "colcon", "build", "--base-paths", "src"],
                          cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert f"Finished <<< {PKG}" in proc.stdout, proc.stdout[-2000:]
    return ws / "install" / PKG


def test_install_space_holds_what_ros2_run_and_launch_need(install):
    lib = install / "lib" / PKG
    for node in NODES:
        assert (lib / node).is_file() and os.access(lib / node, os.X_OK), node
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / PKG).is_file()
    share = install / "share" / PKG
    assert (share / "package.xml").read_text() == (REPO / "package.xml").read_text()
    assert (share / "launch" / "stewart_emulator.launch.py").is_file()
    for name in ("models/mpi_reduced_fb5.yaml", "scenarios/default.yaml",
                 *(f"params/{n}.yaml" for n in NODES)):
        assert (share / "config" / name).is_file(), name
    assert list((install / "lib").glob("python3*/site-packages/stewart_emulator/ros"))


def test_emulator_node_found_through_the_ament_index_starts_and_publishes(install,
                                                                       monkeypatch, tmp_path):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    monkeypatch.setenv("AMENT_PREFIX_PATH", str(install))
    prefix = Path(get_package_prefix(PKG))  # what `ros2 run` does
    assert prefix == install
    node = prefix / "lib" / PKG / "emulator_node"
    model = Path(get_package_share_directory(PKG)) / "config" / "models" / "mpi_reduced_fb5.yaml"
    site_pkgs = next((install / "lib").glob("python3*/site-packages"))
    env = {**os.environ, "AMENT_PREFIX_PATH": str(install), "PYTHONPATH": os.pathsep.join(
        [str(site_pkgs), *site.getsitepackages()])}
    where = subprocess.run([sys.executable, "-c", "import stewart_emulator.ros.emulator_node "
                            "as m; print(m.__file__)"], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=120)
    assert Path(where.stdout.strip()).is_relative_to(site_pkgs), where  # the install's copy

    from geometry_msgs.msg import PoseStamped

    from stewart_emulator.ros.node_base import STREAM_QOS
    from test.ros.helpers import ros_context, spin_until

    log = tmp_path / "emulator.log"
    proc = subprocess.Popen([str(node), "--ros-args", "-r", "__ns:=/ws", "-p",
                             f"model:={model}", "-p", "rate_hz:=100.0"], env=env, cwd=tmp_path,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=open(log, "w"))
    try:
        with ros_context() as (ctx, ex, add):
            import rclpy

            probe = add(rclpy.create_node("ws_probe", context=ctx))
            got = []
            probe.create_subscription(PoseStamped, "/ws/stewart/platform/pose", got.append,
                                      STREAM_QOS)
            assert spin_until(ex, lambda: len(got) >= 20 or proc.poll() is not None, 60.0)
            assert len(got) >= 20, log.read_text()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    text = log.read_text()
    assert "Traceback" not in text, text
    assert f"emulating {MODEL_NAME}" in text and "stopping (SIGINT)" in text, text
    assert got[-1].header.frame_id == "platform_neutral"


def test_package_xml_is_format_3_and_declares_every_ros_dependency():
    catkin_pkg = pytest.importorskip("catkin_pkg.package", reason="catkin_pkg is not installed")
    pkg = catkin_pkg.parse_package(str(REPO / "package.xml"))  # validates the format
    assert pkg.package_format == 3 and pkg.name == PKG
    assert [e.content for e in pkg.exports if e.tagname == "build_type"] == ["ament_python"]
    deps = {d.name for d in pkg.exec_depends}
    imported = set()
    for path in (REPO / PKG).rglob("*.py"):
        imported |= set(re.findall(r"^\s*(?:from|import) (\w+_msgs|\w+_interfaces|rclpy|"
                                   r"ament_index_python)\b", path.read_text(), re.M))
    assert imported and imported <= deps, imported - deps
    assert {"launch", "launch_ros"} <= deps  # the launch file's


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    cfg = configparser.ConfigParser()
    cfg.read(REPO / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{PKG}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{PKG}"
    text = (REPO / "setup.py").read_text()
    for node in NODES:
        assert f'"{node} = stewart_emulator.ros.{node}:main"' in text


class _Recorder:
    """Stands in for a launch / launch_ros class: keeps its arguments."""

    made: list = []

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs
        _Recorder.made.append(self)


def _stub_launch(monkeypatch) -> dict[str, type]:
    kinds = {n: type(n, (_Recorder,), {}) for n in (
        "LaunchDescription", "DeclareLaunchArgument", "IfCondition", "LaunchConfiguration",
        "PythonExpression", "Node", "ParameterValue", "EmitEvent", "RegisterEventHandler",
        "OnStateTransition", "ChangeState")}
    # a lifecycle node is a Node (as in launch_ros)
    kinds["LifecycleNode"] = type("LifecycleNode", (kinds["Node"],), {})
    kinds["matches_action"] = lambda action: ("matches", action)
    mods = {"launch": ["LaunchDescription"],
            "launch.actions": ["DeclareLaunchArgument", "EmitEvent", "RegisterEventHandler"],
            "launch.conditions": ["IfCondition"], "launch.events": ["matches_action"],
            "launch.substitutions": ["LaunchConfiguration", "PythonExpression"],
            "launch_ros": [], "launch_ros.actions": ["Node", "LifecycleNode"],
            "launch_ros.event_handlers": ["OnStateTransition"], "launch_ros.events": [],
            "launch_ros.events.lifecycle": ["ChangeState"],
            "launch_ros.parameter_descriptions": ["ParameterValue"]}
    for name, members in mods.items():
        mod = types.ModuleType(name)
        for m in members:
            setattr(mod, m, kinds[m])
        monkeypatch.setitem(sys.modules, name, mod)
    return kinds


def test_launch_file_starts_known_nodes_with_declared_parameters_and_arguments(monkeypatch):
    """The launch file against stand-ins for launch/launch_ros (not on PyPI): it compiles,
    every Node is one of the package's executables, every parameter it sets is one the node
    declares, every launch argument it reads is declared, and all share one namespace."""
    path = REPO / "launch" / "stewart_emulator.launch.py"
    ast.parse(path.read_text())
    kinds = _stub_launch(monkeypatch)
    _Recorder.made = []
    spec = importlib.util.spec_from_file_location("stewart_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    desc = module.generate_launch_description()
    assert isinstance(desc, kinds["LaunchDescription"])
    declared = {a.args[0] for a in _Recorder.made if isinstance(a, kinds["DeclareLaunchArgument"])}
    used = {c.args[0] for c in _Recorder.made if isinstance(c, kinds["LaunchConfiguration"])}
    assert used <= declared and "namespace" in declared
    from test.ros.test_params import NODES as NODE_CLASSES

    nodes = [n for n in _Recorder.made if isinstance(n, kinds["Node"])]
    # the emulator is a managed node; its configure and activate events are in the launch
    assert [n.kwargs["executable"] for n in nodes if isinstance(n, kinds["LifecycleNode"])] \
        == ["emulator_node"]
    events = [e.kwargs["event"] for e in _Recorder.made if isinstance(e, kinds["EmitEvent"])]
    assert {e.kwargs["transition_id"] for e in events} == {1, 3}  # configure, activate
    assert {n.kwargs["executable"] for n in nodes} == {
        "emulator_node", "imu_node", "command_node", "recorder_node"}
    for n in nodes:
        assert n.kwargs["package"] == PKG
        assert n.kwargs["namespace"].args == ("namespace",)
        names = {p.name for p in NODE_CLASSES[n.kwargs["executable"]].PARAMS}
        for params in n.kwargs["parameters"]:
            assert set(params) <= names, (n.kwargs["executable"], set(params) - names)
