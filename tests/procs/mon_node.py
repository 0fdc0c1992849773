"""Test process: the monitor node (``monitor_node.main``) with ROS args from the command line."""

import sys

from tmkit_executor.ros.monitor_node import main

if __name__ == "__main__":
    raise SystemExit(main(["tmkit_monitor", *sys.argv[1:]]))
