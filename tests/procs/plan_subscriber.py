"""Test process: receive one tmkit_msgs/TaskMotionPlan and write it back as a plan file."""

import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from tmkit_msgs.msg import TaskMotionPlan
from tmkit_planner import planfile
from tmkit_ros import planmsg


def main() -> int:
    out, topic = sys.argv[1], sys.argv[2]
    rclpy.init()
    node = rclpy.create_node("test_plan_subscriber")
    got: list[TaskMotionPlan] = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(TaskMotionPlan, topic, got.append, qos)
    print("ready", flush=True)
    deadline = time.monotonic() + 30
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not got:
        print("no plan received", file=sys.stderr)
        return 2
    planfile.write_file(planmsg.msg_to_plan(got[0]), out)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
