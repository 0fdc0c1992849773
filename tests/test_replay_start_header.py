"""System test: ``tmkit replay`` starts from the plan's start header (TMKit's reading of a
leading one-waypoint motion) when no --start is given."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tmkit_planner import planfile
from tmkit_planner.planfile import MotionPlan, Plan
from tmkit_planner.planfile.start import with_start_header
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]
Q0 = ROOT / "tmkit_planner" / "test" / "data" / "panda_q0.tmp"  # ready with panda_joint1 = 0.3


def _headed_plan(tmp_path: Path) -> Path:
    """A header at q0, then a motion from q0 back to the scene's ready configuration."""
    scene = load_scene("panda_blocks")
    mp = planfile.parse_file(Q0)[0]
    ready = scene.q_from_dict({})[scene.variable_indices(mp.variables)]
    body = Plan([MotionPlan(mp.variables, np.vstack([mp.waypoints[0], ready]))])
    path = tmp_path / "headed.tmp"
    planfile.write_file(with_start_header(body, mp.variables, mp.waypoints[0]), path)
    return path


def test_replay_starts_from_the_header(tmp_path, spawn):
    plan = _headed_plan(tmp_path)
    rep = spawn("exec_replay", plan, "--scene", "panda_blocks", "--rate", "500")
    out, err = rep.communicate(timeout=60)
    assert rep.returncode == 0, err
    assert "no violation" in out


def test_an_explicit_start_wins_over_the_header(tmp_path, spawn):
    plan = _headed_plan(tmp_path)
    ready = tmp_path / "ready.tmp"
    scene = load_scene("panda_blocks")
    planfile.write_file(Plan([MotionPlan(scene.group, scene.start_q[scene.group_indices][None, :])]), ready)
    rep = spawn("exec_replay", plan, "--scene", "panda_blocks", "--rate", "500", "--start", ready)
    out, err = rep.communicate(timeout=60)
    assert rep.returncode == 1
    assert "jump" in (out + err)
