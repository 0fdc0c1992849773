"""The MuJoCo model of a scene: the robot from its URDF, the scene's frames as bodies (ROS-free).

:func:`build_model` turns a :class:`~tmkit_planner.scene.SceneModel` into a compiled
``mujoco.MjModel``:

* **Robot.** The scene's URDF, read by MuJoCo's own URDF importer: collision
  geometry only (visual elements are dropped), meshes resolved like the scene does
  (``package://`` URIs and relative paths, :func:`tmkit_planner.scene.resolve_uri`),
  masses and inertias from the URDF's ``<inertial>`` elements, ``<mimic>`` joints
  as MuJoCo joint equalities.  The robot is fixed to the world where the scene's
  root is.  Every robot body is gravity-compensated (``gravcomp``: the robot's own
  controller cancels its weight, as an arm like the Panda does; a payload is not
  compensated) and every joint has a rotor inertia (``armature``).
* **Actuators.** One position servo per joint that is not a mimic joint:
  ``force = kp (ctrl - q) - kv qdot``, clipped to the URDF's ``effort`` limit.
  :class:`Gains` documents the defaults.  The controller
  (:class:`tmkit_executor.sim.robot.SimRobot`) feeds the desired velocity forward
  (``ctrl = q_d + kv / kp * qdot_d``), so the servo tracks
  ``kp (q_d - q) + kv (qdot_d - qdot)``.
* **Environment.** Every scene frame with geometry: ``moveable`` frames become free
  bodies (gravity, friction, contacts) at their start pose; the others are static
  geometry.  Boxes, cylinders, spheres and meshes keep their sizes.
* **Contacts.** Robot geometries do not collide with each other (the plan was
  checked for self-collision; MuJoCo need not re-judge it) but collide with the
  environment; environment bodies collide with each other.  A held object stops
  colliding with the robot (see :meth:`SimRobot.attach`).
* **Kinematic grasps** are done by :class:`~tmkit_executor.sim.robot.SimRobot`: a held
  body's free joint follows the gripper exactly.

Physics runs with a fixed step (:attr:`SimOptions.timestep`, 1 ms = 1 kHz by default)
and the ``implicitfast`` integrator (stable servo damping).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from tmkit_planner.checker import Checker
from tmkit_planner.files import FileRefused, read_urdf
from tmkit_planner.scene import SceneError, SceneModel, resolve_uri
from tmkit_planner.scene.spec import pose_to_xyzquat

__all__ = [
    "CONTACT_ENV",
    "CONTACT_HELD",
    "CONTACT_ROBOT",
    "Gains",
    "SimModel",
    "SimModelError",
    "SimOptions",
    "build_model",
]

#: (contype, conaffinity) of robot geometries: they touch the environment, not each other.
CONTACT_ROBOT = (1, 0)
#: (contype, conaffinity) of environment geometries: they touch the robot and each other.
CONTACT_ENV = (2, 3)
#: (contype, conaffinity) of a held object: it touches the environment, not the robot.
CONTACT_HELD = (2, 2)


class SimModelError(ValueError):
    """The scene cannot be simulated; the message names the part."""


@dataclass(frozen=True)
class Gains:
    """Joint servo gains.

    ``kp = stiffness_per_effort * effort`` (N m/rad, or N/m for prismatic joints) with
    ``effort`` the URDF's limit, so every joint saturates at the same error
    (``1 / stiffness_per_effort`` rad: 0.02 rad by default); ``kv`` is chosen by
    MuJoCo for the damping ratio ``damping_ratio`` of each joint's reflected inertia
    at the start configuration (1: critically damped).  Joints without an effort limit
    use ``default_effort``.
    """

    stiffness_per_effort: float = 50.0
    damping_ratio: float = 1.0
    default_effort: float = 100.0


@dataclass(frozen=True)
class SimOptions:
    """Physics options (see the module docstring)."""

    timestep: float = 0.001
    gains: Gains = field(default_factory=Gains)
    armature: float = 0.1  # kg m^2 (or kg) on every robot joint
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)  # sliding, torsional, rolling
    object_density: float = 500.0  # kg/m^3 of free bodies (a 5 cm cube: 62.5 g)
    gravity_compensation: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timestep) and 0 < self.timestep <= 0.001):
            raise SimModelError(f"timestep must be in (0, 0.001] s (physics at >= 1 kHz), got {self.timestep}")
        if not (self.gains.stiffness_per_effort > 0 and self.gains.damping_ratio >= 0):
            raise SimModelError("gains: stiffness_per_effort must be > 0 and damping_ratio >= 0")
        if not self.object_density > 0:
            raise SimModelError(f"object_density must be > 0, got {self.object_density}")


@dataclass
class SimModel:
    """A compiled MuJoCo model and the maps between it and the scene.

    ``qpos_adr[i]``/``dof_adr[i]``: the MuJoCo addresses of scene joint ``i``
    (``scene.joint_names`` order); ``actuated[i]``: the actuator of joint ``i``
    (-1 for mimic joints, which follow their master through an equality);
    ``kp``/``kv``/``effort``: per actuator; ``objects``: free body name -> body id;
    ``free_adr``: free body name -> the qpos and dof addresses of its free joint; ``robot_geoms``: geom ids of
    the robot; ``body_of_frame``: robot frame name -> the MuJoCo body it is on; ``brakes``: joint name ->
    its (inactive) joint equality that blocks it.
    """

    scene: SceneModel
    options: SimOptions
    model: mujoco.MjModel
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuated: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    effort: np.ndarray
    objects: dict[str, int]
    object_geoms: dict[str, list[int]]
    free_adr: dict[str, tuple[int, int]]
    robot_geoms: list[int]
    body_of_frame: dict[str, int]
    start_poses: dict[str, tuple[float, ...]]
    brakes: dict[str, int]
    held_at_start: list[str] = field(default_factory=list)


def _robot_xml(scene: SceneModel) -> tuple[str, dict[str, float]]:
    """The URDF as MuJoCo reads it (collision only, absolute mesh paths) and each joint's effort limit."""
    urdf = Path(scene.spec.robot.urdf)
    try:
        _, root = read_urdf(urdf)
    except FileRefused as e:
        raise SimModelError(f"cannot read the URDF: {e}") from None
    efforts: dict[str, float] = {}
    for j in root.findall("joint"):
        lim = j.find("limit")
        if lim is not None and lim.get("effort") is not None:
            efforts[j.get("name", "")] = float(lim.get("effort"))
    for link in root.findall("link"):
        for v in link.findall("visual"):
            link.remove(v)
    for m in root.iter("mesh"):
        fn = m.get("filename", "")
        found = resolve_uri(fn, urdf.parent)
        if found is None:
            raise SimModelError(f"{urdf}: collision mesh {fn!r} not found")
        m.set("filename", str(found))
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        {"strippath": "false", "discardvisual": "true", "fusestatic": "false", "balanceinertia": "true"},
    )
    return ET.tostring(root, encoding="unicode"), efforts


def _add_geom(body, frame, geometry, pos, quat_wxyz, contact: tuple[int, int], friction, density, spec) -> None:
    g = body.add_geom()
    g.name = f"env/{frame}"
    g.pos = pos
    g.quat = quat_wxyz
    g.contype, g.conaffinity = contact
    g.friction = friction
    g.density = density
    g.rgba = geometry.color
    if geometry.kind == "box":
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [s / 2 for s in geometry.size]
    elif geometry.kind == "cylinder":
        g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = [geometry.radius, geometry.length / 2, 0.0]
    elif geometry.kind == "sphere":
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [geometry.radius, 0.0, 0.0]
    elif geometry.kind == "mesh":
        mesh = spec.add_mesh()
        mesh.name = f"env/{frame}"
        mesh.file = str(geometry.mesh)
        mesh.scale = geometry.scale
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = mesh.name
    else:  # pragma: no cover - the scene parser allows only the kinds above
        raise SimModelError(f"frame {frame}: geometry kind {geometry.kind!r} cannot be simulated")


def build_model(scene: SceneModel, options: SimOptions | None = None) -> SimModel:
    """The MuJoCo model of ``scene`` at its start configuration (see the module docstring)."""
    opt = options or SimOptions()
    xml, efforts = _robot_xml(scene)
    try:
        spec = mujoco.MjSpec.from_string(xml)
    except Exception as e:  # mujoco raises ValueError with the parser's message
        raise SimModelError(f"{scene.spec.robot.urdf}: MuJoCo cannot load the URDF: {e}") from None
    spec.option.timestep = opt.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.modelname = scene.name
    mimic_names = {scene.joint_names[m.index] for m in scene.mimics}
    sj = {j.name: j for j in spec.joints}
    missing = [n for n in scene.joint_names if n not in sj]
    if missing:
        raise SimModelError(f"{scene.spec.robot.urdf}: joints {', '.join(missing)} not in MuJoCo's model")
    for j in spec.joints:
        j.armature = opt.armature
    robot_body_names = [b.name for b in spec.bodies if b.name != "world"]
    for b in spec.bodies:
        if b.name != "world" and opt.gravity_compensation:
            b.gravcomp = 1.0
    for g in spec.geoms:
        g.contype, g.conaffinity = CONTACT_ROBOT
    actuator_of: dict[str, int] = {}
    for name in scene.joint_names:
        if name in mimic_names:
            continue
        effort = efforts.get(name, opt.gains.default_effort)
        if not effort > 0:
            effort = opt.gains.default_effort
        a = spec.add_actuator()
        a.name = f"servo/{name}"
        a.target = name
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        kp = opt.gains.stiffness_per_effort * effort
        a.set_to_position(kp=kp, dampratio=opt.gains.damping_ratio)
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-effort, effort]
        actuator_of[name] = len(actuator_of)

    # the environment at the start: world poses from the scene's kinematics
    checker = Checker(scene)
    q0, st0 = scene.start_q, scene.initial_state
    world = spec.worldbody
    objects: list[str] = []
    start_poses: dict[str, tuple[float, ...]] = {}
    held_at_start: list[str] = []
    for name, f in scene.frames.items():
        if f.geometry is None:
            continue
        x, y, z, qx, qy, qz, qw = pose_to_xyzquat(checker.frame_pose(name, q0, st0))
        start_poses[name] = (x, y, z, qx, qy, qz, qw)
        if "moveable" in f.types:
            body = world.add_body()
            body.name = f"obj/{name}"
            body.pos = [x, y, z]
            body.quat = [qw, qx, qy, qz]
            body.add_freejoint().name = f"obj/{name}"
            _add_geom(
                body, name, f.geometry, [0, 0, 0], [1, 0, 0, 0], CONTACT_ENV, opt.friction, opt.object_density, spec
            )
            objects.append(name)
            if scene.is_robot_frame(st0.parent(name)) or st0.parent(name) in held_at_start:
                held_at_start.append(name)
        else:
            _add_geom(world, name, f.geometry, [x, y, z], [qw, qx, qy, qz], CONTACT_ENV, opt.friction, 1000.0, spec)
    # one inactive brake per servoed joint (a fault for tests: SimRobot.lock)
    for name in actuator_of:
        e = spec.add_equality()
        e.name = f"brake/{name}"
        e.type = mujoco.mjtEq.mjEQ_JOINT
        e.objtype = mujoco.mjtObj.mjOBJ_JOINT
        e.name1 = name
        e.active = False
        e.solref = [2 * opt.timestep, 1.0]  # as stiff as the step allows
        e.solimp = [0.99, 0.999, 0.001, 0.5, 2.0]
    try:
        m = spec.compile()
    except Exception as e:
        raise SimModelError(f"scene {scene.name}: MuJoCo cannot compile the model: {e}") from None

    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in scene.joint_names]
    qpos_adr = np.array([m.jnt_qposadr[j] for j in jid], dtype=np.intp)
    dof_adr = np.array([m.jnt_dofadr[j] for j in jid], dtype=np.intp)
    actuated = np.array([actuator_of.get(n, -1) for n in scene.joint_names], dtype=np.intp)
    kp = np.array(m.actuator_gainprm[:, 0], dtype=np.float64)
    kv = np.array(-m.actuator_biasprm[:, 2], dtype=np.float64)
    effort = np.array(m.actuator_forcerange[:, 1], dtype=np.float64)
    obj_ids = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"obj/{n}") for n in objects}
    obj_geoms = {n: [g for g in range(m.ngeom) if m.geom_bodyid[g] == b] for n, b in obj_ids.items()}
    free_adr = {
        n: (int(m.jnt_qposadr[m.body_jntadr[b]]), int(m.jnt_dofadr[m.body_jntadr[b]])) for n, b in obj_ids.items()
    }
    robot_bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in robot_body_names}
    robot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in robot_bodies]
    brakes = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"brake/{n}") for n in actuator_of}
    body_of_frame = {}
    for fr in scene.model.frames:
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, fr.name)
        if b < 0:  # a frame that is no link: the body of its parent link
            parent = scene.model.frames[fr.parentFrame].name if fr.parentFrame < len(scene.model.frames) else ""
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, parent)
        if b >= 0:
            body_of_frame[fr.name] = b
    sm = SimModel(
        scene,
        opt,
        m,
        qpos_adr,
        dof_adr,
        actuated,
        kp,
        kv,
        effort,
        obj_ids,
        obj_geoms,
        free_adr,
        robot_geoms,
        body_of_frame,
        start_poses,
        brakes,
        held_at_start,
    )
    return sm


def scene_error_message(e: Exception) -> str:
    """A one-line message for a model that cannot be built."""
    if isinstance(e, SceneError | SimModelError):
        return str(e)
    return f"{type(e).__name__}: {e}"
