"""plan_tamp returns only certified trajectories, whatever the sampled resolution.

The sweep semantics (data/semantics/sweep.py) moves the low hand across the table.
Planned with a sampled resolution so coarse that only a motion's ends would be
checked, the straight sweep used to pass the planner's own checks and was caught
only by a re-check of the streamed interpolation, which planned again with the next
seed.  Every motion is now certified between its samples by the motion layer itself
(the OMPL validator, the path re-check and the timing), so the resolution does not
matter, nothing is re-planned for a graze, and what comes back passes the plan check.
"""

from pathlib import Path

import pytest

from tmkit_planner.checker import check_plan
from tmkit_planner.scene import load_scene
from tmkit_planner.semantics.loader import load_semantics
from tmkit_planner.tamp import TampOptions, plan_tamp
from tmkit_planner.trajectory.timeplan import streamed_path_violation

SWEEP = str(Path(__file__).parent / "data" / "semantics" / "sweep.py")


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


@pytest.mark.parametrize("resolution", [10.0, 0.01])
def test_the_sweep_is_certified_whatever_the_resolution(panda, resolution):
    sem = load_semantics(SWEEP, panda)
    events = []
    opts = TampOptions(resolution=resolution, max_step=None, timeout=30, seed=3, deterministic=True)
    res = plan_tamp(
        panda, goal="(swept)", semantics=sem, start=sem.start, options=opts, progress=lambda k, i: events.append(k)
    )
    assert res.ok, res.message
    assert "replan" not in events
    assert res.task_plan == ["SWEEP"]
    assert streamed_path_violation(panda, res.plan, start_q=res.start_q) is None
    rep = check_plan(panda, res.plan, start=res.start_q)
    assert rep.ok and rep.certified
    # the hand passes the table with a proven clearance
    assert rep.min_distance is not None and rep.min_distance > 0
