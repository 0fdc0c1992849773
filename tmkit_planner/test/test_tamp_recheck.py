"""plan_tamp re-checks the interpolation the executor streams and replans with the next seed.

The sweep semantics (data/semantics/sweep.py) moves the low hand across the
table.  Planned with a checking resolution so coarse that only a motion's ends
are checked, the direct sweep passes the planner's own checks; the fine re-check
of the streamed interpolation finds the table, and every caller of plan_tamp
(the planning service, ``tmkit plan``, ``tmkit tmsmt``) gets that verdict.
"""

from pathlib import Path

import pytest

from tmkit_planner.scene import load_scene
from tmkit_planner.semantics_loader import load_semantics
from tmkit_planner.tamp import TampOptions, plan_tamp

SWEEP = str(Path(__file__).parent / "data" / "semantics" / "sweep.py")


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


def test_a_trajectory_through_the_table_is_replanned_then_refused(panda):
    sem = load_semantics(SWEEP, panda)
    events = []
    opts = TampOptions(resolution=10.0, max_step=None, timeout=20, seed=3, verify_attempts=2)
    res = plan_tamp(
        panda, goal="(swept)", semantics=sem, start=sem.start, options=opts, progress=lambda k, i: events.append((k, i))
    )
    assert not res.ok and res.status == "unreachable"
    assert "every planned trajectory grazed an obstacle between checked states (2 tries; last: op 1:" in res.message
    assert "table" in res.message
    replans = [info for kind, info in events if kind == "replan"]
    assert [r["attempt"] for r in replans] == [1, 2]
    assert all("collision" in r["reason"] and "table" in r["reason"] for r in replans)
    assert opts.seed == 3  # the caller's options are left as they were
    # each attempt planned the task again: two candidates, one per attempt
    assert [kind for kind, _ in events].count("candidate") == 2


def test_a_finely_checked_sweep_passes_the_recheck(panda):
    sem = load_semantics(SWEEP, panda)
    events = []
    res = plan_tamp(
        panda,
        goal="(swept)",
        semantics=sem,
        start=sem.start,
        options=TampOptions(timeout=30, seed=3),
        progress=lambda k, i: events.append(k),
    )
    assert res.ok, res.message
    assert "replan" not in events
    assert res.task_plan == ["SWEEP"]
