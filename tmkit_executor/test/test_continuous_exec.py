"""The executor's core on a robot with continuous joints (the Kinova Jaco 2 of
example-robot-data): the JointState it streams has one unbounded angle per joint, moving
the straight way in angle across +-pi and past a whole turn, every state checked.

Real scene, Pinocchio and coal; the output is collected in lists (no DDS)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from simclock import SimClock

from tmkit_executor.execution import ExecutionRequest, ExecutionSettings, Executor
from tmkit_planner import planfile
from tmkit_planner.planfile.start import with_start_header
from tmkit_planner.scene import load_scene

ARM = [f"j2s6s200_joint_{i}" for i in range(1, 7)]


class Collect:
    """An ExecutionOutput that keeps the streamed states and the worlds."""

    def __init__(self) -> None:
        self.clock = 1_000_000_000
        self.states: list[tuple[np.ndarray, np.ndarray]] = []
        self.worlds = []
        self.reports = []
        self.first_state = threading.Event()

    def now_ns(self) -> int:
        self.clock += 1000
        return self.clock

    def joint_state(self, q, qd, stamp_ns):
        self.states.append((np.array(q), np.array(qd)))
        self.first_state.set()

    def reparent(self, ev, stamp_ns):
        pass

    def action(self, ev, stamp_ns, failed=None):
        pass

    def report(self, report):
        self.reports.append(report)

    def world(self, world):
        self.worlds.append(world)

    def log(self, level, text):
        pass


@pytest.fixture(scope="module")
def kinova():
    return load_scene("kinova_blocks")


def test_streamed_angles_cross_pi_and_a_whole_turn_the_straight_way(kinova):
    q0 = kinova.start_q
    a = q0.tolist()
    b = list(a)
    b[0] = a[0] + 2 * math.pi + 0.3  # joint 1 (continuous): more than a whole turn
    b[5] = math.pi + 0.25  # joint 6 (continuous): from 0 across +pi
    plan = with_start_header(planfile.Plan([planfile.MotionPlan(tuple(ARM), [a, b])]), ARM, q0)
    out = Collect()
    settings = ExecutionSettings(rate=50.0)
    clock = SimClock()  # the stream's own time: the turn streams at once, stamped as in real time
    ex = Executor(kinova, out, lambda: settings, clock=clock.now_ns, sleep=clock.sleep)
    # the plan file's text, as a client sends it
    job = ex.start_job(ExecutionRequest(text=planfile.dumps(plan), source="test"))
    res = job.wait(300.0)
    assert res is not None, "the job did not end"
    assert (res.success, res.status) == (True, "succeeded"), res.message
    assert res.report.ok and res.report.states_checked == len(out.states) > 10
    Q = np.array([q for q, _ in out.states])
    V = np.array([v for _, v in out.states])
    assert Q.shape[1] == V.shape[1] == 6  # one position and one velocity per joint
    # the straight way in angle: joint 1 rises through a whole turn, joint 6 through +pi
    assert (np.diff(Q[:, 0]) >= -1e-12).all() and (np.diff(Q[:, 5]) >= -1e-12).all()
    assert Q[-1, 0] == pytest.approx(b[0]) and Q[-1, 5] == pytest.approx(b[5])
    assert float(np.max(np.abs(np.diff(Q, axis=0)))) < 0.5  # no jump of a turn anywhere
    assert (V[:, 0] >= -1e-9).all() and float(np.max(V[:, 0])) <= kinova.model.velocityLimit[0] + 1e-9
    # the executor's world ends at the unbounded angles, not wrapped ones
    q_end, _ = ex.current()
    assert np.allclose(q_end, b)
    assert out.worlds and out.worlds[-1].joint_names == tuple(ARM)
    assert np.allclose(out.worlds[-1].positions, b)
