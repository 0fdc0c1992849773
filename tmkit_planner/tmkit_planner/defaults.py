"""Planning defaults: the one home of the numbers a planning call uses when its caller gives none.

The ROS-free core (``tamp``, ``service``, ``timeplan``, ``timing``, ``guard``, the task
planners) takes its defaults from here; the nodes and the command line should too, so
that a default changes in one place.
"""

from __future__ import annotations

__all__ = [
    "CHECK_RESOLUTION",
    "GRASP_STANDOFF",
    "MAX_HORIZON",
    "MAX_PLAN_CHARS",
    "MAX_SPEED_SCALE",
    "MAX_TIMEOUT",
    "MIN_CHECK_RESOLUTION",
    "MIN_SPEED_SCALE",
    "MOTION_ITERATIONS",
    "MOTION_PLANNER",
    "MOTION_TIMEOUT",
    "SAMPLE_PERIOD",
    "SCENE",
    "SEED",
    "SEMANTICS",
    "SPEED_SCALE",
    "TIMEOUT",
    "WORLD_ANGLE_TOLERANCE",
    "WORLD_POSITION_TOLERANCE",
]

#: Time limit of one whole planning call, seconds.
TIMEOUT = 60.0
#: Largest planning time limit a request may ask for, seconds.
MAX_TIMEOUT = 600.0
#: Time limit of one motion query of the motion layer, seconds.
MOTION_TIMEOUT = 2.0
#: Deterministic mode: OMPL iterations of one motion query (instead of MOTION_TIMEOUT).
MOTION_ITERATIONS = 20_000
#: Motion-layer seed (OMPL and IK); a request's negative seed means this one.
SEED = 0
#: Longest task plan (actions) the task planners search for.
MAX_HORIZON = 40
#: The OMPL planner of the motion layer.
MOTION_PLANNER = "RRTConnect"
#: Check resolution: the largest joint step (rad or m) between checked states (the executor's
#: and the monitor's ``check_resolution`` parameters, a CheckPlan request's ``resolution`` when
#: 0, ``tmkit check --resolution``, the checker's and the planner's ``resolution``).  Motions
#: are certified (checker.MotionCertifier); the resolution applies only where a model's joints
#: cannot be bounded (the documented sampled fallback).
CHECK_RESOLUTION = 0.01
#: Finest check resolution a request (and the monitor's parameter) may ask for (rad or m).
MIN_CHECK_RESOLUTION = 1e-3
#: Speed scale of timed motions (a fraction of the joint limits), and its range.
SPEED_SCALE = 1.0
MIN_SPEED_SCALE = 1e-3
MAX_SPEED_SCALE = 1.0
#: Longest plan-file text a request may send (the planner's check service, the executor's goal), characters.
MAX_PLAN_CHARS = 64 * 1024 * 1024
#: Sample period of streamed states, seconds.
SAMPLE_PERIOD = 0.02
#: The planning service's default scene and semantics.
SCENE = "panda_blocks"
SEMANTICS = "blocks"
#: A plan is held to the world it was made for (scene.assumed): a frame it touches may be this
#: far (m) from where the plan assumed it, and turned this much (rad), before the executor and
#: ``tmkit check`` refuse the plan (the executor's ``world_position_tolerance`` and
#: ``world_angle_tolerance`` parameters).
WORLD_POSITION_TOLERANCE = 1e-3
WORLD_ANGLE_TOLERANCE = 1e-2
#: A tool without fingers (a flange, a suction cup) grasps this far (m) above the object's top:
#: the blocks semantics' grasp height, and the slack the reparent judge allows such a grasp.
GRASP_STANDOFF = 0.002
