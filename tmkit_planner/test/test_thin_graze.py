"""A planned trajectory whose finger clips a block for about 2 ms of a motion.

The plan (``data/thin_graze.*``: geometry, its timing, the start world) came out of
the planner for the third goal of the live loop (seed 5), when motions were still
sampled. Sampled every 0.002 rad the collision window (about 0.001 rad wide) falls
between samples, so an executor at 500 Hz hit it at run time now and then and stopped
mid-plan. The certified check of the streamed interpolation finds it, naming the op
and the pair.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.checker.walk import walk
from tmkit_planner.planfile import MotionPlan, Plan
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldState
from tmkit_planner.trajectory.timeplan import streamed_path_violation

DATA = Path(__file__).resolve().parent / "data"
GRAZED_OP = 13


@pytest.fixture(scope="module")
def case():
    scene = load_scene("panda_blocks")
    geometry = planfile.parse_file(DATA / "thin_graze.tmp")
    timing = np.load(DATA / "thin_graze_timing.npz")
    ops = [
        MotionPlan(op.variables, op.waypoints, timing[f"t{i}"], timing[f"v{i}"], timing[f"a{i}"])
        if f"t{i}" in timing
        else op
        for i, op in enumerate(geometry.ops)
    ]
    world = WorldState.from_dict(json.loads((DATA / "thin_graze_world.json").read_text()))
    q, state = world.check(scene)
    return scene, Plan(ops), q, state


def _colliding_window(scene, plan, q, state):
    checker = Checker(scene)
    step = next(s for s in walk(scene, plan, q, state, checker) if s.index == GRAZED_OP)
    op = step.op
    it = Interpolation(op.times - op.times[0], op.waypoints, op.velocities, op.accelerations)
    ts = np.arange(0.0, float(it.times[-1]), 1e-5)
    qs, _, _ = it.sample(ts)
    full = scene.motion_states(op.variables, qs, step.q_before)
    ok = checker.states_valid(full, state=step.state_before)
    return checker, step, qs[~ok], full[~ok]


@pytest.mark.slow
def test_the_graze_is_real_and_thinner_than_the_sampling(case):
    scene, plan, q, state = case
    checker, step, bad_q, bad_full = _colliding_window(scene, plan, q, state)
    assert len(bad_q) > 0
    assert ("panda_rightfinger", "block_b") in checker.collisions(bad_full[0], state=step.state_before)
    extent = float(np.max(bad_q.max(axis=0) - bad_q.min(axis=0)))
    assert extent < 0.002  # the window fits between two samples 0.002 rad apart


def test_the_streamed_path_recheck_finds_it(case):
    scene, plan, q, state = case
    why = streamed_path_violation(scene, plan, start_q=q, start_state=state)
    assert why is not None
    assert why.startswith(f"op {GRAZED_OP}:") and "panda_rightfinger <-> block_b" in why
