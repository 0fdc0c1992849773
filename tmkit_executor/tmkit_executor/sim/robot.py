"""The simulated robot: a joint trajectory controller on MuJoCo physics (ROS-free).

:class:`SimRobot` holds the ``MjData`` of a :class:`~.model.SimModel` and does what a
ros2_control ``joint_trajectory_controller`` does on a position-servoed arm:

* :meth:`SimRobot.command` takes a :class:`Trajectory` (joint names, points with
  ``time_from_start``, optional velocities and accelerations, a start time).  It
  replaces the running one, as the controller's topic interface does.  Between points
  the desired state follows ros2_control's rule (:class:`tmkit_planner.planfile.interp.Interpolation`:
  quintic, cubic or linear by what the points carry); when the first point lies after
  the moment the trajectory arrives, the motion starts from the desired state at that
  moment; before its start the trajectory holds; after its last point the last point
  is held at rest.  Joints a trajectory does not name hold their desired position.
  A trajectory without points stops: the arm holds where it is.
* :meth:`SimRobot.step` advances the physics one step: the servos track the desired
  position with the desired velocity fed forward (see :mod:`.model`).
* :meth:`SimRobot.attach` and :meth:`SimRobot.release` are kinematic grasps, as
  TMKit's are: from the attach on, the object keeps its pose of that moment in the
  robot body of the frame that takes it (its free joint is set from the body after
  every physics step, at rest relative to it) and stops colliding with the robot; on
  release it is a free body again and settles under physics.  Its contacts with the robot come back once every robot
  geometry is :data:`RESTORE_CLEARANCE` away from it (the gripper may still enclose
  it at the release).
* ``grasp="friction"``: no weld.  The plan's finger motions (:mod:`tmkit_planner.semantics.gripper`)
  close the fingers on the object, and the fingers' servo aims :data:`GRIP_SQUEEZE`
  (``squeeze``) beyond the commanded position toward closed whenever the command is not
  the open gripper: the fingers press on the object with the servo's force (within the
  URDF's effort limit), as a force-limited gripper does, and contact and friction hold
  it.  A gripper that closes on nothing closes that much past the plan, which the
  executor's goal tolerance sees.
* Faults for tests: :meth:`SimRobot.lock` blocks a joint where it is (a brake: a joint
  equality constraint holds it whatever its servo does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.semantics.gripper import gripper_of

from ..controller.gripper import own_gripper
from .mjmodel import CONTACT_ENV, CONTACT_HELD, SimModel

__all__ = ["GRASPS", "GRIP_SQUEEZE", "LIMIT_MARGIN", "RESTORE_CLEARANCE", "SimRobot", "Trajectory", "TrajectoryError"]

#: How objects are held: welded from the reparent on (TMKit's kinematic grasps), or by the fingers.
GRASPS = ("kinematic", "friction")
#: Distance (m) the finger servo aims past a closing command (``grasp="friction"``).
GRIP_SQUEEZE = 0.002

#: Servo targets stay this far (rad or m) inside the URDF limits: a servo aiming exactly at a limit
#: would press a hair past MuJoCo's soft joint limit, and the robot would report a position out of limits.
LIMIT_MARGIN = 1e-5

#: Distance (m) from every robot geometry at which a released object collides with the robot again.
RESTORE_CLEARANCE = 0.005


class TrajectoryError(ValueError):
    """A trajectory the controller refuses; the message says why.  ``code`` names the
    FollowJointTrajectory result it is: ``INVALID_JOINTS`` (joint names) or ``INVALID_GOAL``."""

    def __init__(self, message: str, code: str = "INVALID_GOAL"):
        super().__init__(message)
        self.code = code


@dataclass
class Trajectory:
    """A ``trajectory_msgs/JointTrajectory`` in plain arrays.

    ``times``: each point's ``time_from_start`` (s); ``positions`` ``(n, k)`` in the order of
    ``joint_names``; ``velocities``/``accelerations`` the same shape or None;
    ``start_time``: simulated time of the trajectory's start (None: when it arrives).
    """

    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    start_time: float | None = None


class SimRobot:
    """A simulated arm with a trajectory controller (see the module docstring)."""

    def __init__(
        self, sm: SimModel, start_q: np.ndarray | None = None, grasp: str = "kinematic", squeeze: float = GRIP_SQUEEZE
    ):
        if grasp not in GRASPS:
            raise ValueError(f"grasp {grasp!r} is not one of {', '.join(GRASPS)}")
        self.sm = sm
        self.grasp = grasp
        self.scene = sm.scene
        self.m = sm.model
        self.d = mujoco.MjData(self.m)
        q0 = np.array(self.scene.start_q if start_q is None else start_q, dtype=np.float64)
        self.d.qpos[sm.qpos_adr] = q0
        mujoco.mj_forward(self.m, self.d)
        self._act = np.flatnonzero(sm.actuated >= 0)  # scene joint indices with a servo
        self._act_ids = sm.actuated[self._act]
        self._ff = sm.kv[self._act_ids] / sm.kp[self._act_ids]
        self._effort = sm.effort[self._act_ids]
        self._v_prev: np.ndarray | None = None
        lo, hi = self.scene.lower[self._act], self.scene.upper[self._act]
        self._lo = np.where(np.isfinite(lo), lo + LIMIT_MARGIN, -np.inf)
        self._hi = np.where(np.isfinite(hi), hi - LIMIT_MARGIN, np.inf)
        self._hold = q0.copy()  # desired position of joints no trajectory moves
        self._traj: tuple[Interpolation, np.ndarray, float] | None = None
        self._locks: dict[int, float] = {}
        self.held: dict[str, str] = {}  # object -> robot frame (or object) that holds it
        self._grip: dict[str, tuple[int, np.ndarray, np.ndarray]] = {}  # object -> (body, pos, quat in it)
        self._restore: set[str] = set()
        self._step_count = 0
        # friction grasps: the servo offset of each finger joint toward closed (in _act's order)
        self._squeeze = np.zeros(len(self._act))
        self._open = np.full(len(self._act), np.nan)
        g = gripper_of(self.scene) if grasp == "friction" else None
        if g is not None:
            for j, i in enumerate(self._act.tolist()):
                hit = np.flatnonzero(g.indices == i)
                if hit.size:
                    k = int(hit[0])
                    self._squeeze[j] = squeeze * np.sign(g.closed_q[k] - g.open_q[k])
                    self._open[j] = g.open_q[k]
        for obj in sm.held_at_start:
            parent = self.scene.initial_state.parent(obj)
            self.attach(obj, parent)
        # a gripper with a controller of its own (robot.gripper_controller): its joints are not the
        # trajectory controller's; grip() moves them
        self.gripper = own_gripper(self.scene)
        self._grip_traj: tuple[Interpolation, np.ndarray, float] | None = None
        self._grip_actuator = -1
        if self.gripper is not None:
            self._grip_actuator = int(sm.actuated[self.gripper.index])
            self._grip_effort = float(self.m.actuator_forcerange[self._grip_actuator, 1])

    # ------------------------------------------------------------------ state

    @property
    def time(self) -> float:
        """Simulated time (s) since the start."""
        return float(self.d.time)

    def positions(self) -> np.ndarray:
        """Joint positions in the scene's joint order; a mimic joint reads its master's (one motor
        drives both, as the Panda's gripper reports its fingers)."""
        q = self.d.qpos[self.sm.qpos_adr].copy()
        for m in self.scene.mimics:
            q[m.index] = m.multiplier * q[m.master] + m.offset
        return q

    def velocities(self) -> np.ndarray:
        v = self.d.qvel[self.sm.dof_adr].copy()
        for m in self.scene.mimics:
            v[m.index] = m.multiplier * v[m.master]
        return v

    def efforts(self) -> np.ndarray:
        """Each joint's servo force (0 for mimic joints)."""
        out = np.zeros(len(self.scene.joint_names))
        out[self._act] = self.d.actuator_force[self._act_ids]
        return out

    def object_pose(self, name: str) -> tuple[float, ...]:
        """World pose ``(x, y, z, qx, qy, qz, qw)`` of free body ``name``."""
        b = self.sm.objects[name]
        x, y, z = self.d.xpos[b]
        w, qx, qy, qz = self.d.xquat[b]
        return (float(x), float(y), float(z), float(qx), float(qy), float(qz), float(w))

    def desired(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The controller's desired positions and velocities at simulated time ``t`` (default now)."""
        t = self.time if t is None else t
        q = self._hold.copy()
        v = np.zeros_like(q)
        for traj in (self._traj, self._grip_traj):
            if traj is None:
                continue
            it, idx, t0 = traj
            rel = t - t0
            if rel >= it.times[-1]:
                q[idx] = it.positions[-1]
                v[idx] = 0.0
            else:
                qq, vv, _, _ = it.sample_at(rel)
                q[idx] = qq
                v[idx] = vv
        for m in self.scene.mimics:
            q[m.index] = m.multiplier * q[m.master] + m.offset
            v[m.index] = m.multiplier * v[m.master]
        return q, v

    # ------------------------------------------------------------------ commands

    def command(self, traj: Trajectory) -> None:
        """Run ``traj`` from now on (it replaces the running one); raises :class:`TrajectoryError`."""
        now = self.time
        if len(traj.times) == 0:  # stop: hold where the arm is
            q = self.positions()
            self._traj = None
            self._hold = q
            return
        names = list(traj.joint_names)
        if len(set(names)) != len(names):
            raise TrajectoryError("joint_names has duplicates")
        unknown = [n for n in names if n not in self.scene.joint_names]
        if unknown:
            raise TrajectoryError(
                f"unknown joints {', '.join(unknown)}; the robot has {', '.join(self.scene.joint_names)}",
                "INVALID_JOINTS",
            )
        if self.gripper is not None:
            theirs = [n for n in names if self.scene.joint_names.index(n) in self.gripper.indices]
            if theirs:
                raise TrajectoryError(
                    f"{', '.join(theirs)} belong to the gripper's own controller (robot.gripper_controller: "
                    f"{self.gripper.action}), not to this one",
                    "INVALID_JOINTS",
                )
        times = np.asarray(traj.times, dtype=np.float64).reshape(-1)
        pos = np.asarray(traj.positions, dtype=np.float64)
        n, k = len(times), len(names)
        if pos.shape != (n, k):
            raise TrajectoryError(f"every point needs {k} positions")
        vel = None if traj.velocities is None else np.asarray(traj.velocities, dtype=np.float64)
        acc = None if traj.accelerations is None or vel is None else np.asarray(traj.accelerations, dtype=np.float64)
        for what, a in (("velocities", vel), ("accelerations", acc)):
            if a is not None and a.shape != (n, k):
                raise TrajectoryError(f"every point needs {k} {what} (or none)")
        if not (np.isfinite(times).all() and np.isfinite(pos).all()):
            raise TrajectoryError("non-finite time or position")
        if (vel is not None and not np.isfinite(vel).all()) or (acc is not None and not np.isfinite(acc).all()):
            raise TrajectoryError("non-finite velocity or acceleration")
        if (times < 0).any() or (np.diff(times) <= 0).any():
            raise TrajectoryError("time_from_start must be >= 0 and strictly increasing")
        idx = np.array([self.scene.joint_names.index(nm) for nm in names], dtype=np.intp)
        lo, hi = self.scene.lower[idx], self.scene.upper[idx]
        bad = [names[j] for j in range(k) if ((pos[:, j] < lo[j] - 1e-6) | (pos[:, j] > hi[j] + 1e-6)).any()]
        if bad:
            raise TrajectoryError(f"positions outside the joint limits of {', '.join(bad)}")
        t0 = now if traj.start_time is None or not math.isfinite(traj.start_time) else float(traj.start_time)
        # the state when it arrives leads to the first point (ros2_control's rule)
        qd_now, vd_now = self.desired(now)
        t_arrive = now - t0
        if times[0] > t_arrive + 1e-9:
            times = np.concatenate([[t_arrive], times])
            pos = np.vstack([qd_now[idx], pos])
            if vel is not None:
                vel = np.vstack([vd_now[idx], vel])
            if acc is not None:
                acc = np.vstack([np.zeros(k), acc])
        q_keep, _ = self.desired(now)
        self._hold = q_keep
        self._traj = (Interpolation(times, pos, vel, acc), idx, t0)

    def end_time(self) -> float | None:
        """Simulated time at which the running trajectory ends (None: none runs)."""
        if self._traj is None:
            return None
        it, _, t0 = self._traj
        return t0 + float(it.times[-1])

    def hold_here(self, joint_names=None) -> None:
        """Stop the trajectory: ``joint_names`` (default: every joint the trajectory controller
        owns) hold where they are now, at rest."""
        q = self.positions()
        desired, _ = self.desired()
        self._traj = None
        if joint_names is None:
            idx = [i for i in range(len(q)) if self.gripper is None or i not in self.gripper.indices]
        else:
            idx = [self.scene.joint_names.index(n) for n in joint_names]
        self._hold = desired
        self._hold[idx] = q[idx]

    # ------------------------------------------------------------------ gripper (robot.gripper_controller)

    def grip(self, position: float, max_effort: float = 0.0) -> float:
        """Move the gripper's finger joint to ``position`` (clipped to its limits) at half its velocity
        limit, a quintic from rest to rest, pressing with at most ``max_effort`` (0 or less: its URDF
        effort limit).  Returns the time (s) the motion takes.  Raises ValueError without an own gripper."""
        g = self.gripper
        if g is None:
            raise ValueError("the robot's gripper has no controller of its own (robot.gripper_controller)")
        if not math.isfinite(position):
            raise ValueError(f"gripper position {position} is not a finite number")
        target = float(np.clip(position, g.lower + LIMIT_MARGIN, g.upper - LIMIT_MARGIN))
        now = self.time
        q_d, _ = self.desired(now)
        here = float(q_d[g.index])
        # a quintic's peak velocity is 1.875 * distance / duration
        duration = max(1.875 * abs(target - here) / (0.5 * g.max_velocity), 1e-3)
        it = Interpolation(np.array([0.0, duration]), np.array([[here], [target]]), np.zeros((2, 1)), np.zeros((2, 1)))
        self._grip_traj = (it, np.array([g.index], dtype=np.intp), now)
        effort = self._grip_effort if not (max_effort > 0) else min(float(max_effort), self._grip_effort)
        self.m.actuator_forcerange[self._grip_actuator] = (-effort, effort)
        return duration

    def grip_target(self) -> float | None:
        """Where the last grip goes (None: no grip yet)."""
        return None if self._grip_traj is None else float(self._grip_traj[0].positions[-1, 0])

    def grip_moving(self) -> bool:
        """True while the last grip's motion has not reached its end time."""
        if self._grip_traj is None:
            return False
        it, _, t0 = self._grip_traj
        return self.time - t0 < float(it.times[-1])

    def hold_gripper(self) -> None:
        """Stop the gripper where its finger is now."""
        g = self.gripper
        if g is None:
            return
        here = float(self.positions()[g.index])
        it = Interpolation(np.array([0.0]), np.array([[here]]), np.zeros((1, 1)), None)
        self._grip_traj = (it, np.array([g.index], dtype=np.intp), self.time)

    def gripper_state(self) -> tuple[float, float, float]:
        """The finger joint's position, velocity and servo force."""
        g = self.gripper
        if g is None:
            raise ValueError("the robot's gripper has no controller of its own (robot.gripper_controller)")
        return (
            float(self.d.qpos[self.sm.qpos_adr[g.index]]),
            float(self.d.qvel[self.sm.dof_adr[g.index]]),
            float(self.d.actuator_force[self._grip_actuator]),
        )

    def attach(self, obj: str, frame: str) -> None:
        """Hold free body ``obj`` by the robot body of ``frame`` (or by a held object) where it is now."""
        sm = self.sm
        if obj not in sm.objects:
            raise KeyError(f"{obj!r} is not a free body of the simulation")
        if frame in sm.objects:
            body2 = sm.objects[frame]
        elif frame in sm.body_of_frame:
            body2 = sm.body_of_frame[frame]
        else:
            raise KeyError(f"{frame!r} is neither a robot frame nor an object")
        m, d = self.m, self.d
        mujoco.mj_kinematics(m, d)
        b1 = sm.objects[obj]
        # the object's pose in body2's frame, kept while it is held
        q2inv = np.zeros(4)
        mujoco.mju_negQuat(q2inv, d.xquat[body2])
        rel = np.zeros(3)
        mujoco.mju_rotVecQuat(rel, d.xpos[b1] - d.xpos[body2], q2inv)
        relq = np.zeros(4)
        mujoco.mju_mulQuat(relq, q2inv, d.xquat[b1])
        self._grip[obj] = (body2, rel, relq)
        for g in sm.object_geoms[obj]:
            m.geom_contype[g], m.geom_conaffinity[g] = CONTACT_HELD
        self._restore.discard(obj)
        self.held[obj] = frame

    def release(self, obj: str) -> None:
        """Let ``obj`` go (no-op when it is not held); it settles under physics."""
        if obj not in self.held:
            return
        del self.held[obj]
        del self._grip[obj]
        self._restore.add(obj)

    def reparent(self, frame: str, new_parent: str) -> str:
        """A plan's reparent: under a robot frame (or a held object) attaches, anywhere else releases.

        Returns what was done (``attached``, ``released`` or ``ignored`` for frames that are no free body)."""
        if frame not in self.sm.objects:
            return "ignored"
        to_robot = new_parent in self.sm.body_of_frame or new_parent in self.held
        if self.grasp == "friction":  # the fingers hold it or not: bookkeeping only
            if to_robot:
                self.held[frame] = new_parent
                return "attached"
            self.held.pop(frame, None)
            return "released"
        if to_robot:
            self.attach(frame, new_parent)
            return "attached"
        self.release(frame)
        return "released"

    def lock(self, joint: str) -> None:
        """Block ``joint`` where it is now (a fault for tests)."""
        if joint not in self.scene.joint_names:
            raise KeyError(f"unknown joint {joint!r}")
        if joint not in self.sm.brakes:
            raise KeyError(f"joint {joint!r} has no servo to block (a mimic joint)")
        i = self.scene.joint_names.index(joint)
        eq = self.sm.brakes[joint]
        self._locks[i] = float(self.d.qpos[self.sm.qpos_adr[i]])
        self.m.eq_data[eq, :] = 0.0
        self.m.eq_data[eq, 0] = self._locks[i]  # joint = polycoef[0]: held there by a constraint
        self.d.eq_active[eq] = 1

    def unlock(self, joint: str | None = None) -> None:
        """Free ``joint`` (every locked joint when None)."""
        names = list(self.locked) if joint is None else [joint]
        for n in names:
            if n in self.sm.brakes:
                self.d.eq_active[self.sm.brakes[n]] = 0
                self._locks.pop(self.scene.joint_names.index(n), None)

    @property
    def locked(self) -> list[str]:
        return [self.scene.joint_names[i] for i in sorted(self._locks)]

    # ------------------------------------------------------------------ physics

    def step(self, n: int = 1) -> None:
        """Advance the physics ``n`` steps with the controller in the loop.

        Besides the servo, the controller feeds the desired acceleration forward through the
        arm's mass matrix (``M(q) qdd_d``, the inertial part of inverse dynamics; ``qdd_d``
        by differencing the desired velocity over one step), as a torque-feedforward
        position controller does; the total stays within each joint's effort limit."""
        m, d = self.m, self.d
        dt = m.opt.timestep
        acc = np.zeros(m.nv)
        tau = np.zeros(m.nv)
        dofs = self.sm.dof_adr[self._act]
        for _ in range(n):
            q, v = self.desired(d.time)
            target = q[self._act]
            if self.grasp == "friction":  # fingers commanded anywhere but open press on
                target = target + np.where(np.abs(target - self._open) > 1e-9, self._squeeze, 0.0)
            d.ctrl[self._act_ids] = np.clip(target, self._lo, self._hi) + self._ff * v[self._act]
            vd = v[self._act]
            if self._v_prev is not None:
                acc[dofs] = (vd - self._v_prev) / dt
                mujoco.mj_mulM(m, d, tau, acc)
                d.qfrc_applied[dofs] = np.clip(tau[dofs], -self._effort, self._effort)
            self._v_prev = vd
            mujoco.mj_step(m, d)
            if self._grip:
                self._carry()
            self._step_count += 1
        if self._restore and self._step_count % 10 == 0:
            self._restore_contacts()

    def _carry(self) -> None:
        """Put every held object where its holder has it, at rest relative to the world."""
        m, d = self.m, self.d
        mujoco.mj_kinematics(m, d)
        pos = np.zeros(3)
        quat = np.zeros(4)
        for obj, (body, rel, relq) in self._grip.items():
            qa, da = self.sm.free_adr[obj]
            mujoco.mju_rotVecQuat(pos, rel, d.xquat[body])
            mujoco.mju_mulQuat(quat, d.xquat[body], relq)
            d.qpos[qa : qa + 3] = d.xpos[body] + pos
            d.qpos[qa + 3 : qa + 7] = quat
            d.qvel[da : da + 6] = 0.0

    def _restore_contacts(self) -> None:
        m, d = self.m, self.d
        fromto = np.zeros(6)
        for obj in list(self._restore):
            clear = all(
                mujoco.mj_geomDistance(m, d, g, r, RESTORE_CLEARANCE, fromto) >= RESTORE_CLEARANCE
                for g in self.sm.object_geoms[obj]
                for r in self.sm.robot_geoms
            )
            if clear:
                for g in self.sm.object_geoms[obj]:
                    m.geom_contype[g], m.geom_conaffinity[g] = CONTACT_ENV
                self._restore.discard(obj)
