"""The executor's job logic without ROS: refusal rules, checks, streaming, reports and the world.

Real scene, Pinocchio and coal; the output is collected in lists (no DDS). The stream keeps
simulated time (:class:`SimClock`): a plan streams at once, with the stamps of real time."""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path

import numpy as np
import pytest
from simclock import SimClock

from tmkit_executor.execution import ExecutionRequest, ExecutionSettings, Executor
from tmkit_executor.stream import EventKind
from tmkit_planner import planfile
from tmkit_planner.planfile.start import with_start_header
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.assumed import assumed_world, header_text
from tmkit_planner.scene.spec import xyzquat_to_pose

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"
ARM = [f"panda_joint{i}" for i in range(1, 8)]


class Collect:
    """An ExecutionOutput that keeps everything; ``first_state`` is set at the first streamed state."""

    def __init__(self) -> None:
        self.clock = 1_000_000_000
        self.states: list[tuple[np.ndarray, int]] = []
        self.reparents: list[tuple[str, str, int]] = []
        self.actions: list[tuple[int, str, str | None]] = []
        self.reports = []
        self.worlds = []
        self.logs: list[tuple[str, str]] = []
        self.first_state = threading.Event()

    def now_ns(self) -> int:
        self.clock += 1000
        return self.clock

    def joint_state(self, q, qd, stamp_ns):
        self.states.append((np.array(q), stamp_ns))
        self.first_state.set()

    def reparent(self, ev, stamp_ns):
        self.reparents.append((ev.frame, ev.new_parent, stamp_ns))

    def action(self, ev, stamp_ns, failed=None):
        self.actions.append((ev.op_index, ev.kind.value, failed))

    def report(self, report):
        self.reports.append(report)

    def world(self, world):
        self.worlds.append(world)

    def log(self, level, text):
        self.logs.append((level, text))


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


def _executor(scene, clock: SimClock | None = None, **settings):
    out = Collect()
    s = ExecutionSettings(**settings)
    clock = clock or SimClock()
    return Executor(scene, out, lambda: s, clock=clock.now_ns, sleep=clock.sleep), out


def _run(ex: Executor, req: ExecutionRequest, timeout: float = 120.0):
    job = ex.start_job(req)
    res = job.wait(timeout)
    assert res is not None, "the job did not end"
    return res


def _wiggle(scene, q, dq=0.05) -> planfile.Plan:
    a = q[: len(ARM)].tolist()
    b = list(a)
    b[0] += dq
    return planfile.Plan([planfile.MotionPlan(tuple(ARM), [a, b, a])])


def test_a_plan_file_that_does_not_parse_is_refused_with_its_line(scene):
    ex, out = _executor(scene)
    res = _run(ex, ExecutionRequest(text="a move\nm panda_joint1\np 0.0\np 0.1 oops\n"))
    assert (res.success, res.status) == (False, "rejected")
    assert res.message.startswith("<plan_file>:4:"), res.message
    assert not res.report.ok and res.report.op_index == -1
    assert out.reports == [res.report] and not out.states
    assert out.logs[-1][0] == "error" and "refused" in out.logs[-1][1]


@pytest.mark.parametrize(
    ("request_", "expected"),
    [
        (ExecutionRequest(text=""), "the plan has no ops"),
        (ExecutionRequest(text="a noop\n", speed_scale=2.0), "speed_scale"),
        (ExecutionRequest(error="bad TaskMotionPlan: op 0: unknown op type 7"), "unknown op type 7"),
    ],
)
def test_requests_that_cannot_run_are_refused_naming_why(scene, request_, expected):
    ex, out = _executor(scene)
    res = _run(ex, request_)
    assert res.status == "rejected" and expected in res.message, res.message
    assert out.reports and expected in " ".join(out.reports[-1].violations)
    assert not out.states


def test_a_start_header_far_from_the_robot_is_refused_at_op_0(scene):
    ex, out = _executor(scene)
    far = scene.start_q.copy()
    far[0] += 0.5
    plan = with_start_header(_wiggle(scene, far), scene.joint_names, far)
    res = _run(ex, ExecutionRequest(plan=plan))
    assert res.status == "rejected"
    assert (res.report.op_index, res.report.waypoint_index) == (0, 0)
    assert not out.states


def test_a_colliding_plan_is_refused_before_anything_moves(scene):
    ex, out = _executor(scene)
    res = _run(ex, ExecutionRequest(text=(DATA / "panda_carry_into_table.tmp").read_text()))
    assert res.status == "rejected" and res.message.startswith("plan invalid at op "), res.message
    assert res.report.op_index >= 0 and res.report.violations
    assert not out.states and not out.reparents


def test_allow_unchecked_streams_a_colliding_plan_until_the_online_check_stops_it(scene):
    ex, out = _executor(scene, allow_unchecked=True, rate=100.0)
    res = _run(ex, ExecutionRequest(text=(DATA / "panda_carry_into_table.tmp").read_text()))
    assert res.status == "aborted" and res.message.startswith("stopped at op "), res.message
    assert not res.report.ok and res.report.violations and res.report.op_index >= 0
    assert any(level == "warning" and "allow_unchecked" in text for level, text in out.logs)
    assert out.states, "states before the collision were streamed"
    assert out.reports[-1] is res.report


def test_a_valid_plan_streams_checked_states_reports_and_updates_the_world(scene):
    ex, out = _executor(scene, rate=100.0, report_period=0.5)
    v0 = ex.world.version
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    res = _run(ex, ExecutionRequest(plan=plan, source="test"))
    assert (res.success, res.status) == (True, "succeeded"), res.message
    assert res.ops_executed == len(plan.ops)
    assert res.schedule is not None and len(out.states) == len(res.schedule)
    stamps = [s for _, s in out.states]
    assert set(np.diff(stamps).tolist()) == {10_000_000}, "one state every period of 100 Hz"
    # the final report: every state checked, the plan's clearance
    assert res.report.ok and res.report.states_checked == len(res.schedule)
    assert res.report.min_distance is not None and res.report.min_distance > 0
    running = [r for r in out.reports if r.op_index >= 0]
    assert running and all(r.ok for r in running)
    assert [r.states_checked for r in running] == sorted(r.states_checked for r in running)
    # events: the action started and finished, two reparents, each a new world
    assert [(i, k) for i, k, _ in out.actions] == [(0, "action_started"), (0, "action_finished")]
    assert [(f, p) for f, p, _ in out.reparents] == [("block_c", "panda_hand_tcp"), ("block_c", "table")]
    assert res.world_version == ex.world.version >= v0 + 2
    q, st = ex.current()
    assert np.allclose(q, out.states[-1][0])
    assert st.parent("block_c") == "table"


def test_a_cancelled_job_holds_the_last_state_and_frees_the_executor(scene):
    clock = SimClock(hold_from=2)  # the stream waits after its first state
    ex, out = _executor(scene, clock, rate=100.0)
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    job = ex.start_job(ExecutionRequest(plan=plan))
    assert out.first_state.wait(60), "no state streamed"
    assert not ex.try_reserve(), "one job at a time"
    with pytest.raises(RuntimeError, match="already executing"):
        ex.start_job(ExecutionRequest(plan=plan))
    ex.cancel()
    clock.release()
    assert job.done.wait(10.0)
    res = job.wait(10.0)
    assert res is not None and res.status == "canceled" and not res.success
    assert res.report.ok, "a cancel is not a violation"
    assert np.allclose(ex.current()[0], out.states[-1][0])
    # the action that was running when the stream stopped is reported failed, with the message
    assert out.actions[0][:2] == (0, EventKind.ACTION_STARTED.value)
    assert out.actions[-1] == (0, EventKind.ACTION_STARTED.value, res.message)  # the open action, failed
    assert ex.try_reserve(), "free again"


def test_settings_are_read_when_a_job_starts(scene):
    out = Collect()
    settings = [ExecutionSettings(rate=50.0)]
    clock = SimClock()
    ex = Executor(scene, out, lambda: settings[-1], clock=clock.now_ns, sleep=clock.sleep)
    plan = _wiggle(scene, scene.start_q)
    first = _run(ex, ExecutionRequest(plan=plan))
    settings.append(dataclasses.replace(settings[-1], rate=200.0))
    second = _run(ex, ExecutionRequest(plan=plan))
    assert first.success and second.success
    assert first.schedule.rate == 50.0 and second.schedule.rate == 200.0


def test_idle_states_are_published_only_while_no_job_streams(scene):
    clock = SimClock(hold_from=2)  # the stream waits after its first state
    ex, out = _executor(scene, clock, rate=100.0)
    idle: list[np.ndarray] = []
    assert ex.when_idle(lambda q: idle.append(q.copy()))
    assert np.array_equal(idle[0], scene.start_q)
    job = ex.start_job(ExecutionRequest(plan=planfile.parse_file(DATA / "panda_unstack_c.tmp")))
    assert out.first_state.wait(60), "no state streamed"
    assert not ex.when_idle(lambda q: idle.append(q.copy()))
    assert len(idle) == 1
    ex.cancel()
    clock.release()
    assert job.wait(10.0) is not None
    assert ex.when_idle(lambda q: idle.append(q.copy()))
    assert np.allclose(idle[-1], out.states[-1][0]), "idle again: where the stream stopped"


def _shifted(state, frame: str, dx: float):
    pose = list(state.poses[state.index(frame)])
    pose[0] += dx
    return state.with_parent(frame, state.parent(frame), xyzquat_to_pose(pose))


def test_a_plan_made_for_a_world_15_cm_off_is_refused_before_anything_moves(scene):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    there = _shifted(_shifted(scene.initial_state, "block_a", 0.15), "block_c", 0.15)
    made_for = assumed_world(scene, plan, there, 1)
    ex, out = _executor(scene)
    for req in (
        ExecutionRequest(text=planfile.dumps(plan, header=header_text(made_for))),  # the plan file's header
        ExecutionRequest(plan=plan, world=made_for),  # TaskMotionPlan's world fields
    ):
        res = _run(ex, req)
        assert res.status == "rejected", res.message
        assert res.message.startswith("the plan was made for another world (world version 1; this executor holds")
        assert "frame block_a on table" in res.message and "150.0 mm away (tolerance 1 mm)" in res.message
        assert any(v.startswith("frame block_a on table") for v in res.report.violations)
    assert not out.states and not out.reparents and ex.world.version == 1
    # the world it was made for is this executor's: it runs
    res = _run(ex, ExecutionRequest(plan=plan, world=assumed_world(scene, plan, scene.initial_state, 1)))
    assert res.status == "succeeded", res.message


def test_a_plan_made_before_the_world_changed_is_refused_naming_the_frame(scene):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    stale = planfile.dumps(plan, header=header_text(assumed_world(scene, plan, scene.initial_state, 1)))
    ex, _ = _executor(scene)
    assert _run(ex, ExecutionRequest(text=stale)).status == "succeeded"  # block_c is now on the table
    res = _run(ex, ExecutionRequest(text=stale))
    assert res.status == "rejected"
    assert "frame block_c: the plan assumes it on block_a, the world has it on table" in res.message
    # a malformed header is a located refusal too
    res = _run(ex, ExecutionRequest(text="# tmkit-world 1 panda_blocks\n# tmkit-frame block_c\na move\n"))
    assert res.status == "rejected" and res.message.startswith("<plan_file>:2:"), res.message


def test_a_plan_without_a_world_has_its_reparents_judged_by_geometry(scene):
    ex, out = _executor(scene)
    res = _run(ex, ExecutionRequest(text="a PICK-UP block_a\nr block_a panda_hand_tcp\n"))
    assert res.status == "rejected"
    assert "grasp of block_a by panda_hand_tcp from afar" in res.message
    assert not out.reparents
