"""Launch the emulation pipeline in a ROS 2 install:

    ros2 launch stewart_emulator stewart_emulator.launch.py model:=/path/model.yaml bag:=out/bag

Starts command_node (heave multisine unless ``signal`` is given), emulator_node, imu_node and,
when ``bag`` is set, recorder_node, all in ``namespace`` (default: none, so the topics are
``/stewart/...``; ``namespace:=sim2`` moves them to ``/sim2/stewart/...``).

emulator_node is a lifecycle node (docs/operation.md).  ``autostart:=true`` (the default) has
it configure and engage by itself; with ``autostart:=false`` this launch file drives it
through the lifecycle events instead (configure, and activate once it is inactive), as a
supervisor would; ``engage:=false`` leaves it parked for an operator
(``ros2 lifecycle set /emulator_node activate``).  The command node starts its signal once the
platform reports engaged.
"""

import lifecycle_msgs.msg
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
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
        DeclareLaunchArgument("autostart", default_value="true",
                              description="the emulator configures and engages by itself"),
        DeclareLaunchArgument("engage", default_value="true",
                              description="with autostart:=false: engage by lifecycle events"),
    ]
    pkg = {"package": "stewart_emulator", "namespace": LaunchConfiguration("namespace"),
           "output": "screen"}
    emulator = LifecycleNode(executable="emulator_node", name="emulator_node", parameters=[{
        "model": arg("model", str), "fb_hz": arg("fb_hz", float),
        "tau_s": arg("tau_s", float), "rate_hz": arg("rate_hz", float),
        "autostart": arg("autostart", bool)}], **pkg)
    by_events = IfCondition(PythonExpression(
        ["not ", LaunchConfiguration("autostart"), " and ", LaunchConfiguration("engage")]))
    transition = lifecycle_msgs.msg.Transition
    configure = EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(emulator),
                                            transition_id=transition.TRANSITION_CONFIGURE),
                          condition=by_events)
    activate = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=emulator, goal_state="inactive",
        entities=[EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(emulator),
                                              transition_id=transition.TRANSITION_ACTIVATE))]),
        condition=by_events)
    return LaunchDescription(args + [
        emulator, activate, configure,
        Node(executable="imu_node", parameters=[{
            "host": arg("host", str), "profile": arg("imu_profile", str)}], **pkg),
        Node(executable="command_node", parameters=[{
            "signal": arg("signal", str), "wait_for_subscribers": 1,
            "wait_for_engaged": True}], **pkg),
        Node(executable="recorder_node", parameters=[{"output": arg("bag", str)}],
             condition=IfCondition(PythonExpression(
                 ["'", LaunchConfiguration("bag"), "' != ''"])), **pkg),
    ])


def arg(name, value_type):
    """A launch argument as a parameter of a fixed type (a string stays a string, not YAML:
    the signal's mapping and an empty model path; ``rate_hz:=500`` is still a float)."""
    return ParameterValue(LaunchConfiguration(name), value_type=value_type)
