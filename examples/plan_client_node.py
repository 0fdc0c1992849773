"""A minimal ROS 2 node that asks the tmkit planner for a plan.

    ros2 run tmkit_planner planner_node          # or: tmkit node planner
    python3 examples/plan_client_node.py "(and (on block_a block_b) (on block_b block_c))" plan.tmp
"""

import sys

import rclpy
from rclpy.node import Node
from tmkit_msgs.srv import PlanTask


class PlanClient(Node):
    def __init__(self):
        super().__init__("plan_client")
        self.client = self.create_client(PlanTask, "/tmkit/plan_task")

    def plan(self, goal: str, scene: str = "", timeout: float = 30.0) -> PlanTask.Response:
        if not self.client.wait_for_service(timeout_sec=10.0):
            raise RuntimeError("no planner is serving /tmkit/plan_task")
        request = PlanTask.Request(goal=goal, scene=scene, timeout=timeout, seed=-1)
        future = self.client.call_async(request)
        rclpy.spin_until_future_complete(self, future)
        return future.result()


def main() -> int:
    goal = sys.argv[1] if len(sys.argv) > 1 else "(and (on block_a block_b) (on block_b block_c))"
    out = sys.argv[2] if len(sys.argv) > 2 else "plan.tmp"
    rclpy.init()
    node = PlanClient()
    try:
        response = node.plan(goal)
        node.get_logger().info(response.message)
        if not response.success:
            return 1
        with open(out, "w") as f:
            f.write(response.plan_file)  # TMKit plan-file text
        node.get_logger().info(
            f"wrote {out}: {len(response.plan.ops)} ops, {len(response.trajectories)} timed trajectories, "
            f"planned in {response.planning_time:.2f} s"
        )
        return 0
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
