"""The MuJoCo robot (tmkit_executor.sim): the model from the scene's URDF, the controller's rule,
physics of the objects, kinematic grasps and the fault of a blocked joint.  Real MuJoCo throughout."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tmkit_executor.sim import (
    GRIP_SQUEEZE,
    SimModelError,
    SimOptions,
    SimRobot,
    Trajectory,
    TrajectoryError,
    build_model,
)
from tmkit_planner.checker import Checker
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import load_scene

ARM = tuple(f"panda_joint{i}" for i in range(1, 8))


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def sm(scene):
    return build_model(scene)


def _arm(scene, q):
    return np.asarray(q)[list(scene.group_indices)]


def test_the_model_has_the_urdf_meshes_inertias_and_effort_limits(scene, sm):
    m = sm.model
    assert m.opt.timestep == pytest.approx(0.001)  # 1 kHz physics
    mesh_geoms = [g for g in sm.robot_geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(mesh_geoms) >= 9 and m.nmesh >= 9  # link0..7 and the hand as collision meshes
    link1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "panda_link1")
    assert m.body_mass[link1] == pytest.approx(4.970684, rel=1e-6)  # the URDF's <inertial>
    assert sm.effort[sm.actuated[scene.joint_names.index("panda_joint1")]] == pytest.approx(87.0)
    assert sm.effort[sm.actuated[scene.joint_names.index("panda_joint7")]] == pytest.approx(12.0)
    # the mimic finger has no servo of its own (an equality follows the master)
    assert sm.actuated[scene.joint_names.index("panda_finger_joint2")] == -1
    assert set(sm.objects) == {"block_a", "block_b", "block_c"}  # moveable frames are free bodies
    assert m.nv == 9 + 3 * 6


def test_physics_must_be_at_least_one_kilohertz():
    with pytest.raises(SimModelError, match="1 kHz"):
        SimOptions(timestep=0.002)


def test_the_robot_holds_its_start_and_the_blocks_rest_where_the_scene_puts_them(scene, sm):
    r = SimRobot(sm)
    start = {o: np.array(r.object_pose(o)) for o in sm.objects}
    r.step(1000)
    assert np.abs(r.positions() - scene.start_q).max() < 1e-4
    for o in sm.objects:
        p = np.array(r.object_pose(o))
        assert np.linalg.norm(p[:3] - start[o][:3]) < 1e-3, o  # settled, not fallen
        assert abs(p[6]) > np.cos(np.radians(1) / 2), o  # no tilt beyond 1 degree


def test_a_trajectory_is_followed_by_ros2_controls_rule(scene, sm):
    r = SimRobot(sm)
    q0 = _arm(scene, r.positions())
    times = np.array([0.0, 0.8, 1.6])
    pos = np.vstack([q0, q0 + 0.15, q0 + 0.3])
    vel = np.vstack([np.zeros(7), np.full(7, 0.2), np.zeros(7)])
    r.command(Trajectory(ARM, times, pos, vel, start_time=r.time))  # cubic: positions and velocities
    t0 = r.time
    ref = Interpolation(times, pos, vel)
    worst = 0.0
    for _ in range(1700):
        r.step(1)
        qd, _ = r.desired()
        assert np.allclose(_arm(scene, qd), ref.sample(r.time - t0)[0], atol=1e-9)
        worst = max(worst, float(np.abs(_arm(scene, r.positions()) - _arm(scene, qd)).max()))
    assert worst < 0.01  # rad: the servo tracks the interpolation
    r.step(300)
    assert np.abs(_arm(scene, r.positions()) - pos[-1]).max() < 1e-3


def test_a_first_point_in_the_future_starts_from_the_state_at_arrival_and_an_empty_one_stops(scene, sm):
    r = SimRobot(sm)
    q0 = _arm(scene, r.positions())
    r.command(Trajectory(ARM, np.array([1.0]), (q0 + 0.2)[None, :]))
    qd, _ = r.desired(r.time + 0.5)
    assert np.allclose(_arm(scene, qd), q0 + 0.1)  # halfway along the line from the arrival state
    r.step(500)
    moving = _arm(scene, r.positions())
    r.command(Trajectory(ARM, np.zeros(0), np.zeros((0, 7))))
    r.step(500)
    assert np.abs(_arm(scene, r.positions()) - moving).max() < 5e-3  # held near where it was


def test_bad_trajectories_are_refused_with_the_reason(scene, sm):
    r = SimRobot(sm)
    q0 = _arm(scene, r.positions())
    with pytest.raises(TrajectoryError, match="unknown joints nope"):
        r.command(Trajectory(("nope",), np.array([1.0]), np.zeros((1, 1))))
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        r.command(Trajectory(ARM, np.array([1.0, 1.0]), np.vstack([q0, q0])))
    with pytest.raises(TrajectoryError, match="joint limits of panda_joint4"):
        bad = q0.copy()
        bad[3] = 0.5
        r.command(Trajectory(ARM, np.array([1.0]), bad[None, :]))


def test_a_welded_object_moves_with_the_gripper_and_settles_when_released(scene, sm):
    r = SimRobot(sm)
    checker = Checker(scene)
    # weld block_c to the hand where both are now, then lift the arm
    r.attach("block_c", "panda_hand_tcp")
    assert r.held == {"block_c": "panda_hand_tcp"}
    before_hand = checker.frame_pose("panda_hand_tcp", r.positions())
    before_obj = np.array(r.object_pose("block_c"))
    q0 = _arm(scene, r.positions())
    target = q0.copy()
    target[1] -= 0.2  # shoulder up: the hand rises and moves back
    r.command(Trajectory(ARM, np.array([0.0, 1.0]), np.vstack([q0, target]), np.zeros((2, 7)), np.zeros((2, 7))))
    r.step(1500)
    after_hand = checker.frame_pose("panda_hand_tcp", r.positions())
    after_obj = np.array(r.object_pose("block_c"))
    assert np.linalg.norm(after_hand.translation - before_hand.translation) > 0.05
    # it went along rigidly: its pose in the hand frame is what it was at the grasp
    in_hand = before_hand.inverse().act(before_obj[:3])
    assert np.allclose(after_obj[:3], after_hand.act(in_hand), atol=2e-3)
    r.release("block_c")
    assert r.held == {}
    r.step(1500)
    z = r.object_pose("block_c")[2]
    assert z < after_obj[2] - 0.05  # it fell under gravity and came to rest lower


def test_a_reparent_to_the_robot_attaches_and_to_a_surface_releases(sm):
    r = SimRobot(sm)
    assert r.reparent("block_c", "panda_hand_tcp") == "attached"
    assert r.reparent("block_c", "table") == "released"
    assert r.reparent("table", "floor") == "ignored"  # static geometry is no free body


def test_a_locked_joint_does_not_follow_its_command(scene, sm):
    r = SimRobot(sm)
    q0 = _arm(scene, r.positions())
    r.lock("panda_joint1")
    assert r.locked == ["panda_joint1"]
    target = q0 + np.array([0.2, -0.2, 0.0, 0.0, 0.0, 0.0, 0.2])  # away from the table
    r.command(Trajectory(ARM, np.array([0.0, 0.5]), np.vstack([q0, target])))
    r.step(1000)
    q = _arm(scene, r.positions())
    assert q[0] == pytest.approx(q0[0], abs=2e-3)  # commanded 0.2 rad, held within 2 mrad
    assert np.abs(q[1:] - target[1:]).max() < 5e-3
    r.unlock()
    r.step(1000)
    assert _arm(scene, r.positions())[0] == pytest.approx(target[0], abs=5e-3)


def test_object_errors_measure_position_and_tilt_against_the_plans_world(scene, sm):
    from tmkit_executor.sim.compare import object_errors
    from tmkit_planner.scene.world import WorldState

    r = SimRobot(sm)
    r.step(500)
    planned = WorldState.of(scene, scene.start_q, scene.initial_state)

    def simulated(poses):
        names = tuple(sm.objects)
        return WorldState(1, scene.name, (), (), names, ("world",) * len(names), tuple(poses[n] for n in names))

    poses = {n: r.object_pose(n) for n in sm.objects}
    errs = {e.name: e for e in object_errors(scene, planned, simulated(poses))}
    assert set(errs) == {"block_a", "block_b", "block_c"}
    assert all(e.ok and e.position_m < 1e-3 for e in errs.values())
    x, y, z = poses["block_b"][:3]
    s = np.sqrt(0.5)
    poses["block_b"] = (x + 0.01, y, z, s, 0.0, 0.0, s)  # 1 cm off and on its side
    e = {e.name: e for e in object_errors(scene, planned, simulated(poses))}["block_b"]
    assert e.position_m == pytest.approx(0.01, abs=1e-3)
    assert e.tilt_deg == pytest.approx(90.0, abs=0.5)
    assert e.fell and not e.ok


def test_friction_grasps_press_the_fingers_past_a_closing_command_and_weld_nothing(scene, sm):
    """grasp="friction": a finger commanded anywhere but open aims GRIP_SQUEEZE further
    closed (with nothing between them the fingers end that far past the command: what a
    tracking goal tolerance sees as a grasp of nothing); open is open; a reparent to the
    hand welds nothing.  grasp="kinematic" follows the command as it is."""
    fingers = ("panda_finger_joint1",)
    for grasp, past in (("friction", GRIP_SQUEEZE), ("kinematic", 0.0)):
        r = SimRobot(sm, grasp=grasp)
        r.command(Trajectory(fingers, np.array([0.3]), np.array([[0.03]])))
        r.step(800)
        assert r.positions()[7] == pytest.approx(0.03 - past, abs=2e-4), grasp
        assert r.positions()[8] == pytest.approx(r.positions()[7], abs=1e-5)  # the mimic finger follows
        r.command(Trajectory(fingers, np.array([0.3]), np.array([[0.04]])))
        r.step(800)
        assert r.positions()[7] == pytest.approx(0.04, abs=2e-4), grasp
    r = SimRobot(sm, grasp="friction")
    assert r.reparent("block_c", "panda_hand_tcp") == "attached"
    assert r.held == {"block_c": "panda_hand_tcp"} and not r._grip  # bookkeeping only: nothing welded
    assert r.reparent("block_c", "table") == "released" and r.held == {}
    with pytest.raises(ValueError, match="grasp 'glue' is not one of kinematic, friction"):
        SimRobot(sm, grasp="glue")
