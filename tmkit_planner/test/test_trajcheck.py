"""Safety checks of timed motions (what the executor refuses) and the one plan walker."""

import math

import numpy as np
import pytest

from tmkit_planner.checker.walk import WalkError, walk
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene import load_scene
from tmkit_planner.trajectory.limits import Limits
from tmkit_planner.trajectory.timing import TimingError
from tmkit_planner.trajectory.trajcheck import (
    MAX_TIME_FROM_START,
    check_timed_motion,
    step_violations,
    validate_timed_plan,
)

LIM = Limits.from_velocity([2.0, 1.0])
NAMES = ("a", "b")


def _m(times, pos, vel=None):
    return MotionPlan(NAMES, pos, times, vel)


def test_the_fast_goal_is_refused_naming_joint_point_and_limit():
    point, why = check_timed_motion(_m([0.0, 0.004], [[0.0, 0.0], [1.5, 0.0]]), LIM)
    assert point == 1
    assert why == "point 1: a moves 1.5 in 0.004 s after point 0 (375/s), above its velocity limit 2/s x 1.05"


def test_times_above_the_maximum_are_refused():
    point, why = check_timed_motion(_m([0.0, 1e9], [[0.0, 0.0], [1.0, 0.0]]), LIM)
    assert point == 1 and f"above the maximum {MAX_TIME_FROM_START:g} s" in why


def test_given_velocities_and_the_interpolation_are_checked():
    # a point velocity above the limit
    point, why = check_timed_motion(_m([0.0, 1.0], [[0.0, 0.0], [0.5, 0.0]], [[0.0, 0.0], [0.0, 1.2]]), LIM)
    assert point == 1 and "velocity of b is 1.2/s" in why
    # both ends slow and the mean slow, but the cubic swings above the limit between them
    point, why = check_timed_motion(_m([0.0, 0.5], [[0.0, 0.0], [1.0, 0.0]], [[-1.0, 0.0], [-1.0, 0.0]]), LIM)
    assert point == 1 and why.startswith("between points 0 and 1: a reaches 3.5") and "cubic" in why
    # within limits: accepted
    assert check_timed_motion(_m([0.0, 1.0], [[0.0, 0.0], [0.5, 0.5]], [[0.0, 0.0], [0.0, 0.0]]), LIM) == (None, None)


def test_non_finite_values_cannot_even_be_built():
    with pytest.raises(ValueError, match="velocity of b at waypoint 1 is not finite"):
        _m([0.0, 1.0], [[0.0, 0.0], [0.5, 0.0]], [[0.0, 0.0], [0.0, math.nan]])
    with pytest.raises(ValueError, match="strictly increasing: waypoint 2"):
        _m([0.0, 1.0, 1.0], [[0.0, 0.0], [0.5, 0.0], [0.6, 0.0]])


def test_validate_timed_plan_names_the_op():
    scene = load_scene("panda_blocks")
    fast = MotionPlan(("panda_joint1",), [[0.0], [1.5]], [0.0, 0.004])
    why = validate_timed_plan(scene, Plan([Action("x"), fast]))
    assert why.op_index == 1 and why.waypoint_index == 1 and why.message.startswith("op 1: point 1: panda_joint1")
    untimed = MotionPlan(("panda_joint1",), [[0.0], [1.5]])
    assert validate_timed_plan(scene, Plan([untimed])) is None  # untimed motions are timed by the executor


def test_step_violations_of_a_received_stream():
    v = np.array([2.0, 1.0])
    assert step_violations(NAMES, np.zeros(2), np.array([0.01, 0.0]), 0.01, v) == []
    bad = step_violations(NAMES, np.zeros(2), np.array([0.0, 0.02]), 0.01, v)
    assert bad == ["velocity: b moves 0.02 in 0.01 s (2/s), above its limit 1/s x 1.05"]
    assert step_violations(NAMES, None, np.array([math.nan, 0.0]), 0.0, v) == ["non-finite position of a"]


def test_the_walker_gives_the_world_before_and_after_each_op():
    scene = load_scene("panda_blocks")
    q0 = scene.start_q
    w = np.array([[0.0], [0.3]])
    plan = Plan(
        [
            Action("PICK block_c"),
            MotionPlan(("panda_joint1",), w),
            Reparent("block_c", "panda_hand_tcp"),
            MotionPlan(("panda_joint1",), w[::-1]),
        ]
    )
    # the hand is nowhere near block_c: the walker's judge refuses the grasp, naming op and frame ...
    with pytest.raises(WalkError, match=r"op 2: grasp of block_c by panda_hand_tcp from afar: block_c is 0\.\d+ m"):
        list(walk(scene, plan))
    # ... and without the judge (what a picture of any plan walks) it is walked as written
    steps = list(walk(scene, plan, judge=False))
    assert [s.index for s in steps] == [0, 1, 2, 3]
    assert all(s.action == "PICK block_c" and s.action_index == 0 for s in steps)
    j = scene.joint_index("panda_joint1")
    assert steps[1].q_before[j] == q0[j] and steps[1].q_after[j] == 0.3
    assert steps[2].state_before.parent("block_c") != "panda_hand_tcp"
    assert steps[2].state_after.parent("block_c") == "panda_hand_tcp"
    assert steps[3].state_before is steps[2].state_after and steps[3].q_after[j] == 0.0
    with pytest.raises(WalkError, match=r"op 0: .*unknown frame 'nope'"):
        list(walk(scene, Plan([Reparent("nope", "table")])))
    with pytest.raises(WalkError, match="op 0: motion: variables not in robot"):
        list(walk(scene, Plan([MotionPlan(("elbow",), [[0.0]])])))


def test_the_streamed_interpolation_is_rechecked_finely():
    """What the planner returns is checked along the interpolation the executor
    streams: a timed motion through the table is named, a valid plan passes."""
    from pathlib import Path

    from tmkit_planner import planfile
    from tmkit_planner.scene import load_scene
    from tmkit_planner.trajectory.timeplan import streamed_path_violation, time_plan

    scene = load_scene("panda_blocks")
    data = Path(__file__).resolve().parent / "data"
    good = time_plan(scene, planfile.parse_file(data / "panda_unstack_c.tmp"))
    assert streamed_path_violation(scene, good) is None
    bad = planfile.parse_file(data / "panda_carry_into_table.tmp")
    why = streamed_path_violation(scene, bad)
    assert why is not None and why.startswith("op 2: between waypoints 2 and 3") and "table <-> block_c" in why, why
    # the timing certifies what it returns: a motion that collides even as straight lines is refused
    with pytest.raises(TimingError, match=r"op 2: segment \d+ -> \d+ is not collision-free even as the straight line"):
        time_plan(scene, bad)
