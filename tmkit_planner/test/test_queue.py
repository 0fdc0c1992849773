"""The planner node's request queue, without ROS and without planning (a stand-in service)."""

from __future__ import annotations

import logging
import threading

import pytest

from tmkit_planner.service import CheckAnswer, PlanAnswer, TaskRequest
from tmkit_planner.service.queue import CheckFailed, RequestQueue


class _Service:
    default_scene = "panda_blocks"
    default_timeout = 5.0
    default_seed = 0

    def __init__(self, refuse: bool = False):
        self.refuse = refuse
        self.planned: list[TaskRequest] = []
        self.release = threading.Event()
        self.release.set()

    def precheck(self, req):
        return PlanAnswer(False, "invalid_request", "refused") if self.refuse else None

    def plan(self, req, progress=None, cancel=None):
        self.release.wait(5)
        self.planned.append(req)
        return PlanAnswer(False, "failed", "no plan")

    def check(self, plan_file, scene, start, resolution, cancel=None):
        if plan_file == "raise":
            raise ValueError("bad plan")
        return CheckAnswer(True, f"{len(plan_file)} characters from {start}")


LOG = logging.getLogger("test_queue")


def test_a_request_is_planned_within_its_timeout_and_a_refusal_is_answered_at_once():
    svc = _Service()
    q = RequestQueue(svc, None, LOG, max_in_flight=4)
    ans = q.plan(TaskRequest(goal="(on a b)", timeout=2.0))
    assert ans.status == "failed" and len(svc.planned) == 1
    assert 0 < svc.planned[0].timeout <= 2.0  # what is left of the request's timeout
    svc.refuse = True
    assert q.plan(TaskRequest(goal="(on a b)")).status == "invalid_request"
    assert len(svc.planned) == 1


def test_beyond_max_in_flight_a_request_is_answered_busy_and_after_stop_canceled():
    svc = _Service()
    svc.release.clear()
    q = RequestQueue(svc, None, LOG, max_in_flight=1)
    first = threading.Thread(target=q.plan, args=(TaskRequest(goal="(on a b)"),))
    first.start()
    try:
        while not q._in_flight:  # the first request holds the one place
            threading.Event().wait(0.01)
        busy = q.plan(TaskRequest(goal="(on a b)"))
        assert busy.status == "error" and "busy (1 requests in flight)" in busy.message
    finally:
        svc.release.set()
        first.join(5)
    q.stop()
    assert q.plan(TaskRequest(goal="(on a b)")).status == "canceled"


def test_a_check_runs_on_a_check_thread_and_a_failing_one_raises():
    q = RequestQueue(_Service(), None, LOG, max_in_flight=4, max_checks_in_flight=1)
    ans = q.check("a move\n", "", lambda: {"j": 0.0}, 0.0)
    assert ans.ok and ans.message == "7 characters from {'j': 0.0}"
    with pytest.raises(CheckFailed, match="ValueError: bad plan"):
        q.check("raise", "", lambda: None, 0.0)
    q.stop()
    with pytest.raises(CheckFailed, match="the planner is shutting down"):
        q.check("a move\n", "", lambda: None, 0.0)
