"""PlanningService.precheck: what needs no planning is refused at once; the rest is left to planning."""

from __future__ import annotations

import os
from importlib import resources

import pytest

from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldState
from tmkit_planner.service import PlanningService, TaskRequest

PANDA = (resources.files("tmkit_planner") / "scenes" / "panda_blocks.yaml").read_text()


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    root = tmp_path_factory.mktemp("root")
    os.mkfifo(root / "domain.fifo")
    return PlanningService(scene="panda_blocks", allowed_roots=str(root)), root


def test_a_valid_request_is_left_to_planning(service):
    s, _ = service
    assert s.precheck(TaskRequest(goal="(and (on block_a block_b) (on block_b block_c))")) is None


@pytest.mark.parametrize(
    "req,fragment",
    [
        (TaskRequest(goal="(on block_a block_z)"), "unknown object 'block_z'"),
        (TaskRequest(goal="(onn block_a block_b)"), "unknown predicate 'onn'"),
        (TaskRequest(goal="(on block_a"), "<goal>:1:12: cannot parse the goal formula: unexpected end of file"),
        (TaskRequest(goal="(on block_a block_b)", problem="(define (problem p))"), "give exactly one of goal"),
        (TaskRequest(goal="(on block_a block_b)", timeout=1e9), "timeout: must be 0"),
        (TaskRequest(goal="(on block_a block_b)", domain="/etc/hostname"), "outside the directories"),
    ],
)
def test_bad_requests_are_refused_without_planning(service, req, fragment):
    s, _ = service
    ans = s.precheck(req)
    assert ans is not None and not ans.success and ans.status == "invalid_request"
    assert fragment in ans.message, ans.message


def test_a_fifo_named_as_domain_is_refused_at_once(service):
    s, root = service
    ans = s.precheck(TaskRequest(goal="(on block_a block_b)", domain=str(root / "domain.fifo")))
    assert ans is not None and "not a regular file" in ans.message


def test_what_the_semantics_refuse_in_the_start_world_is_refused(service):
    s, _ = service
    d = WorldState.initial(load_scene("panda_blocks")).to_dict()
    d["frames"]["block_a"]["pose"][0] += 0.037  # on the table, between two of its locations
    d["frames"]["block_a"]["pose"][1] += 0.041
    ans = s.precheck(TaskRequest(goal="(on block_a block_b)", world=WorldState.from_dict(d)))
    assert ans is not None and ans.status == "invalid_request"
    assert "block_a stands on table but on none of its locations" in ans.message
    # and planning itself answers the same, as a refusal, not a crash
    planned = s.plan(TaskRequest(goal="(on block_a block_b)", world=WorldState.from_dict(d), deterministic=True))
    assert planned.status == "invalid_request" and "none of its locations" in planned.message


def test_a_scene_the_request_brings_is_not_loaded_by_the_precheck(service):
    s, _ = service
    yaml = PANDA.replace("name: panda_blocks", "name: panda_blocks_copy", 1)
    assert s.precheck(TaskRequest(goal="(on block_a block_z)", scene=yaml)) is None
    assert s.trusted_scene(yaml) is None  # left to the worker that plans it
    bad = s.plan(TaskRequest(goal="(on block_a block_b)", scene="name: x\n? [a]\n: 1\n"))
    assert bad.status == "invalid_request" and "a list cannot be a mapping key" in bad.message
