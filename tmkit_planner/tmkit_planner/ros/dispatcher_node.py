"""The dispatcher node: several planners behind one ``tmkit/plan_task`` and one
``tmkit/plan_task_motion``.

It serves both, under its own namespace, by forwarding each request unchanged to one of
the planner namespaces of its ``planners`` parameter (``-p planners:=/p1,/p2,/p3``): to
the planner that serves now with the fewest outstanding requests
(:class:`tmkit_planner.dispatch.Dispatch`).  The planner's answer goes back unchanged
(the same response message; for the action the same result, status and feedback), so
an answer is the same as a direct call's.

* **A planner leaving.** Every 0.2 s the node looks at the graph: a planner whose
  ``tmkit/plan_task`` or ``tmkit/plan_task_motion`` is gone has left, and its
  outstanding requests are sent again to another planner.  So are requests that a
  planner answered "canceled" because it was shutting down, and goals it rejected.  A
  node that exits leaves the graph at once; a process killed with SIGKILL is seen when
  DDS's liveliness lease (20 s) runs out.  A request waits up to ``wait`` seconds for a
  planner to serve; with none left it gets an error naming the planners.
* **Time limits.** One forwarded call may take the request's own ``timeout`` (the
  ``timeout`` parameter, the planners' default, when the request gives 0) plus
  ``grace`` seconds; then the request is answered "timeout" (a forwarded goal is
  canceled).  A request sent again gets a new forwarded call with that same bound.
* **Cancel.** Canceling a goal cancels the forwarded goal; the planner's answer
  ("canceled") is forwarded.
* **Concurrency.** The callbacks are coroutines in a reentrant callback group: one
  waiting for its planner holds no thread, so any number of requests are in flight at
  once over a small multi-threaded executor.

Run: ``tmkit node dispatcher --ros-args -p planners:=/p1,/p2,/p3``, with the planners
started as ``tmkit --namespace /p1 node planner`` (and so on), on this machine or on
others in the same ROS domain.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass, field

import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from tmkit_msgs.action import PlanTaskMotion
from tmkit_msgs.srv import PlanTask
from tmkit_ros.actions import ActionClient
from tmkit_ros.interfaces import PLAN_TASK_MOTION_SERVICE, PLAN_TASK_SERVICE
from tmkit_ros.nodeutil import init_rclpy, node_main, spin_until_shutdown
from tmkit_ros.params import AT_START, Param, declare

from .. import defaults
from ..dispatch import Dispatch, call_bound, no_planner_message, parse_planners, planner_stopped

__all__ = ["DispatcherNode", "main"]

#: Seconds between two looks at the graph (planners joining and leaving) and the deadlines.
WATCH_PERIOD = 0.2

#: The dispatcher's parameters.
PARAMETERS: tuple[Param, ...] = (
    Param("planners", "", "Planner namespaces, comma-separated (e.g. /p1,/p2,/p3).", AT_START),
    Param(
        "timeout",
        defaults.TIMEOUT,
        "Planning time limit (s) of a request that gives 0: the planners' default.",
        fp=(0.001, 86400.0),
    ),
    Param("grace", 30.0, "Seconds a forwarded call may take beyond the request's planning limit.", fp=(0.0, 3600.0)),
    Param(
        "wait",
        10.0,
        "Seconds a request waits for a planner to serve before it is answered with an error.",
        fp=(0.0, 3600.0),
    ),
)


@dataclass
class _Job:
    """One request the dispatcher serves, and what it waits for now."""

    id: int
    service: str
    bound: float
    excluded: set[str] = field(default_factory=set)
    failed: dict[str, str] = field(default_factory=dict)
    outcome: Future | None = None
    deadline: float = 0.0
    waiting: bool = False  # for a planner to serve (no call outstanding)
    handle: object = None  # the action goal handle we serve
    remote: object = None  # the forwarded goal's handle
    canceled: bool = False


class DispatcherNode(Node):
    def __init__(self) -> None:
        super().__init__("tmkit_dispatcher")
        p = self.params = declare(self, PARAMETERS)
        self.planners = parse_planners(p.planners, own_namespace=self.get_namespace())
        self.book = Dispatch(self.planners)
        self._lock = threading.Lock()
        self._jobs: dict[int, _Job] = {}
        self._stopping = False
        group = ReentrantCallbackGroup()
        self._plan_clients = {
            ns: self.create_client(PlanTask, f"{ns}/{PLAN_TASK_SERVICE}", callback_group=group) for ns in self.planners
        }
        self._goal_clients = {
            ns: ActionClient(self, PlanTaskMotion, f"{ns}/{PLAN_TASK_MOTION_SERVICE}", callback_group=group)
            for ns in self.planners
        }
        self.create_service(PlanTask, PLAN_TASK_SERVICE, self._on_plan_task, callback_group=group)
        self._server = ActionServer(
            self,
            PlanTaskMotion,
            PLAN_TASK_MOTION_SERVICE,
            execute_callback=self._on_goal,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=self._on_cancel,
            callback_group=group,
        )
        self._serving: list[str] = []
        self.create_timer(WATCH_PERIOD, self._watch, callback_group=MutuallyExclusiveCallbackGroup())
        me = self.resolve_service_name(PLAN_TASK_SERVICE).rsplit("/", 2)[0] or "/"
        self.get_logger().info(
            f"ready: serving {PLAN_TASK_SERVICE} and {PLAN_TASK_MOTION_SERVICE} in {me} "
            f"for the planners {', '.join(self.planners)}"
        )

    # ------------------------------------------------------------------ graph and deadlines
    def _watch(self) -> None:
        try:
            self._look()
        except Exception as e:  # a failing callback would end the node: log and look again next time
            self.get_logger().error(f"graph check failed: {type(e).__name__}: {e}")

    def _look(self) -> None:
        now = time.monotonic()
        changed = False
        for ns in self.planners:
            ready = self._plan_clients[ns].service_is_ready() and self._goal_clients[ns].server_is_ready()
            if ready == (ns in self._serving):
                continue
            changed = True
            orphans = self.book.set_serving(ns, ready)
            if not ready and orphans:
                self.get_logger().warning(
                    f"planner {ns} left; sending its {len(orphans)} outstanding request(s) to another"
                )
                with self._lock:
                    jobs = [self._jobs[r] for r in orphans if r in self._jobs]
                for job in jobs:
                    self._settle(job, job.outcome, "left", ns)
            elif not ready:
                self.get_logger().warning(f"planner {ns} left")
        if changed:
            self._serving = self.book.serving()
            n, total = len(self._serving), len(self.planners)
            self.get_logger().info(f"planners serving: {', '.join(self._serving) or 'none'} ({n} of {total})")
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            out = job.outcome
            if out is None or out.done():
                continue
            if job.waiting and set(self._serving) - job.excluded:
                self._settle(job, out, "serving", None)
            elif now >= job.deadline:
                self._settle(job, out, "deadline", None)

    def _settle(self, job: _Job, outcome: Future | None, kind: str, value) -> None:
        """End what ``job`` waits for with (kind, value), unless it already ended."""
        with self._lock:
            if outcome is None or job.outcome is not outcome or outcome.done():
                return
            outcome.set_result((kind, value))

    async def _await(self, job: _Job, fut: Future | None, deadline: float) -> tuple[str, object]:
        """Wait for ``fut`` (a forwarded call; None: for a planner to serve), the planner
        leaving, the deadline or a cancel.  Returns (kind, value)."""
        outcome = Future()
        with self._lock:
            job.outcome, job.deadline, job.waiting = outcome, deadline, fut is None
            if self._stopping:
                outcome.set_result(("shutdown", None))
            elif fut is None and self._cancel_asked(job):
                outcome.set_result(("canceled", None))
            elif fut is not None and self.book.where(job.id) is None:  # its planner left just now
                outcome.set_result(("left", None))
        if fut is not None:
            fut.add_done_callback(lambda f: self._settle(job, outcome, "done", f))
        return await outcome

    @staticmethod
    def _cancel_asked(job: _Job) -> bool:
        return job.canceled or (job.handle is not None and job.handle.is_cancel_requested)

    # ------------------------------------------------------------------ choosing a planner
    def _new_job(self, service: str, timeout: float) -> _Job:
        t = self.params.timeout
        g = self.params.grace
        job = _Job(self.book.new_request(), service, call_bound(timeout, t, g))
        with self._lock:
            self._jobs[job.id] = job
        return job

    def _end_job(self, job: _Job) -> None:
        self.book.release(job.id, answered=False)
        with self._lock:
            self._jobs.pop(job.id, None)

    async def _pick(self, job: _Job) -> tuple[str | None, str]:
        """The planner to send ``job`` to now, waiting up to ``wait`` s for one to serve;
        (None, error message) when none is left."""
        wait = self.params.wait
        t0 = time.monotonic()
        while True:
            planner = self.book.choose(job.id, job.excluded)
            if planner is not None:
                counts = self.book.outstanding()
                self.get_logger().info(
                    f"request {job.id} ({job.service}) -> {planner} (outstanding: "
                    + ", ".join(f"{k} {v}" for k, v in counts.items())
                    + ")"
                )
                return planner, ""
            serving = set(self.book.serving())
            if (serving and serving <= job.excluded) or time.monotonic() - t0 >= wait:
                break
            kind, _ = await self._await(job, None, t0 + wait)
            if kind in ("shutdown", "canceled"):
                return None, "the dispatcher is shutting down" if kind == "shutdown" else "canceled"
            if kind == "deadline":
                break
        msg = no_planner_message(self.planners, self._service_name(job), round(time.monotonic() - t0, 1), job.failed)
        self.get_logger().error(f"request {job.id}: {msg}")
        return None, msg

    def _service_name(self, job: _Job) -> str:
        return PLAN_TASK_SERVICE if job.service == "plan_task" else PLAN_TASK_MOTION_SERVICE

    def _timeout_message(self, job: _Job, planner: str) -> str:
        return (
            f"timeout: planner {planner} did not answer within {job.bound:g} s "
            f"(the request's planning limit plus {self.params.grace:g} s)"
        )

    # ------------------------------------------------------------------ the service
    async def _on_plan_task(self, request: PlanTask.Request, response: PlanTask.Response) -> PlanTask.Response:
        job = self._new_job("plan_task", request.timeout)
        try:
            while True:
                planner, why = await self._pick(job)
                if planner is None:
                    response.success, response.message = False, why
                    return response
                client = self._plan_clients[planner]
                fut = client.call_async(request)
                kind, value = await self._await(job, fut, time.monotonic() + job.bound)
                if kind == "done":
                    self.book.release(job.id, answered=True)
                    try:
                        answer = value.result()
                    except Exception as e:  # the call itself failed: another planner
                        job.excluded.add(planner)
                        job.failed[planner] = f"{type(e).__name__}: {e}"
                        continue
                    if planner_stopped(success=answer.success, message=answer.message):
                        self.get_logger().warning(
                            f"request {job.id}: planner {planner} stopped under it ({answer.message}); sending it again"
                        )
                        job.excluded.add(planner)
                        job.failed[planner] = answer.message
                        continue
                    self.get_logger().info(f"request {job.id} <- {planner}: {answer.message}")
                    return answer  # the planner's own response, unchanged
                client.remove_pending_request(fut)
                if kind == "left":
                    continue
                if kind == "deadline":
                    response.success, response.message = False, self._timeout_message(job, planner)
                else:
                    response.success, response.message = False, "the dispatcher is shutting down"
                self.get_logger().warning(f"request {job.id}: {response.message}")
                return response
        except Exception as e:  # never leave a request unanswered
            self.get_logger().error(f"request {job.id}: {type(e).__name__}: {e}")
            response.success, response.message = False, f"dispatcher error: {type(e).__name__}: {e}"
            return response
        finally:
            self._end_job(job)

    # ------------------------------------------------------------------ the action
    def _on_cancel(self, handle) -> CancelResponse:
        try:
            self._forward_cancel(handle)
        except Exception as e:
            self.get_logger().error(f"cancel: {type(e).__name__}: {e}")
        return CancelResponse.ACCEPT

    def _forward_cancel(self, handle) -> None:
        with self._lock:
            job = next((j for j in self._jobs.values() if j.handle is handle), None)
        if job is not None:
            job.canceled = True
            if job.remote is not None:
                job.remote.cancel_goal_async()
            elif job.waiting:
                self._settle(job, job.outcome, "canceled", None)

    def _result(self, handle, job: _Job, status: str, message: str) -> PlanTaskMotion.Result:
        res = PlanTaskMotion.Result(success=False, status=status, message=message)
        if status == "canceled" and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        self.get_logger().warning(f"request {job.id}: {status}: {message}")
        return res

    async def _on_goal(self, handle) -> PlanTaskMotion.Result:
        job = self._new_job("plan_task_motion", handle.request.timeout)
        job.handle = handle
        try:
            while True:
                planner, why = await self._pick(job)
                if planner is None:
                    if why == "canceled":
                        return self._result(handle, job, "canceled", "canceled while waiting for a planner")
                    return self._result(handle, job, "error", why)
                deadline = time.monotonic() + job.bound
                job.remote = None

                def feedback(msg, job=job, planner=planner) -> None:
                    if self.book.where(job.id) == planner and handle.is_active:
                        try:
                            handle.publish_feedback(msg.feedback)
                        except Exception as e:  # the goal ended meanwhile: never end the node
                            self.get_logger().debug(f"request {job.id}: feedback dropped: {e}")

                sent = self._goal_clients[planner].send_goal_async(handle.request, feedback_callback=feedback)
                kind, value = await self._await(job, sent, deadline)
                if kind == "done":
                    remote = value.result()
                    if not remote.accepted:
                        self.book.release(job.id, answered=False)
                        job.excluded.add(planner)
                        job.failed[planner] = "rejected the goal"
                        continue
                    job.remote = remote
                    if self._cancel_asked(job):
                        remote.cancel_goal_async()
                    kind, value = await self._await(job, remote.get_result_async(), deadline)
                if kind == "done":
                    self.book.release(job.id, answered=True)
                    got = value.result()
                    r = got.result
                    cancel_asked = self._cancel_asked(job)
                    if planner_stopped(
                        success=r.success, message=r.message, status=r.status, cancel_requested=cancel_asked
                    ):
                        self.get_logger().warning(
                            f"request {job.id}: planner {planner} stopped under it ({r.message}); sending it again"
                        )
                        job.excluded.add(planner)
                        job.failed[planner] = r.message
                        continue
                    if got.status == GoalStatus.STATUS_SUCCEEDED:
                        handle.succeed()
                    elif got.status == GoalStatus.STATUS_CANCELED and handle.is_cancel_requested:
                        handle.canceled()
                    else:
                        handle.abort()
                    self.get_logger().info(f"request {job.id} <- {planner}: {r.status}: {r.message}")
                    return r  # the planner's own result, unchanged
                if kind == "left":
                    if handle.is_cancel_requested:
                        return self._result(handle, job, "canceled", f"canceled (planner {planner} left)")
                    continue
                if job.remote is not None:  # give the forwarded goal up
                    job.remote.cancel_goal_async()
                if kind == "deadline":
                    return self._result(handle, job, "timeout", self._timeout_message(job, planner))
                return self._result(handle, job, "canceled", "the dispatcher is shutting down")
        except Exception as e:  # never leave a goal unanswered
            self.get_logger().error(f"request {job.id}: {type(e).__name__}: {e}")
            if handle.is_active:
                handle.abort()
            return PlanTaskMotion.Result(success=False, status="error", message=f"dispatcher error: {e}")
        finally:
            self._end_job(job)

    # ------------------------------------------------------------------ shutdown
    def stop(self) -> None:
        """Answer every request in flight: the dispatcher is shutting down."""
        with self._lock:
            self._stopping = True
            jobs = list(self._jobs.values())
        for job in jobs:
            if job.remote is not None:
                job.remote.cancel_goal_async()
            self._settle(job, job.outcome, "shutdown", None)


def main(args: list[str] | None = None) -> int:
    return node_main("tmkit_dispatcher", lambda: _main(args))


def _main(args: list[str] | None) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    init_rclpy(args if args is not None else sys.argv)
    try:
        node = DispatcherNode()
    except ValueError as e:  # a bad parameter: say which, no traceback
        print(f"tmkit_dispatcher: {e}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    spin_until_shutdown(node, MultiThreadedExecutor(num_threads=4), stop=node.stop)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
