"""Start headers: a plan's leading one-waypoint motion is its start configuration."""

from __future__ import annotations

import pytest

from tmkit_planner import planfile
from tmkit_planner.planfile.start import (
    StartHeaderMismatch,
    header_file,
    plan_start,
    settle_start_header,
    start_header,
    with_start_header,
)

BODY = "a PICK x\nm j1 j2\np 0 0\np 1 1\n"


def test_a_leading_one_waypoint_motion_is_the_header():
    plan = planfile.parse_string("# start\nm j1 j2 j3\np 0.5 -1 2\n" + BODY)
    assert start_header(plan) == {"j1": 0.5, "j2": -1.0, "j3": 2.0}
    assert start_header(planfile.parse_string("m j1\np 3\n")) == {"j1": 3.0}  # TMKit's q0.tmp


@pytest.mark.parametrize("text", [BODY, "m j1 j2\np 0 0\np 1 1\n", ""])
def test_no_header(text):
    assert start_header(planfile.parse_string(text)) is None


def test_an_explicit_start_wins():
    plan = planfile.parse_string("m j1\np 0.5\n" + BODY)
    assert plan_start(plan) == {"j1": 0.5}
    assert plan_start(plan, planfile.parse_string("m j1\np 0.25\n")) == {"j1": 0.25}
    assert plan_start(plan, {"j2": 1}) == {"j2": 1.0}
    assert plan_start(planfile.parse_string(BODY)) is None
    with pytest.raises(ValueError, match="exactly one 'm' line and one 'p' line"):
        plan_start(plan, planfile.parse_string(BODY))


def test_with_start_header_adds_or_replaces():
    body = planfile.parse_string(BODY)
    headed = with_start_header(body, ["j1", "j2"], [0.1, 0.2])
    assert start_header(headed) == {"j1": 0.1, "j2": 0.2} and headed.ops[1:] == body.ops
    again = with_start_header(headed, ["j1"], [9.0])
    assert start_header(again) == {"j1": 9.0} and again.ops[1:] == body.ops
    # what is written reads back with the same header
    assert start_header(planfile.parse_string(planfile.dumps(again))) == {"j1": 9.0}
    with pytest.raises(ValueError, match="needs 2 values"):
        with_start_header(body, ["j1", "j2"], [1.0])


def test_header_file_holds_only_the_header():
    path = header_file("m j1 j2\np 0.5 1.5\n" + BODY)
    assert path is not None
    assert planfile.parse_file(path).configuration() == {"j1": 0.5, "j2": 1.5}
    assert header_file(BODY) is None
    assert header_file("m j1\np 1 2\n") is None  # does not parse: the consumer reports it


def test_a_header_where_the_robot_is_settles_to_a_motion_of_length_zero():
    plan = planfile.parse_string("m j1 j2 other\np 0.5 1.5 7\n" + BODY)
    settled = settle_start_header(plan, {"j1": 0.5004, "j2": 1.4999, "j3": 0.0}, tolerance=1e-3)
    # the header now holds the current values (no jump, nothing to move); a variable the
    # robot does not name is left for the consumer to report; the ops after it are unchanged
    assert start_header(settled) == {"j1": 0.5004, "j2": 1.4999, "other": 7.0}
    assert settled.ops[1:] == plan.ops[1:] and len(settled) == len(plan)
    body = planfile.parse_string(BODY)
    assert settle_start_header(body, {"j1": 5.0}, 1e-3) is body  # no header: unchanged


def test_a_header_elsewhere_is_refused_naming_the_joints():
    plan = planfile.parse_string("m j1 j2 j3\np 0.5 1.5 2\n" + BODY)
    with pytest.raises(StartHeaderMismatch) as e:
        settle_start_header(plan, {"j1": 0.5, "j2": 1.0, "j3": 2.5}, tolerance=0.01)
    msg = str(e.value)
    assert "start header" in msg and "does not match where the robot is" in msg
    assert "j2 = 1.5 (robot at 1)" in msg and "j3 = 2 (robot at 2.5)" in msg and "j1 =" not in msg
    assert "0.01" in msg
