"""TF for a scene, as robot_state_publisher gives it: the robot's links and the scene's frames.

:class:`SceneTf` turns a configuration and a scene state into ``tf2_msgs/TFMessage``s:

* ``/tf_static`` (:meth:`SceneTf.static_message`, reliable and transient local, sent once):
  every fixed joint of the URDF (parent link -> child link), the robot's root link in the
  scene's root frame when the robot has no moving base, and the scene's ``tool_frames``
  on their links;
* ``/tf`` (:meth:`SceneTf.message`, with every state): every moving joint of the URDF
  (parent link -> child link, from Pinocchio's forward kinematics at the state, mimic and
  continuous joints included) and every environment frame of the scene in its parent in
  the scene state (``world`` is the scene's root frame, ``frame_id``): an object the robot
  holds hangs from the hand's link and moves with it.

Frame names are the URDF's link names, the scene's tool frames and its frames, under
``frame_id`` (robot_state_publisher's convention; RViz's RobotModel display of
``robot_description`` finds its links there).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from tmkit_planner.scene import WORLD, SceneModel, SceneState
from tmkit_planner.scene.spec import xyzquat_to_pose
from tmkit_planner.scene.urdf import urdf_info

from .interfaces import ns_to_stamp

__all__ = ["TF_QOS", "TF_STATIC_QOS", "TF_STATIC_TOPIC", "TF_TOPIC", "SceneTf", "TfPublisher"]

TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"


@dataclass(frozen=True)
class _Edge:
    parent: str
    child: str
    parent_frame: int  # Pinocchio frame ids (BODY frames of the links)
    child_frame: int


def _transform(parent: str, child: str, T: pin.SE3, stamp) -> TransformStamped:
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    x, y, z, qx, qy, qz, qw = (float(v) for v in pin.SE3ToXYZQUAT(T))
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = x, y, z
    t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w = qx, qy, qz, qw
    return t


class SceneTf:
    """The TF tree of ``scene`` under ``frame_id`` (see the module docstring).  Build once,
    then :meth:`message` per state; not thread-safe (one Pinocchio ``Data``)."""

    def __init__(self, scene: SceneModel, frame_id: str = "world"):
        self.scene = scene
        self.frame_id = frame_id
        model = scene.model
        self._data = model.createData()
        info = urdf_info(scene.spec.robot.urdf)
        children = {c for (_, _, c, *_rest) in info.joints.values()}
        self._moving: list[_Edge] = []
        self._fixed: list[_Edge] = []
        for jtype, parent, child, *_ in info.joints.values():
            if not (model.existFrame(parent) and model.existFrame(child)):
                continue  # a link Pinocchio dropped (no such frame): nothing to place
            e = _Edge(parent, child, model.getFrameId(parent), model.getFrameId(child))
            (self._fixed if jtype == "fixed" else self._moving).append(e)
        roots = [ln for ln in info.links if ln not in children and model.existFrame(ln)]
        self._roots = [(ln, model.getFrameId(ln)) for ln in roots]
        self._tools = [(t.parent, t.name, xyzquat_to_pose(t.pose)) for t in scene.spec.robot.tool_frames]

    def _fk(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self.scene.model, self._data, np.asarray(q, dtype=np.float64))

    def _relative(self, e: _Edge) -> pin.SE3:
        o = self._data.oMf
        return o[e.parent_frame].actInv(o[e.child_frame])

    def static_message(self, stamp_ns: int = 0) -> TFMessage:
        """The transforms that never change: fixed joints, the robot's root, tool frames."""
        stamp = ns_to_stamp(stamp_ns)
        self._fk(self.scene.start_q)
        out = [_transform(e.parent, e.child, self._relative(e), stamp) for e in self._fixed]
        out += [_transform(self.frame_id, ln, self._data.oMf[f], stamp) for ln, f in self._roots if ln != self.frame_id]
        out += [_transform(p, n, T, stamp) for p, n, T in self._tools]
        return TFMessage(transforms=out)

    def message(self, q: np.ndarray, state: SceneState | None, stamp_ns: int) -> TFMessage:
        """The transforms at configuration ``q`` (scene order) and scene ``state`` (None: the
        robot's links only), stamped ``stamp_ns``."""
        stamp = ns_to_stamp(stamp_ns)
        self._fk(q)
        out = [_transform(e.parent, e.child, self._relative(e), stamp) for e in self._moving]
        if state is not None:
            for name, parent, pose in zip(state.names, state.parents, state.poses, strict=True):
                out.append(_transform(self.frame_id if parent == WORLD else parent, name, xyzquat_to_pose(pose), stamp))
        return TFMessage(transforms=out)


#: /tf: every state, like robot_state_publisher's (reliable, volatile)
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: /tf_static: sent once, kept for late joiners (tf2's static broadcaster: transient local)
TF_STATIC_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class TfPublisher:
    """A node's ``/tf`` and ``/tf_static`` of a scene: the static transforms at once, then
    :meth:`publish` with the joint states the node publishes, at most ``rate`` Hz of their
    stamps (0: every one) and always at once after a change of the scene state (thread-safe).
    A message costs about 0.4-0.7 ms of Python for the Panda's scene, so a 250 Hz stream
    sends /tf at 50 Hz by default."""

    def __init__(self, node, scene: SceneModel, frame_id: str = "world", rate: float = 50.0):
        self.tree = SceneTf(scene, frame_id)
        self._lock = threading.Lock()
        self._state: SceneState | None = scene.initial_state
        self._period_ns = int(1e9 / rate) if rate > 0 else 0
        self._last_ns: int | None = None
        self._pub = node.create_publisher(TFMessage, TF_TOPIC, TF_QOS)
        self._static = node.create_publisher(TFMessage, TF_STATIC_TOPIC, TF_STATIC_QOS)
        self._static.publish(self.tree.static_message(node.get_clock().now().nanoseconds))

    def set_state(self, state: SceneState) -> None:
        """The scene state (every frame's parent and pose) of the states published from now on."""
        with self._lock:
            if state != self._state:
                self._state = state
                self._last_ns = None  # the next state goes out whatever the rate

    def publish(self, q: np.ndarray, stamp_ns: int) -> None:
        with self._lock:
            last = self._last_ns
            if last is not None and 0 <= stamp_ns - last < self._period_ns:
                return
            self._last_ns = stamp_ns
            msg = self.tree.message(q, self._state, stamp_ns)
        self._pub.publish(msg)
