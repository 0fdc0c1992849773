"""Anytime task-motion planning: a shorter task plan, asked for once the first one refines,
kept when it refines too; only when the time left pays for it, never deterministic."""

import pytest

from tmkit_planner.checker import check_plan
from tmkit_planner.scene import load_scene
from tmkit_planner.tamp import IMPROVE_FACTOR, IMPROVE_MIN_SEARCH, TampOptions, improve_deadlines, plan_tamp

#: On panda_blocks, lama-first's plan for this goal (after action elimination) is 14 actions:
#: it builds and unbuilds towers on its way; the shortest is 6 (c off a, a to table_0_0, b on c).
DETOUR_GOAL = "(and (ontable block_a table_0_0) (on block_b block_c))"


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


def test_a_deadline_that_leaves_no_time_asks_for_no_improvement():
    # the first plan took 1 s: a try needs IMPROVE_FACTOR times that left
    assert improve_deadlines(1.0, 100.0, 100.0 + IMPROVE_FACTOR * 1.0 - 0.01) is None
    assert improve_deadlines(1.0, 100.0, 100.0) is None
    assert improve_deadlines(1.0, 100.0, 99.0) is None  # past it
    # enough left: the search gets as long as the first plan took
    assert improve_deadlines(1.0, 100.0, 160.0) == 101.0
    # a quick first plan: the search gets the minimum, if that fits before 2 * spent ahead
    assert improve_deadlines(0.01, 5.0, 6.0) == 5.0 + IMPROVE_MIN_SEARCH
    assert improve_deadlines(0.01, 5.0, 5.0 + IMPROVE_MIN_SEARCH) is None


@pytest.mark.slow
def test_a_longer_first_task_plan_is_shortened(panda):
    res = plan_tamp(panda, goal=DETOUR_GOAL, options=TampOptions(timeout=300, seed=0))
    assert res.ok, res.message
    st = res.stats
    assert st.improve_attempts >= 1 and st.improvements >= 1
    assert st.candidates >= 2  # the first plan, then each shorter one
    assert len(res.task_plan) < 14
    assert st.horizon == len(res.task_plan)
    assert res.task_plan[-1] == "STACK block_b block_c"
    assert check_plan(panda, res.plan).ok
    acts = [op for op in res.plan.ops if type(op).__name__ == "Action"]
    assert [a.text for a in acts] == res.task_plan


@pytest.mark.slow
def test_deterministic_and_anytime_off_keep_the_first_plan(panda):
    det = plan_tamp(panda, goal=DETOUR_GOAL, options=TampOptions(timeout=300, seed=0, deterministic=True))
    assert det.ok, det.message
    assert det.stats.improve_attempts == 0 and det.stats.improvements == 0
    assert len(det.task_plan) == 14 and det.stats.candidates == 1
    off = plan_tamp(panda, goal=DETOUR_GOAL, options=TampOptions(timeout=300, seed=0, anytime=False))
    assert off.ok, off.message
    assert off.stats.improve_attempts == 0 and off.task_plan == det.task_plan


def test_sussman_is_not_shortened_but_was_tried(panda):
    """lama-first's six actions are the shortest: the search finds nothing, the plan stays."""
    res = plan_tamp(panda, goal="(and (on block_a block_b) (on block_b block_c))", options=TampOptions(seed=1))
    assert res.ok, res.message
    assert res.stats.improve_attempts == 1 and res.stats.improvements == 0
    assert len(res.task_plan) == 6 and res.stats.candidates == 1
