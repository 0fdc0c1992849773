"""A minimal ROS 2 client of tmkit: plan a goal, optionally execute it, repeat.

    tmkit node planner & tmkit node executor &      # ros2 run ... on a full install
    python3 examples/plan_client_node.py "(and (on block_a block_b) (on block_b block_c))" plan.tmp
    python3 examples/plan_client_node.py --execute \\
        "(and (on block_a block_b) (on block_b block_c))" \\
        "(and (on block_c block_b) (on block_b block_a))" \\
        "(on block_a block_c)"

Each goal is planned from the world the previous execution left (the planner
follows tmkit/world; the client passes the ExecutePlan result's world_version as
min_world_version, so the next plan never starts from an older world).  Names are
relative: run it with ``--ros-args -r __ns:=/r1`` to talk to the stack in /r1.
A last argument ending in ``.tmp`` is where the last plan file is written.
Every wait is bounded; a server that leaves the graph ends the program (status 2).
"""

import sys
import time

import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.srv import PlanTask

STATUS = {
    GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED",
    GoalStatus.STATUS_ABORTED: "ABORTED",
    GoalStatus.STATUS_CANCELED: "CANCELED",
}


#: Seconds to wait for the planner and the executor to appear: nodes started just before
#: this client (``tmkit node planner &``) take several seconds to serve on a busy machine.
SERVER_WAIT = 60.0


class Gone(RuntimeError):
    pass


class PlanClient(Node):
    def __init__(self):
        super().__init__("plan_client")
        self.plan_client = self.create_client(PlanTask, "tmkit/plan_task")
        self.exec_client = ActionClient(self, ExecutePlan, "tmkit/execute_plan")

    def _wait(self, future, timeout, alive, what):
        """Spin until ``future`` is done; Gone when the server leaves the graph or at ``timeout``."""
        deadline, gone = time.monotonic() + timeout, None
        while not future.done():
            rclpy.spin_once(self, timeout_sec=0.05)
            now = time.monotonic()
            gone = None if alive() else (gone or now)
            if gone is not None and now - gone > 1.0:
                raise Gone(f"{what} left the ROS graph")
            if now > deadline:
                raise Gone(f"{what} did not answer within {timeout:g} s")
        return future.result()

    def plan(self, goal: str, min_world_version: int = 0, timeout: float = 60.0) -> PlanTask.Response:
        if not self.plan_client.wait_for_service(timeout_sec=SERVER_WAIT):
            raise Gone(f"no planner is serving tmkit/plan_task (waited {SERVER_WAIT:g} s)")
        request = PlanTask.Request(goal=goal, timeout=timeout, seed=-1, min_world_version=min_world_version)
        return self._wait(
            self.plan_client.call_async(request), timeout + 30.0, self.plan_client.service_is_ready, "the planner"
        )

    def execute(self, plan_msg) -> tuple[int, ExecutePlan.Result]:
        if not self.exec_client.wait_for_server(timeout_sec=SERVER_WAIT):
            raise Gone(f"no executor is serving tmkit/execute_plan (waited {SERVER_WAIT:g} s)")

        def feedback(msg):
            f = msg.feedback  # op_index, op_count, action, progress
            self.get_logger().info(
                f"op {f.op_index + 1}/{f.op_count} {f.action}: {100 * f.progress:.0f}%", throttle_duration_sec=0.5
            )

        sent = self.exec_client.send_goal_async(ExecutePlan.Goal(plan=plan_msg), feedback_callback=feedback)
        handle = self._wait(sent, 10.0, self.exec_client.server_is_ready, "the executor")
        if not handle.accepted:
            raise Gone("the executor rejected the goal (a plan is already executing)")
        res = self._wait(handle.get_result_async(), 300.0, self.exec_client.server_is_ready, "the executor")
        return res.status, res.result


def main() -> int:
    args = rclpy.utilities.remove_ros_args(sys.argv)[1:]
    execute = "--execute" in args
    args = [a for a in args if a != "--execute"]
    out = args.pop() if args and args[-1].endswith(".tmp") else None
    goals = args or ["(and (on block_a block_b) (on block_b block_c))"]
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C: KeyboardInterrupt
    node = PlanClient()
    world_version = 0
    try:
        for goal in goals:
            response = node.plan(goal, min_world_version=world_version)
            node.get_logger().info(f"{goal}: {response.message} (from world version {response.world_version})")
            if not response.success:
                return 1
            if out:
                with open(out, "w") as f:
                    f.write(response.plan_file)  # TMKit plan-file text
                node.get_logger().info(
                    f"wrote {out}: {len(response.plan.ops)} ops, {len(response.trajectories)} timed trajectories"
                )
            if not execute:
                continue
            status, result = node.execute(response.plan)
            node.get_logger().info(
                f"execution {STATUS.get(status, status)}: {result.message}; "
                f"{result.ops_executed} ops, now world version {result.world_version}"
            )
            if status != GoalStatus.STATUS_SUCCEEDED:
                return 1
            world_version = result.world_version
        return 0
    except Gone as e:
        node.get_logger().error(str(e))
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
