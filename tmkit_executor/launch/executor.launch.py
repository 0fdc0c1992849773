"""Start the tmkit executor and the independent monitor on the same scene.

ros2 launch tmkit_executor executor.launch.py scene:=panda_blocks rate:=250.0 auto_execute:=true
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    scene = LaunchConfiguration("scene")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "scene", default_value="panda_blocks", description="bundled scene name or scene YAML path"
            ),
            DeclareLaunchArgument("rate", default_value="250.0", description="JointState stream rate (Hz)"),
            DeclareLaunchArgument(
                "speed_scale", default_value="1.0", description="speed scale of untimed motions, (0, 1]"
            ),
            DeclareLaunchArgument(
                "auto_execute", default_value="false", description="execute every plan published on /tmkit/plan"
            ),
            Node(
                package="tmkit_executor",
                executable="executor_node",
                name="tmkit_executor",
                output="screen",
                parameters=[
                    {
                        "scene": scene,
                        "rate": LaunchConfiguration("rate"),
                        "speed_scale": LaunchConfiguration("speed_scale"),
                        "auto_execute": LaunchConfiguration("auto_execute"),
                    }
                ],
            ),
            Node(
                package="tmkit_executor",
                executable="monitor_node",
                name="tmkit_monitor",
                output="screen",
                parameters=[{"scene": scene}],
            ),
        ]
    )
