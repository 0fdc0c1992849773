"""System tests of the dispatcher: three real planner processes and a dispatcher process on this
machine, real clients in the test over DDS on loopback.

The planners plan one request at a time (``workers:=1``) in /dp1, /dp2, /dp3; the dispatcher
serves /dsp.  Which planner served a request is read from the planners' own logs.
"""

from __future__ import annotations

import json
import signal
import subprocess
import threading

import pytest
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.executors import MultiThreadedExecutor
from sysproc import expect_line, proc_env, start_tmkit, stop_proc, tmkit_cmd

from tmkit_msgs.action import PlanTaskMotion
from tmkit_msgs.srv import PlanTask
from tmkit_planner import planfile
from tmkit_ros.actions import ActionClient

pytestmark = pytest.mark.system

PLANNERS = ("/dp1", "/dp2", "/dp3")
DISPATCHER = "/dsp"
SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"
#: goals whose shortest task plan is unique on panda_blocks (so any planner gives the same one)
TASK_PLANS = {
    SUSSMAN: ["UNSTACK", "PUT-DOWN", "PICK-UP", "STACK", "PICK-UP", "STACK"],
    "(on block_c block_b)": ["UNSTACK", "STACK"],
    "(holding block_b)": ["PICK-UP"],
    "(on block_b block_a)": ["UNSTACK", "PUT-DOWN", "PICK-UP", "STACK"],
}
#: seconds any one answer may take here (a loaded 2-core machine; a SIGKILLed planner is
#: noticed when DDS's 20 s liveliness lease runs out)
ANSWER_WAIT = 400.0


class Proc:
    """A process whose merged output is collected line by line."""

    def __init__(self, p: subprocess.Popen, ready: str):
        self.p = p
        expect_line(p, ready, timeout=240, contains=True)
        self.lines: list[str] = []
        self.cv = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.p.stdout:
            with self.cv:
                self.lines.append(line)
                self.cv.notify_all()

    def count(self, text: str) -> int:
        with self.cv:
            return sum(text in line for line in self.lines)

    def wait_count(self, text: str, n: int, timeout: float = 60.0) -> None:
        with self.cv:
            ok = self.cv.wait_for(lambda: sum(text in line for line in self.lines) >= n, timeout)
        assert ok, f"no {n} lines with {text!r} in {timeout} s:\n{''.join(self.lines)}"

    def stop(self) -> None:
        stop_proc(self.p)


def start_planner(ns: str, out_dir) -> subprocess.Popen:
    return start_tmkit(
        "node",
        "planner",
        "--ros-args",
        *("-p", "scene:=panda_blocks", "-p", "workers:=1", "-p", "timeout:=60.0", "-p", "deterministic:=true"),
        *("-p", f"output_dir:={out_dir / ns.strip('/')}"),
        ns=ns,
        stderr=subprocess.STDOUT,
    )


def start_dispatcher(ns: str, planners, *params: str) -> Proc:
    p = start_tmkit(
        "node",
        "dispatcher",
        "--ros-args",
        "-p",
        f"planners:={','.join(planners)}",
        *params,
        ns=ns,
        stderr=subprocess.STDOUT,
    )
    return Proc(p, "ready: serving")


class Client:
    """PlanTask and PlanTaskMotion clients in the test process, spun on a background thread."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("tmkit_dispatch_test", context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.executor.add_node(self.node)
        self.clients: dict[str, object] = {}
        self.actions: dict[str, ActionClient] = {}
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def plan_client(self, ns: str):
        if ns not in self.clients:
            self.clients[ns] = self.node.create_client(PlanTask, f"{ns}/tmkit/plan_task")
        c = self.clients[ns]
        assert c.wait_for_service(timeout_sec=60), f"no {ns}/tmkit/plan_task"
        return c

    def action_client(self, ns: str) -> ActionClient:
        if ns not in self.actions:
            self.actions[ns] = ActionClient(self.node, PlanTaskMotion, f"{ns}/tmkit/plan_task_motion")
        a = self.actions[ns]
        assert a.wait_for_server(timeout_sec=60), f"no {ns}/tmkit/plan_task_motion"
        return a

    def call_all(self, targets: list[str], requests: list[tuple[str, int]]) -> list[PlanTask.Response]:
        """Send every request at once (request i to targets[i]); wait for every answer."""
        futs = [
            self.plan_client(ns).call_async(PlanTask.Request(goal=g, seed=s, timeout=60.0))
            for ns, (g, s) in zip(targets, requests, strict=True)
        ]
        return [wait(f, ANSWER_WAIT, f"answer to {r}") for f, r in zip(futs, requests, strict=True)]

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait(fut, timeout: float, what: str):
    ev = threading.Event()
    fut.add_done_callback(lambda f: ev.set())
    assert ev.wait(timeout), f"timed out waiting for {what}"
    return fut.result()


def actions(plan_file: str) -> list[str]:
    return [line for line in plan_file.splitlines() if line.startswith("a ")]


def key(success: bool, message: str, plan_file: str) -> tuple:
    """What a dispatched answer must share with a direct one: the outcome and the task plan,
    but for the table slot a block is put down on.  That slot, and the waypoints, a planner
    chooses by its own history and load (Z3's models depend on the solver's past in a
    process, IK and OMPL stop on time): the same planner asked twice may choose another.
    That the dispatcher forwards a planner's answer unchanged is checked against the plan
    files the planners write."""
    if not success:
        return (False, message)
    return (True, [" ".join("table" if w.startswith("table_") else w for w in a.split()) for a in actions(plan_file)])


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    out = tmp_path_factory.mktemp("plans")
    procs = {ns: start_planner(ns, out) for ns in PLANNERS}
    planners: dict[str, Proc] = {}
    try:
        for ns, p in procs.items():
            planners[ns] = Proc(p, "ready:")
        dsp = start_dispatcher(DISPATCHER, PLANNERS)
        dsp.wait_count("(3 of 3)", 1)
        client = Client()
        yield planners, dsp, client, out
        client.close()
        dsp.stop()
    finally:
        for p in procs.values():
            stop_proc(p)
        for pl in planners.values():
            stop_proc(pl.p)


def planning_counts(planners: dict[str, Proc]) -> dict[str, int]:
    return {ns: p.count("planning: goal") for ns, p in planners.items()}


def test_concurrent_requests_are_spread_and_answered_as_a_direct_call(stack):
    planners, _dsp, client, out = stack
    requests = [
        (SUSSMAN, 1),
        ("(on block_c block_b)", 2),
        ("(holding block_b)", 3),
        ("(on block_b block_a)", 4),
        ("(on block_a block_q)", 5),
        (SUSSMAN, 6),
    ]
    before = planning_counts(planners)
    got = client.call_all([DISPATCHER] * len(requests), requests)
    # every planner served some (each logs the requests it plans)
    for ns, p in planners.items():
        p.wait_count("planning: goal", before[ns] + 1)
    after = planning_counts(planners)
    served = {ns: after[ns] - before[ns] for ns in PLANNERS}
    # (a planner may refuse the bad request before planning, without that log line)
    planned = sum(g in TASK_PLANS for g, _ in requests)
    assert all(n >= 1 for n in served.values()) and planned <= sum(served.values()) <= len(requests), served
    for (g, _), r in zip(requests, got, strict=True):
        if g in TASK_PLANS:
            assert r.success, r.message
            assert [a.split()[1] for a in actions(r.plan_file)] == TASK_PLANS[g]
            # per action the arm's motion and the fingers' (closing on a grasp, opening on a release)
            assert len(r.trajectories) == 2 * len(TASK_PLANS[g]) and r.plan.ops
            # the answer is a planner's own: the plan file that planner wrote
            wrote = [planfile.parse_file(f) for f in out.glob("*/plan-*.tmp")]
            assert planfile.parse_string(r.plan_file) in wrote
        else:
            assert not r.success and "unknown object 'block_q'" in r.message
    # the same requests sent to the planners directly give the same answers
    direct = client.call_all([PLANNERS[i % 3] for i in range(len(requests))], requests)
    assert [key(r.success, r.message, r.plan_file) for r in got] == [
        key(r.success, r.message, r.plan_file) for r in direct
    ]


@pytest.mark.parametrize(
    "victim,sig,says",
    [
        # a crash: the planner is noticed gone when DDS's liveliness lease runs out
        ("/dp2", signal.SIGKILL, ("planner /dp2 left; sending its",)),
        # a planner told to stop answers its running request "canceled", or leaves first
        ("/dp1", signal.SIGTERM, ("planner /dp1 stopped under it", "planner /dp1 left; sending its")),
    ],
    ids=["SIGKILL", "SIGTERM"],
)
def test_killing_a_planner_mid_request_still_answers_every_request(stack, victim, sig, says):
    planners, dsp, client, out = stack
    requests = [(SUSSMAN, 20 + i) for i in range(6)]
    before = planning_counts(planners)
    resent = {m: dsp.count(m) for m in says}
    left, back = dsp.count(f"planner {victim} left"), dsp.count("(3 of 3)")
    futs = [
        client.plan_client(DISPATCHER).call_async(PlanTask.Request(goal=g, seed=s, timeout=60.0)) for g, s in requests
    ]
    planners[victim].wait_count("planning: goal", before[victim] + 1, timeout=120)  # it is planning one now
    planners[victim].p.send_signal(sig)
    try:
        got = [wait(f, ANSWER_WAIT, f"answer to {r}") for f, r in zip(futs, requests, strict=True)]
        for r in got:
            assert r.success, r.message
            assert [a.split()[1] for a in actions(r.plan_file)] == TASK_PLANS[SUSSMAN]
        dsp.wait_count(f"planner {victim} left", left + 1)
        assert any(dsp.count(m) > n for m, n in resent.items()), "".join(dsp.lines)
        assert dsp.count("(2 of 3)") >= 1
    finally:  # the planner comes back and is served again
        planners[victim].p.wait(timeout=30)
        planners[victim] = Proc(start_planner(victim, out), "ready:")
        dsp.wait_count("(3 of 3)", back + 1, timeout=120)


def test_the_planning_action_is_forwarded_with_feedback_and_cancel(stack):
    _planners, _dsp, client, _out = stack
    goal = PlanTaskMotion.Goal(goal="(on block_c block_b)", seed=3, timeout=60.0)
    results = {}
    for ns in (DISPATCHER, PLANNERS[0]):
        feedback = []
        a = client.action_client(ns)
        handle = wait(a.send_goal_async(goal, feedback_callback=feedback.append), 60, "goal response")
        assert handle.accepted
        res = wait(handle.get_result_async(), ANSWER_WAIT, "goal result")
        assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
        assert feedback and feedback[0].feedback.phase == "loading"
        results[ns] = (res.result.status, key(res.result.success, res.result.message, res.result.plan_file))
    assert results[DISPATCHER] == results[PLANNERS[0]] == ("success", (True, results[DISPATCHER][1][1]))
    # cancel after the first feedback: the forwarded goal is canceled and says so
    feedback = []
    got_feedback = threading.Event()

    def on_feedback(m):
        feedback.append(m)
        got_feedback.set()

    a = client.action_client(DISPATCHER)
    handle = wait(a.send_goal_async(PlanTaskMotion.Goal(goal=SUSSMAN, timeout=60.0), on_feedback), 60, "accept")
    assert got_feedback.wait(120)
    wait(handle.cancel_goal_async(), 60, "cancel response")
    res = wait(handle.get_result_async(), ANSWER_WAIT, "canceled result")
    assert res.status == GoalStatus.STATUS_CANCELED
    assert res.result.status == "canceled" and not res.result.success


def test_with_no_planner_left_a_request_gets_an_error_naming_them():
    dsp = start_dispatcher("/dsp_none", ["/nobody1", "/nobody2"], "-p", "wait:=0.5")
    client = Client()
    try:
        r = wait(client.plan_client("/dsp_none").call_async(PlanTask.Request(goal=SUSSMAN)), 60, "answer")
        assert not r.success
        assert "none of /nobody1, /nobody2 serves tmkit/plan_task" in r.message, r.message
        a = client.action_client("/dsp_none")
        h = wait(a.send_goal_async(PlanTaskMotion.Goal(goal=SUSSMAN)), 60, "accept")
        res = wait(h.get_result_async(), 60, "result")
        assert res.status == GoalStatus.STATUS_ABORTED and res.result.status == "error"
        assert "none of /nobody1, /nobody2 serves tmkit/plan_task_motion" in res.result.message
        assert dsp.p.poll() is None  # it keeps serving
    finally:
        client.close()
        dsp.stop()


def test_a_goal_canceled_while_it_waits_for_a_planner_ends_canceled():
    dsp = start_dispatcher("/dsp_wait", ["/nobody3"], "-p", "wait:=300.0")
    client = Client()
    try:
        h = wait(client.action_client("/dsp_wait").send_goal_async(PlanTaskMotion.Goal(goal=SUSSMAN)), 60, "accept")
        assert h.accepted
        wait(h.cancel_goal_async(), 60, "cancel response")
        res = wait(h.get_result_async(), 60, "result")
        assert res.status == GoalStatus.STATUS_CANCELED and res.result.status == "canceled", res.result.message
    finally:
        client.close()
        dsp.stop()


def test_bench_serve_through_a_dispatcher_spreads_the_load():
    r = subprocess.run(
        tmkit_cmd("bench", "serve", "--planners", "2", "--clients", "2", "--requests", "1", "--json"),
        capture_output=True,
        text=True,
        timeout=900,
        env=proc_env(),
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    # two requests at once: one to each planner
    assert res["served"] == {"p1": 1, "p2": 1}
    for mode in ("one_planner", "dispatcher_2_planners"):
        assert res["modes"][mode]["answered"] == res["modes"][mode]["succeeded"] == 2
    assert res["same_answers"] is True
    bad = subprocess.run(tmkit_cmd("bench", "serve", "--planners", "-1"), capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--planners" in bad.stderr and "Traceback" not in bad.stderr


def test_a_bad_planners_parameter_is_named_without_a_traceback():
    p = start_tmkit("node", "dispatcher", "--ros-args", "-p", "planners:=/p1,9x")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2
    assert "parameter planners: '9x' is not a ROS namespace" in err and "Traceback" not in err + out


def test_a_requests_own_timeout_bounds_the_forwarded_call(stack):
    planners, _dsp, client, _out = stack
    frozen = planners["/dp3"].p
    dsp = start_dispatcher("/dsp_t", ["/dp3"], "-p", "grace:=1.0")
    try:
        dsp.wait_count("(1 of 1)", 1)
        frozen.send_signal(signal.SIGSTOP)  # in the graph, but it cannot answer
        r = wait(client.plan_client("/dsp_t").call_async(PlanTask.Request(goal=SUSSMAN, timeout=2.0)), 60, "answer")
        assert not r.success
        assert "timeout: planner /dp3 did not answer within 3 s" in r.message, r.message
        h = wait(client.action_client("/dsp_t").send_goal_async(PlanTaskMotion.Goal(goal=SUSSMAN, timeout=2.0)), 60, "")
        res = wait(h.get_result_async(), 60, "result")
        assert res.status == GoalStatus.STATUS_ABORTED and res.result.status == "timeout", res.result.message
        assert dsp.p.poll() is None
    finally:
        frozen.send_signal(signal.SIGCONT)
        dsp.stop()
