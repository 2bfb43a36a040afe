"""Launch the push-recovery loop: MuJoCo bridge, planner and stabilizer (and a recorder).

    ros2 launch reactive_stepping push_recovery.launch.py scenario:=paper_push_front reactive:=true
    ros2 service call /sim/start std_srvs/srv/Trigger   # once both nodes report lockstep_ready

All nodes use simulated time from the bridge's /clock, in lockstep as
``reactive-stepping run --transport ros``: the planner and the stabilizer get
``config/*.yaml`` and on top the parameter files that ``run`` writes for the
scenario (its stepping-in-place walk, push-recovery settings and stabilizer
overrides, the ``reactive`` flag, lockstep triggers), written to ``params_dir``
(default ``out/<scenario>/launch``) by
:func:`sim_bridge.ros.full_ros.write_node_parameters`. The bridge waits for
``/sim/start`` (``autostart:=true`` ticks at once). Pass ``planner_params:=FILE``
etc. to replace the base files.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchContext, LaunchDescription

PACKAGE = "reactive_stepping"
TRUE_WORDS = ("true", "on", "1", "yes")


def _nodes(context: LaunchContext, *args: object, **kwargs: object) -> list[Node]:
    """The four nodes, with the scenario's parameter files written first."""
    from sim_bridge.robot.config import load_scenario
    from sim_bridge.ros.full_ros import LOCKSTEP_BRIDGE_PARAMS, write_node_parameters

    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    scenario = load_scenario(arg("scenario"))
    reactive = arg("reactive").strip().lower() in TRUE_WORDS
    params_dir = arg("params_dir") or os.path.join("out", scenario.name, "launch")
    planner_file, stabilizer_file = write_node_parameters(scenario, params_dir, reactive)
    sim_time = {"use_sim_time": True}
    bridge_overrides = {
        "scenario": arg("scenario"),
        "autostart": arg("autostart").strip().lower() in TRUE_WORDS,
        "hold_without_controller": False,
        **LOCKSTEP_BRIDGE_PARAMS,
    }
    return [
        Node(
            package=PACKAGE,
            executable="sim_bridge_node",
            name="sim_bridge_node",
            output="screen",
            parameters=[arg("sim_params"), bridge_overrides],
        ),
        Node(
            package=PACKAGE,
            executable="planner_node",
            name="planner_node",
            output="screen",
            parameters=[arg("planner_params"), str(planner_file), sim_time],
        ),
        Node(
            package=PACKAGE,
            executable="stabilizer_node",
            name="stabilizer_node",
            output="screen",
            parameters=[arg("stabilizer_params"), str(stabilizer_file), sim_time],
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


def generate_launch_description() -> LaunchDescription:
    """Bridge + planner + stabilizer (+ recorder), all on sim time, in lockstep."""
    config_dir = os.path.join(get_package_share_directory(PACKAGE), "config")
    return LaunchDescription(
        [
            DeclareLaunchArgument("scenario", default_value="paper_push_front",
                                  description="scenario name (config/scenarios) or file"),
            DeclareLaunchArgument("reactive", default_value="true",
                                  description="false = fixed footsteps (paper Fig. 7)"),
            DeclareLaunchArgument("record", default_value="true",
                                  description="record all topics to run.mcap"),
            DeclareLaunchArgument("autostart", default_value="false",
                                  description="tick at once instead of waiting for /sim/start"),
            DeclareLaunchArgument("params_dir", default_value="",
                                  description="where the scenario's node parameters are "
                                              "written (default out/<scenario>/launch)"),
            DeclareLaunchArgument("planner_params",
                                  default_value=os.path.join(config_dir, "planner.yaml")),
            DeclareLaunchArgument("stabilizer_params",
                                  default_value=os.path.join(config_dir, "stabilizer.yaml")),
            DeclareLaunchArgument("sim_params",
                                  default_value=os.path.join(config_dir, "sim_bridge.yaml")),
            OpaqueFunction(function=_nodes),
        ]
    )
