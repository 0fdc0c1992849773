from setuptools import find_packages, setup
from setuptools.command import easy_install

package_name = "tmkit_cli"

# The `tmkit` script imports its entry point directly. setuptools' own wrapper looks the entry
# point up with importlib.metadata first, which costs every start of the command 30-100 ms
# (about half of a pure task plan's start; docs/benchmarks.md).
easy_install.ScriptWriter.template = (
    "# the tmkit command: tmkit_cli:main, imported directly (setup.py says why)\n"
    "import sys\n\n"
    "from tmkit_cli import main\n\n"
    "if __name__ == '__main__':\n"
    "    sys.exit(main())\n"
)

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
