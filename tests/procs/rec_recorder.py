"""Test process: the recorder node, as ``ros2 run``/``tmkit node recorder`` would start it.

rec_recorder.py --ros-args -p output:=DIR [-p storage:=sqlite3] ...
"""

import sys

from tmkit_executor.ros import recorder_node

if __name__ == "__main__":
    raise SystemExit(recorder_node.main(["tmkit_recorder", *sys.argv[1:]]))
