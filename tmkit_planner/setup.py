from glob import glob

from setuptools import find_packages, setup

package_name = "tmkit_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["scenes/*.yaml", "scenes/*.urdf", "scenes/*.srdf", "data/*", "domains/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="tmkit maintainers",
    maintainer_email="maintainers@tmkit-ros.org",
    description="Task-motion planning core, planner node and the shared ROS layer (tmkit_ros) for tmkit",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "planner_node = tmkit_planner.ros.planner_node:main",
            "dispatcher_node = tmkit_planner.ros.dispatcher_node:main",
        ],
    },
)
