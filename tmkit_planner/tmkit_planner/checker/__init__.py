"""Validity checking of configurations, motions and whole plans (ROS-free).

A :class:`Checker` is the per-caller scratch data of a
:class:`~tmkit_planner.scene.SceneModel`, like ``pinocchio.Data`` is for a
``pinocchio.Model``: the scene model is shared and never changes, each thread
(or planner branch that runs concurrently) uses its own Checker.  A Checker
holds a Pinocchio ``Data``, its own copy of the (small) ``GeometryModel``
whose environment-object placements follow the current
:class:`~tmkit_planner.scene.SceneState`, and a ``GeometryData``.

Queries:

* :meth:`Checker.is_valid` -- fast boolean: joint limits, then a
  conservative bounding-volume filter (:mod:`tmkit_planner.checker.prefilter`: covering
  spheres, compiled; it never passes a state that can collide), and only for
  the states it cannot pass ``pin.computeCollisions`` on the full meshes with
  stop at the first collision.  The answer is always the full-mesh answer.
* :meth:`Checker.states_valid` / :meth:`Checker.all_valid` -- the same for a
  batch of configurations (one filter call for the batch).
* :meth:`Checker.check` -- every violation of one configuration, named
  (``collision panda_link1 <-> panda_hand``,
  ``panda_joint4 above upper limit -0.0698 (value 0.1)``), optionally clearance.
* :meth:`Checker.clearance` -- minimum distance over the pairs that can change
  with the configuration.
* :class:`MotionCertifier` (:mod:`.certify`) -- the one judge of a motion: proves it
  collision-free *between* its samples (distance lower bounds against bounds on how
  far any point of a body can move), or names the first colliding parameter, pair
  and depth.  :func:`check_plan_with` (:func:`check_plan` with a fresh Checker)
  certifies every motion of a plan.
* :meth:`Checker.check_path` / :meth:`Checker.check_motion` -- the sampled fallback:
  interpolate at a resolution (maximum joint step) and report the first violation.
* :meth:`Checker.frame_pose` -- world pose of any robot or environment frame.
* :meth:`Checker.reparent` -- move a frame under a new parent, keeping its
  world pose at the given configuration.

Allowed contacts (see also ``docs/scenes.md``):

1. SRDF ``disable_collisions`` pairs and the scene's ``allowed_collisions``
   are never checked.
2. An object held by the robot (its frame chain ends at a robot link) is not
   checked against the scene's ``gripper_links`` nor the robot link it hangs
   from: gripping implies contact.
3. Two environment objects may touch -- penetrate by at most the scene's
   ``contact_tolerance`` -- when one is the other's parent (a block on the
   table), when one is held and the other is the frame it was grasped from
   (until it is placed), or when one is held and the other is a ``surface`` or
   ``stackable`` (setting an object down).  Deeper penetration is a collision.
4. Pairs whose relative pose does not depend on the configuration (both on
   the same joint, e.g. two objects on the table, or a block on a block that is
   carried) are checked once per scene state instead of at every
   configuration; their result still makes every configuration invalid.

Modules: :mod:`.results` (result types, defaults), :mod:`.core` (the Checker: scene
state, pair classification, the bounding-volume filter, single states, clearance),
:mod:`.motions` (paths and motions), :mod:`.plan` (whole plans, walked with
:func:`tmkit_planner.checker.walk.walk`, and their :class:`PlanCheckReport`).
"""

from .certify import FLOOR, Certificate, GapCheck, MotionCertifier, UncertifiableError
from .core import HARD_PAIR_RATE, HARD_PAIR_SAMPLES, Checker
from .plan import PlanCheckReport, check_plan, check_plan_with, start_configuration
from .results import CLEARANCE_MODES, DEFAULT_JUMP_TOLERANCE, Clearance, MotionCheck, StateCheck

__all__ = [
    "CLEARANCE_MODES",
    "DEFAULT_JUMP_TOLERANCE",
    "FLOOR",
    "HARD_PAIR_RATE",
    "HARD_PAIR_SAMPLES",
    "Certificate",
    "Checker",
    "Clearance",
    "GapCheck",
    "MotionCertifier",
    "MotionCheck",
    "PlanCheckReport",
    "StateCheck",
    "UncertifiableError",
    "check_plan",
    "check_plan_with",
    "start_configuration",
]
