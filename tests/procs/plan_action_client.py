"""Test process: send a PlanTaskMotion goal; print feedback count and the result as JSON.

argv: GOAL [cancel]  -- with "cancel", cancel right after the first feedback.
"""

import json
import sys
import time

import rclpy
from rclpy.action import ActionClient

from tmkit_msgs.action import PlanTaskMotion


def main() -> int:
    goal_text = sys.argv[1]
    cancel = len(sys.argv) > 2 and sys.argv[2] == "cancel"
    rclpy.init()
    node = rclpy.create_node("test_plan_action_client")
    client = ActionClient(node, PlanTaskMotion, "/tmkit/plan_task_motion")
    if not client.wait_for_server(timeout_sec=30):
        print("no action server", file=sys.stderr)
        return 2
    feedback = []
    goal = PlanTaskMotion.Goal(goal=goal_text, timeout=60.0)
    fut = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    rclpy.spin_until_future_complete(node, fut, timeout_sec=30)
    handle = fut.result()
    if not handle.accepted:
        print("goal rejected", file=sys.stderr)
        return 2
    if cancel:
        t = time.monotonic()
        while not feedback and time.monotonic() - t < 30:
            rclpy.spin_once(node, timeout_sec=0.01)
        cf = handle.cancel_goal_async()
        rclpy.spin_until_future_complete(node, cf, timeout_sec=30)
    rf = handle.get_result_async()
    rclpy.spin_until_future_complete(node, rf, timeout_sec=120)
    res = rf.result()
    print(
        json.dumps(
            {
                "goal_status": int(res.status),
                "success": res.result.success,
                "result_status": res.result.status,
                "message": res.result.message,
                "feedback": len(feedback),
                "phases": sorted({f.phase for f in feedback}),
                "max_horizon": max((f.horizon for f in feedback), default=0),
                "plan_file": res.result.plan_file,
            }
        )
    )
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
