"""Test process: the executor node (``executor_node.main``) with ROS args from the command line."""

import sys

from tmkit_executor.ros.executor_node import main

if __name__ == "__main__":
    raise SystemExit(main(["tmkit_executor", *sys.argv[1:]]))
