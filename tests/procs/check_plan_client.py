"""Test process: call /tmkit/check_plan with a plan file; print the response as JSON."""

import json
import sys

import rclpy

from tmkit_msgs.srv import CheckPlan


def main() -> int:
    with open(sys.argv[1]) as f:
        text = f.read()
    rclpy.init()
    node = rclpy.create_node("test_check_plan_client")
    client = node.create_client(CheckPlan, "/tmkit/check_plan")
    if not client.wait_for_service(timeout_sec=30):
        return 2
    fut = client.call_async(CheckPlan.Request(plan_file=text, scene=sys.argv[2] if len(sys.argv) > 2 else ""))
    rclpy.spin_until_future_complete(node, fut, timeout_sec=60)
    r = fut.result()
    print(
        json.dumps(
            {
                "ok": r.ok,
                "message": r.message,
                "op_index": r.report.op_index,
                "violations": list(r.report.violations),
                "states_checked": r.report.states_checked,
            }
        )
    )
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
