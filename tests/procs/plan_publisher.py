"""Test process: publish a plan file as tmkit_msgs/TaskMotionPlan once a subscriber is there."""

import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from tmkit_msgs.msg import TaskMotionPlan
from tmkit_planner import planfile
from tmkit_ros import planmsg


def main() -> int:
    path, topic = sys.argv[1], sys.argv[2]
    plan = planfile.parse_file(path)
    rclpy.init()
    node = rclpy.create_node("test_plan_publisher")
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(TaskMotionPlan, topic, qos)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print("no subscriber appeared", file=sys.stderr)
            return 2
        rclpy.spin_once(node, timeout_sec=0.05)
    msg = planmsg.plan_to_msg(plan, stamp=node.get_clock().now().to_msg())
    pub.publish(msg)
    # keep the (transient-local) sample available until the subscriber is done
    while pub.get_subscription_count() > 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
