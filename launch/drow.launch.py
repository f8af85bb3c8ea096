"""Launch drow-node as a managed lifecycle node, for users with a full ROS 2 Jazzy install.

    ros2 launch launch/drow.launch.py [params_file:=config/ros2.yaml] [use_sim_time:=true]
                                      [autostart:=false]

`drow-node` is the console script `pip install -e .` puts on PATH (not an ament package, so it is
started by executable name). With autostart (the default) this file configures the node and,
once it is inactive, activates it, as Nav2's lifecycle manager would; with autostart:=false it
waits for `ros2 lifecycle set /drow_node configure` and `... activate`. Needs `launch` and
`launch_ros` from the ROS 2 install; nothing in this repository imports this file.
"""

from pathlib import Path

import lifecycle_msgs.msg
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState

DEFAULT_PARAMS = str(Path(__file__).resolve().parents[1] / "config" / "ros2.yaml")


def generate_launch_description() -> LaunchDescription:
    """The node with its parameters file, and the transitions that bring it up."""
    params = LaunchConfiguration("params_file")
    sim_time = LaunchConfiguration("use_sim_time")
    autostart = LaunchConfiguration("autostart")
    node = LifecycleNode(executable="drow-node", name="drow_node", namespace="", output="screen",
                         parameters=[params, {"use_sim_time": sim_time}])
    configure = EmitEvent(condition=IfCondition(autostart), event=ChangeState(
        lifecycle_node_matcher=matches_action(node),
        transition_id=lifecycle_msgs.msg.Transition.TRANSITION_CONFIGURE))
    activate = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=node, start_state="configuring", goal_state="inactive",
        entities=[EmitEvent(condition=IfCondition(autostart), event=ChangeState(
            lifecycle_node_matcher=matches_action(node),
            transition_id=lifecycle_msgs.msg.Transition.TRANSITION_ACTIVATE))]))
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=DEFAULT_PARAMS,
                              description="drow-node parameters (ros__parameters YAML)"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="take the node's clock from /clock"),
        DeclareLaunchArgument("autostart", default_value="true",
                              description="configure and activate the node at once"),
        node, activate, configure,
    ])
