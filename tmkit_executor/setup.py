from glob import glob

from setuptools import find_packages, setup

package_name = "tmkit_executor"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["examples/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="tmkit maintainers",
    maintainer_email="maintainers@tmkit-ros.org",
    description="Plan execution over ROS 2: streaming, checking, monitoring, recording, pictures",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "executor_node = tmkit_executor.ros.executor_node:main",
            "monitor_node = tmkit_executor.ros.monitor_node:main",
            "recorder_node = tmkit_executor.ros.recorder_node:main",
            "sim_node = tmkit_executor.ros.sim_node:main",
        ],
    },
)
