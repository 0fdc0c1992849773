"""Scene files and the immutable scene model (ROS-free).

A scene is a robot (URDF, optional SRDF) plus a tree of environment frames
(table, blocks, ...) described by a YAML file; see ``tmkit_planner/docs/scenes.md``
for the format.  This package parses and validates scene files
(:func:`parse_scene_file`), finds bundled scenes by name (:func:`resolve_scene`)
and builds a :class:`SceneModel`: the Pinocchio kinematic model, the coal
collision model of robot links and environment objects, joint limits, named
configurations and the initial :class:`SceneState`.

Modules, one concern each:

* :mod:`.spec` -- the parsed form (:class:`SceneSpec` and its parts), frame constants, poses;
* :mod:`.errors` -- :class:`SceneError`, :class:`ConfigurationError`, :class:`ReparentError`;
* :mod:`.paths` -- bundled scenes, example-robot-data, ``package://`` lookup;
* :mod:`.yamlio` -- safe YAML reading and the checking helpers;
* :mod:`.parse` -- validation of a scene file into a :class:`SceneSpec`;
* :mod:`.state` -- :class:`SceneState`, the scene-graph state;
* :mod:`.model` -- :class:`SceneModel`, built once from a spec;
* :mod:`.urdf` -- a bare URDF as the robot, amino's names;
* :mod:`.args` -- several scene arguments merged (YAML, URDF, ``.robray``), :func:`load_scene`;
* :mod:`.goal` -- goal scenes over a start scene.

The split follows Pinocchio's ``Model``/``Data``: a :class:`SceneModel` is built
once and never changes; every query needs per-caller scratch data, a
:class:`tmkit_planner.checker.Checker`.  The scene graph state (which frame has
which parent, and the relative transforms) is a separate small, immutable and
hashable value, :class:`SceneState`, so that a planner can branch it freely.

Every problem in a scene file raises :class:`SceneError` naming the file and
the offending key, e.g.
``scenes/x.yaml: frames[2].geometry.size: box size needs 3 positive numbers``.
"""

from .args import is_robray, load_scene, load_scene_args, parse_scene_args, split_scene_arg
from .errors import REFUSED_MESSAGE, ConfigurationError, FileRefused, ReparentError, SceneError
from .goal import load_goal_scene
from .model import GroupJoints, SceneModel
from .parse import parse_scene_dict, parse_scene_file, parse_scene_text
from .paths import (
    EXAMPLE_ROBOT_DATA_ROBOTS,
    bundled_scenes,
    example_robot_data_share,
    package_dirs,
    resolve_scene,
    resolve_urdf,
    resolve_uri,
)
from .spec import (
    DEFAULT_CONTACT_TOLERANCE,
    FRAME_TYPES,
    WORLD,
    FrameSpec,
    GeometrySpec,
    RobotSpec,
    SceneSpec,
    pose_to_xyzquat,
    xyzquat_to_pose,
)
from .state import SceneState
from .urdf import is_urdf, map_amino_name, robot_from_urdf
from .yamlio import MAX_MESH_BYTES, MAX_SCENE_BYTES, MAX_URDF_BYTES, MAX_YAML_DEPTH, load_yaml

__all__ = [
    "DEFAULT_CONTACT_TOLERANCE",
    "EXAMPLE_ROBOT_DATA_ROBOTS",
    "FRAME_TYPES",
    "MAX_MESH_BYTES",
    "MAX_SCENE_BYTES",
    "MAX_URDF_BYTES",
    "MAX_YAML_DEPTH",
    "REFUSED_MESSAGE",
    "WORLD",
    "ConfigurationError",
    "FileRefused",
    "FrameSpec",
    "GeometrySpec",
    "GroupJoints",
    "ReparentError",
    "RobotSpec",
    "SceneError",
    "SceneModel",
    "SceneSpec",
    "SceneState",
    "bundled_scenes",
    "example_robot_data_share",
    "is_robray",
    "is_urdf",
    "load_goal_scene",
    "load_scene",
    "load_scene_args",
    "load_yaml",
    "map_amino_name",
    "package_dirs",
    "parse_scene_args",
    "parse_scene_dict",
    "parse_scene_file",
    "parse_scene_text",
    "pose_to_xyzquat",
    "resolve_scene",
    "resolve_urdf",
    "resolve_uri",
    "robot_from_urdf",
    "split_scene_arg",
    "xyzquat_to_pose",
]
