"""Start the tmkit planner node.

ros2 launch tmkit_planner planner.launch.py scene:=panda_blocks output_dir:=/tmp/plans
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGS = {
    "scene": ("panda_blocks", "bundled scene name or path to a scene YAML file"),
    "domain": ("", "PDDL domain (path or bundled name); empty = the semantics' own"),
    "semantics": ("blocks", "domain semantics: 'blocks' or a Python file"),
    "timeout": ("60.0", "default planning time limit (s)"),
    "seed": ("0", "default motion-layer seed"),
    "planner": ("RRTConnect", "OMPL planner"),
    "output_dir": ("", "directory to write plan files to; empty = none"),
}


def generate_launch_description() -> LaunchDescription:
    args = [DeclareLaunchArgument(k, default_value=v, description=d) for k, (v, d) in ARGS.items()]
    node = Node(
        package="tmkit_planner",
        executable="planner_node",
        name="tmkit_planner",
        output="screen",
        parameters=[{k: LaunchConfiguration(k) for k in ARGS}],
    )
    return LaunchDescription([*args, node])
