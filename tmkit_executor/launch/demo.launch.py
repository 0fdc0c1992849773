"""The whole demo on a full ROS 2 install: planner, executor (auto-execute), monitor, recorder.

    ros2 launch tmkit_executor demo.launch.py
    ros2 service call /tmkit/plan_task tmkit_msgs/srv/PlanTask \
        "{goal: '(and (on block_a block_b) (on block_b block_c))'}"

The executor streams each new plan as it is published; the recorder writes the
execution to `bag` (a rosbag2 directory; `ros2 bag record` works as well).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    planner = os.path.join(get_package_share_directory("tmkit_planner"), "launch", "planner.launch.py")
    executor = os.path.join(get_package_share_directory("tmkit_executor"), "launch", "executor.launch.py")
    scene = LaunchConfiguration("scene")
    return LaunchDescription(
        [
            DeclareLaunchArgument("scene", default_value="panda_blocks"),
            DeclareLaunchArgument("bag", default_value="tmkit_demo_bag", description="output rosbag2 directory"),
            IncludeLaunchDescription(PythonLaunchDescriptionSource(planner), launch_arguments={"scene": scene}.items()),
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(executor),
                launch_arguments={"scene": scene, "auto_execute": "true"}.items(),
            ),
            Node(
                package="tmkit_executor",
                executable="recorder_node",
                name="tmkit_recorder",
                output="screen",
                parameters=[{"output": LaunchConfiguration("bag")}],
            ),
        ]
    )
