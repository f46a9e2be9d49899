"""Launch the emulation pipeline in a ROS 2 install:

    ros2 launch stewart_emulator stewart_emulator.launch.py model:=/path/model.yaml bag:=out/bag

Starts command_node (heave multisine unless ``signal`` is given), emulator_node, imu_node and,
when ``bag`` is set, recorder_node, all in ``namespace`` (default: none, so the topics are
``/stewart/...``; ``namespace:=sim2`` moves them to ``/sim2/stewart/...``).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    args = [
        DeclareLaunchArgument("model", default_value="", description="model YAML ('' = fb/tau)"),
        DeclareLaunchArgument("fb_hz", default_value="5.0"),
        DeclareLaunchArgument("tau_s", default_value="0.035"),
        DeclareLaunchArgument("rate_hz", default_value="500.0"),
        DeclareLaunchArgument("signal", default_value="{type: multisine, dof: heave}"),
        DeclareLaunchArgument("host", default_value="srs"),
        DeclareLaunchArgument("imu_profile", default_value="mpi_imu"),
        DeclareLaunchArgument("bag", default_value="", description="record to this bag dir"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of all nodes"),
    ]
    pkg = {"package": "stewart_emulator", "namespace": LaunchConfiguration("namespace"),
           "output": "screen"}
    return LaunchDescription(args + [
        Node(executable="emulator_node", parameters=[{
            "model": arg("model", str), "fb_hz": arg("fb_hz", float),
            "tau_s": arg("tau_s", float), "rate_hz": arg("rate_hz", float)}], **pkg),
        Node(executable="imu_node", parameters=[{
            "host": arg("host", str), "profile": arg("imu_profile", str)}], **pkg),
        Node(executable="command_node", parameters=[{
            "signal": arg("signal", str), "wait_for_subscribers": 1}], **pkg),
        Node(executable="recorder_node", parameters=[{"output": arg("bag", str)}],
             condition=IfCondition(PythonExpression(
                 ["'", LaunchConfiguration("bag"), "' != ''"])), **pkg),
    ])


def arg(name, value_type):
    """A launch argument as a parameter of a fixed type (a string stays a string, not YAML:
    the signal's mapping and an empty model path; ``rate_hz:=500`` is still a float)."""
    return ParameterValue(LaunchConfiguration(name), value_type=value_type)
