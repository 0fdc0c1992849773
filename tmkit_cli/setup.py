from setuptools import find_packages, setup

package_name = "tmkit_cli"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="tmkit maintainers",
    maintainer_email="maintainers@tmkit-ros.org",
    description="The tmkit command: plan, check, replay, record, render, view, benchmarks",
    license="BSD-3-Clause",
    entry_points={"console_scripts": ["tmkit = tmkit_cli:main"]},
)
