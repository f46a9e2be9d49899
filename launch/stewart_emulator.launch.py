"""Launch the emulation pipeline in a ROS 2 install:

    ros2 launch stewart_emulator stewart_emulator.launch.py model:=/path/model.yaml bag:=out/bag

Starts command_node (heave multisine unless ``signal`` is given), emulator_node, imu_node and,
when ``bag`` is set, recorder_node.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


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
    ]
    lc = LaunchConfiguration
    return LaunchDescription(args + [
        Node(package="stewart_emulator", executable="emulator_node", parameters=[{
            "model": lc("model"), "fb_hz": lc("fb_hz"), "tau_s": lc("tau_s"),
            "rate_hz": lc("rate_hz")}]),
        Node(package="stewart_emulator", executable="imu_node", parameters=[{
            "host": lc("host"), "profile": lc("imu_profile")}]),
        Node(package="stewart_emulator", executable="command_node", parameters=[{
            "signal": lc("signal"), "wait_for_subscribers": 1}]),
        Node(package="stewart_emulator", executable="recorder_node",
             parameters=[{"output": lc("bag")}],
             condition=IfCondition(PythonExpression(["'", lc("bag"), "' != ''"]))),
    ])
