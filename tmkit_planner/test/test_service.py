"""The planning service without ROS: what the planner node serves, request in, answer out."""

from pathlib import Path

import numpy as np
import pytest

from tmkit_planner import planfile
from tmkit_planner.planfile.start import start_header
from tmkit_planner.scene import resolve_scene
from tmkit_planner.scene.world import WorldState
from tmkit_planner.semantics.loader import load_semantics
from tmkit_planner.service import PlanningService, TaskRequest
from tmkit_planner.tamp import TampOptions
from tmkit_planner.trajectory.timeplan import streamed_path_violation

DATA = Path(__file__).parent / "data"
GOAL = "(on block_c block_b)"


@pytest.fixture(scope="module")
def service():
    return PlanningService(scene="panda_blocks", timeout=60, seed=1, options=TampOptions(deterministic=True))


@pytest.fixture(scope="module")
def panda(service):
    return service.scene("")


def test_a_goal_is_planned_into_a_plan_file_with_its_start(service, panda):
    ans = service.plan(TaskRequest(goal=GOAL))
    assert ans.success and ans.status == "success", ans.message
    assert ans.world_version == 0 and ans.scene is panda
    assert ans.result.task_plan == ["UNSTACK block_c block_a", "STACK block_c block_b"]
    # the plan file: a header comment, the start header, then the plan's ops
    assert ans.plan_file.startswith("# tmkit plan on scene panda_blocks from the scene file's start: ")
    parsed = planfile.parse_string(ans.plan_file)
    assert parsed == ans.file_plan.geometry()
    assert parsed.ops[1:] == ans.result.plan.geometry().ops
    assert start_header(parsed) == pytest.approx(panda.q_to_dict(panda.start_q))
    assert int(ans.statistics["candidates"]) >= 1 and float(ans.statistics["total_time"]) > 0
    # what was returned passes the service's own check
    chk = service.check(ans.plan_file)
    assert chk.ok, chk.message


@pytest.mark.parametrize(
    ("request_", "message"),
    [
        (TaskRequest(goal=GOAL, problem="(define (problem p))"), "give exactly one of goal"),
        (TaskRequest(), "give exactly one of goal"),
        (TaskRequest(goal="(on block_c block_z)"), "unknown object 'block_z'"),
        (TaskRequest(goal="on block_c block_b"), "the goal must be a PDDL formula in parentheses"),
        (TaskRequest(goal=GOAL, domain="(define (domain d) (:predicates (p))"), "cannot parse the PDDL domain"),
        (TaskRequest(goal=GOAL, scene="no_such_scene"), "bad scene: "),
        (TaskRequest(goal=GOAL, start={"no_such_joint": 0.0}), "bad start state: "),
        (TaskRequest(goal=GOAL, timeout=1e9), "timeout"),
    ],
    ids=["goal-and-problem", "neither", "unknown-object", "not-a-formula", "bad-domain", "scene", "start", "timeout"],
)
def test_a_bad_request_is_refused_with_a_message_naming_it(service, request_, message):
    ans = service.plan(request_)
    assert not ans.success and ans.status == "invalid_request"
    assert message in ans.message, ans.message
    assert ans.plan_file == ""


def test_the_service_keeps_serving_after_a_refused_request(service):
    assert not service.plan(TaskRequest(goal="(on block_c block_z)")).success
    ans = service.plan(TaskRequest(goal="(on block_c block_a)"))  # already true: an empty plan
    assert ans.success, ans.message
    assert ans.result.task_plan == []


def test_a_start_world_is_planned_from_and_named(service, panda):
    q = panda.start_q.copy()
    q[0] = 0.3
    world = WorldState.of(panda, q, panda.initial_state, version=5)
    ans = service.plan(TaskRequest(goal=GOAL, world=world))
    assert ans.success, ans.message
    assert ans.world_version == 5
    assert "from world version 5: " in ans.plan_file.splitlines()[0]
    assert start_header(planfile.parse_string(ans.plan_file))["panda_joint1"] == pytest.approx(0.3)
    first_motion = ans.result.plan.motion_plans[0]
    assert np.allclose(first_motion.waypoints[0], q[: len(first_motion.variables)])


def test_a_world_of_another_scene_or_a_broken_world_is_refused(service, panda):
    other = WorldState.of(panda, panda.start_q, panda.initial_state, version=2)
    other = WorldState(**{**other.__dict__, "scene": "elsewhere"})
    ans = service.plan(TaskRequest(goal=GOAL, world=other))
    assert ans.status == "invalid_request"
    assert "it is a world of scene 'elsewhere', the request plans on scene 'panda_blocks'" in ans.message
    good = WorldState.of(panda, panda.start_q, panda.initial_state, version=2)
    broken = WorldState(**{**good.__dict__, "frames": ("no_such_frame", *good.frames[1:])})
    ans = service.plan(TaskRequest(goal=GOAL, world=broken))
    assert ans.status == "invalid_request" and ans.message.startswith("bad start world: "), ans.message


def test_a_coarse_resolution_still_gives_a_certified_trajectory():
    # sampled only at the motions' ends, the sweep across the table used to pass the
    # planner; every motion is now certified between its samples, whatever the resolution
    sweep = str(DATA / "semantics" / "sweep.py")
    svc = PlanningService(
        scene="panda_blocks",
        semantics=sweep,
        seed=4,
        options=TampOptions(resolution=10.0, max_step=None, deterministic=True),
    )
    start = load_semantics(sweep, svc.scene("")).start
    events = []
    ans = svc.plan(
        TaskRequest(goal="(swept)", start=svc.scene("").q_to_dict(start), timeout=20),
        progress=lambda kind, info: events.append((kind, info)),
    )
    assert ans.success, ans.message
    assert not [kind for kind, _ in events if kind == "replan"]
    assert streamed_path_violation(svc.scene(""), ans.result.plan, start_q=start) is None
    assert svc.options.seed == 0  # the service's own options are not changed by a request


def test_planning_can_be_canceled(service):
    ans = service.plan(TaskRequest(goal=GOAL), cancel=lambda: True)
    assert not ans.success and ans.status == "canceled"


def test_check_names_the_first_violation_and_bad_plan_files(service):
    good = (DATA / "panda_unstack_c.tmp").read_text()
    ok = service.check(good)
    assert ok.ok and ok.report.ok
    bad = service.check((DATA / "panda_carry_into_table.tmp").read_text())
    assert not bad.ok and "table" in bad.message
    assert bad.report.op_index == 2
    broken = service.check("m j1\np 1 2\n")
    assert not broken.ok and broken.message.startswith("<plan_file>:2:1: ")
    refused = service.check(good, resolution=1e-9)
    assert not refused.ok and "resolution" in refused.message
    elsewhere = service.check(good, scene="no_such_scene")
    assert not elsewhere.ok and elsewhere.message.startswith("bad scene: ")


def test_scenes_are_cached_by_name_and_by_text(service, panda):
    assert service.scene("panda_blocks") is service.scene("") is panda
    text = Path(resolve_scene("panda_blocks")).read_text()
    from_text = service.scene(text)
    assert from_text is service.scene(text) and from_text is not panda
    assert from_text.name == panda.name
