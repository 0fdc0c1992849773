"""Regenerate the Panda test plans in this directory (run from the repository root).

    PYTHONPATH=tmkit_planner .venv/bin/python tmkit_planner/test/data/make_plans.py

Grasp configurations come from a small damped-least-squares IK on
``panda_hand_tcp`` with the ready pose's orientation (hand pointing down).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent, write_file
from tmkit_planner.scene import load_scene

HERE = Path(__file__).resolve().parent
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))


def ik(scene, target, q_init) -> np.ndarray:
    m = scene.model
    d = m.createData()
    fid = m.getFrameId(scene.end_effector)
    pin.framesForwardKinematics(m, d, scene.start_q)
    goal = pin.SE3(d.oMf[fid].rotation.copy(), np.asarray(target, dtype=float))
    q = np.array(q_init, dtype=float)
    for _ in range(500):
        pin.framesForwardKinematics(m, d, q)
        err = pin.log6(d.oMf[fid].actInv(goal)).vector
        if np.linalg.norm(err) < 1e-12:
            break
        J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL)[:, :7]
        q[:7] += J.T @ np.linalg.solve(J @ J.T + 1e-10 * np.eye(6), err)
        q[:7] = np.clip(q[:7], scene.lower[:7], scene.upper[:7])
    return q


def main() -> None:
    s = load_scene("panda_blocks")
    q0 = s.start_q
    at = {
        "ready": q0,
        "grasp_c": ik(s, [0.5, 0.15, 0.275], q0),  # TCP at block_c's centre
        "lift_c": ik(s, [0.5, 0.15, 0.42], q0),
        "above_table": ik(s, [0.5, 0.0, 0.42], q0),
        "on_table": ik(s, [0.5, 0.0, 0.2252], q0),  # block bottom 0.2 mm above the table
        "into_table": ik(s, [0.5, 0.0, 0.21], q0),  # block 15 mm into the table
    }

    def motion(*names: str) -> MotionPlan:
        return MotionPlan(ARM, np.array([at[n][:7] for n in names]))

    unstack = Plan(
        [
            Action("unstack block_c block_a"),
            motion("ready", "lift_c", "grasp_c"),
            Reparent("block_c", "panda_hand_tcp"),
            motion("grasp_c", "lift_c", "above_table", "on_table"),
            Reparent("block_c", "table"),
            motion("on_table", "above_table"),
        ]
    )
    write_file(
        unstack, HERE / "panda_unstack_c.tmp", header="panda_blocks: move block_c from block_a to the table (valid)"
    )
    into = Plan(
        [
            motion("ready", "lift_c", "grasp_c"),
            Reparent("block_c", "panda_hand_tcp"),
            motion("grasp_c", "lift_c", "above_table", "into_table"),
        ]
    )
    write_file(
        into, HERE / "panda_carry_into_table.tmp", header="panda_blocks: block_c carried into the table (invalid, op 2)"
    )
    q_self = q0.copy()
    q_self[3], q_self[5] = -3.0, 0.925
    selfc = Plan([MotionPlan(("panda_joint4", "panda_joint6"), np.array([[q0[3], q0[5]], [q_self[3], q_self[5]]]))])
    write_file(selfc, HERE / "panda_self_collision.tmp", header="panda_blocks: hand folds into link1 (invalid)")
    limit = Plan([MotionPlan(("panda_joint4",), np.array([[q0[3]], [0.1]]))])
    write_file(
        limit,
        HERE / "panda_joint_limit.tmp",
        header="panda_blocks: panda_joint4 beyond its upper limit -0.0698 (invalid)",
    )
    jump = Plan([motion("ready", "lift_c"), MotionPlan(ARM, np.array([at["above_table"][:7], at["ready"][:7]]))])
    write_file(
        jump,
        HERE / "panda_jump.tmp",
        header="panda_blocks: the second motion does not start where the first ended (invalid, op 1)",
    )
    q_start = q0.copy()
    q_start[0] = 0.3
    write_file(
        Plan([MotionPlan(ARM, q_start[None, :7])]),
        HERE / "panda_q0.tmp",
        header="start configuration: ready with panda_joint1 = 0.3",
    )


if __name__ == "__main__":
    main()
