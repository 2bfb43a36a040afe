"""Launch the push-recovery loop: MuJoCo bridge, planner and stabilizer (and a recorder).

    ros2 launch reactive_stepping push_recovery.launch.py scenario:=paper_push_front reactive:=true

All nodes use simulated time from the bridge's /clock (lockstep). Parameters
come from the package's config/*.yaml; pass ``planner_params:=FILE`` etc. to
override them.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

PACKAGE = "reactive_stepping"


def generate_launch_description() -> LaunchDescription:
    """Bridge + planner + stabilizer (+ recorder), all on sim time."""
    config_dir = os.path.join(get_package_share_directory(PACKAGE), "config")
    scenario = LaunchConfiguration("scenario")
    sim_time = {"use_sim_time": True}
    return LaunchDescription(
        [
            DeclareLaunchArgument("scenario", default_value="paper_push_front",
                                  description="scenario name (config/scenarios) or file"),
            DeclareLaunchArgument("reactive", default_value="true",
                                  description="false = fixed footsteps (paper Fig. 7)"),
            DeclareLaunchArgument("record", default_value="true",
                                  description="record all topics to run.mcap"),
            DeclareLaunchArgument("planner_params",
                                  default_value=os.path.join(config_dir, "planner.yaml")),
            DeclareLaunchArgument("stabilizer_params",
                                  default_value=os.path.join(config_dir, "stabilizer.yaml")),
            DeclareLaunchArgument("sim_params",
                                  default_value=os.path.join(config_dir, "sim_bridge.yaml")),
            Node(
                package=PACKAGE,
                executable="sim_bridge_node",
                name="sim_bridge_node",
                output="screen",
                parameters=[LaunchConfiguration("sim_params"), {"scenario": scenario}],
            ),
            Node(
                package=PACKAGE,
                executable="planner_node",
                name="planner_node",
                output="screen",
                parameters=[
                    LaunchConfiguration("planner_params"),
                    sim_time,
                    {
                        "stepping.fixed_footsteps": PythonExpression(
                            ["'", LaunchConfiguration("reactive"), "'.lower() != 'true'"]
                        )
                    },
                ],
            ),
            Node(
                package=PACKAGE,
                executable="stabilizer_node",
                name="stabilizer_node",
                output="screen",
                parameters=[LaunchConfiguration("stabilizer_params"), sim_time],
            ),
            Node(
                package=PACKAGE,
                executable="recorder_node",
                name="recorder_node",
                output="screen",
                parameters=[sim_time, {"output": "run.mcap"}],
                condition=IfCondition(LaunchConfiguration("record")),
            ),
        ]
    )
