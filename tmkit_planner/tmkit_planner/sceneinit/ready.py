"""The searches of ``scene init``: the hand opened, the ready pose above a block, the pairs that always collide."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..scene.errors import SceneError
from .draft import BLOCK, Draft, dump_yaml
from .urdftree import UrdfTree


def said(e: BaseException) -> str:
    if isinstance(e, SceneError):
        return str(e)
    return getattr(e, "message", None) or " ".join(str(e).split())


def open_hand(draft: Draft, urdf: str, tree: UrdfTree, zero: dict[str, float], group: set[str], gripper: list[str]):
    """``zero`` with each hand joint (revolute, outside the group, a short branch: a gripper's,
    of either hand) at one end of its range when at 0 the links it moves collide with the
    robot (a gripper whose 0 is shut on itself)."""
    from ..checker.core import Checker

    hand = [
        j
        for j in tree.joints.values()
        if j.moving and j.type == "revolute" and j.name not in group and not tree.is_arm(j)
        if math.isfinite(j.lower) and math.isfinite(j.upper)
    ]
    if not hand:
        return zero
    draft.robot["configurations"] = {"ready": dict(zero)}
    scene = draft.scene(urdf)
    checker = Checker(scene)
    robot = set(tree.links)

    def contact(values: dict[str, float], moved: set[str]) -> bool:
        pairs = checker.collisions(scene.q_from_dict(values))
        return any({a, b} <= robot and (a in moved or b in moved) for a, b in pairs)

    out = dict(zero)
    for j in hand:
        moved = set(tree.below(j.child))
        if not contact(out, moved):
            continue
        for end in (j.lower, j.upper):
            if not contact(out | {j.name: end}, moved):
                out[j.name] = end
                break
    return out


def find_ready(
    draft: Draft,
    urdf: str,
    zero: dict[str, float],
    reach: float,
    root_z: float,
    x_first: float,
    front: float,
    fixed_boxes: list,
    seed: int,
) -> tuple[bool, str]:
    """Place the table and block and find the ready pose above them (into ``draft``);
    (found, the last failure).  The fixed placements in front (+x) first, then poses of
    the grasp frame pointing down drawn from random configurations of the group."""
    from ..checker.core import Checker
    from ..motion.ik import IKSolver, MotionPlanningError

    last_error = ""
    down = np.diag([1.0, -1.0, -1.0])
    tries: list[tuple[float, float, float, float, pin.SE3, dict | None]] = []
    for frac, above in _PLACEMENTS:
        # the table at half the reach, nearer when the ready pose above the block is out of reach;
        # the table clears what never moves (a mobile base, a pedestal) by 5 cm
        dist = max(x_first + frac * reach, front + 0.05 + 0.2 * reach)
        top = root_z + 0.2 * reach
        tries.append((dist, 0.0, top, root_z, pin.SE3(down, np.array([dist, 0.0, top + BLOCK + above * reach])), None))
    sampled = False
    i = 0
    while i < len(tries):
        x, y, top, floor_z, target, seed_q = tries[i]
        i += 1
        draft.frames(x, y, top, floor_z, reach)
        draft.robot["configurations"] = {"ready": dict(zero)}
        try:
            scene = draft.scene(urdf)
            q0 = scene.start_q if seed_q is None else scene.q_from_dict(seed_q)
            sol = IKSolver(scene, Checker(scene)).solve(target, q0, seed=seed)
        except MotionPlanningError as e:
            last_error = e.message
        except (SceneError, ValueError, RuntimeError) as e:
            last_error = said(e)
        else:
            lo, hi = scene.q_to_dict(scene.lower), scene.q_to_dict(scene.upper)
            values = {k: min(max(round(float(v), 4), lo[k]), hi[k]) + 0.0 for k, v in scene.q_to_dict(sol.q).items()}
            draft.robot["configurations"] = {"ready": {k: v for k, v in values.items() if k in zero}}
            final = draft.scene(urdf)
            if Checker(final).check(final.start_q).ok:
                return True, ""
            last_error = "the ready pose found collides once rounded"
        if i == len(tries) and not sampled:
            sampled = True
            try:
                tries += _sampled_placements(draft.scene(urdf), reach, root_z, fixed_boxes, seed)
            except (SceneError, ValueError, RuntimeError) as e:
                last_error = said(e)
    draft.robot["configurations"] = {"ready": dict(zero)}
    return False, last_error


#: (table distance, height of the ready pose above the block), as fractions of the reach, in the order tried.
_PLACEMENTS = ((0.5, 0.2), (0.45, 0.15), (0.4, 0.1), (0.55, 0.1), (0.35, 0.2), (0.3, 0.1))


#: Random configurations of the group searched for poses of the grasp frame pointing down.
SAMPLED_CONFIGURATIONS = 2000


#: Largest angle (degrees) from straight down of a sampled grasp frame's approach.
_SAMPLED_TILT = 10.0


#: At most this many of them are tried as ready poses (a table and block under each).
SAMPLED_PLACEMENTS = 6


def _sampled_placements(scene, reach: float, root_z: float, fixed_boxes: list, seed: int) -> list:
    """Placements under poses the grasp frame reaches pointing down (within :data:`_SAMPLED_TILT` degrees),
    drawn from random configurations of the group: for robots whose arm does not reach
    down in front (+x) at the table's height (a humanoid's arm, an arm facing -y)."""
    rng = np.random.default_rng(seed)
    base = scene.start_q
    gi = np.asarray(scene.group_indices)
    qs = np.repeat(base[None, :], SAMPLED_CONFIGURATIONS, axis=0)
    qs[:, gi] = scene.random_q(rng, SAMPLED_CONFIGURATIONS)[:, gi]
    qs = scene.apply_mimics(qs)
    fid = scene.robot_frame_id("end_effector_grasp")
    d = scene.model.createData()
    found = []
    for q in qs:
        pin.framesForwardKinematics(scene.model, d, q)
        g = d.oMf[fid]
        if g.rotation[2, 2] > -math.cos(math.radians(_SAMPLED_TILT)):
            continue
        p = g.translation
        horizontal = float(np.hypot(p[0], p[1]))
        if horizontal < 0.15 * reach:  # over the robot's own base
            continue
        top = float(p[2]) - 0.1 * reach - BLOCK
        floor_z = min(root_z, top - 0.2 * reach)
        # the table (as table_frames draws it) must stand clear of what never moves (legs, a base)
        lo = np.array([p[0] - 0.2 * reach, p[1] - 0.4 * reach, floor_z]) - 0.02
        hi = np.array([p[0] + 0.2 * reach, p[1] + 0.4 * reach, top]) + 0.02
        if any(bool(np.all(lo < b_hi) and np.all(b_lo < hi)) for b_lo, b_hi in fixed_boxes):
            continue
        ahead = 1.0 - float(p[0]) / horizontal  # 0 straight in front (+x), 2 behind
        score = abs(horizontal - 0.5 * reach) + 0.5 * abs(float(p[2]) - root_z) + 0.1 * reach * ahead
        found.append((score, q, pin.SE3(g), top, floor_z))
    found.sort(key=lambda t: t[0])
    out = []
    for _, q, g, top, floor_z in found[:SAMPLED_PLACEMENTS]:
        p = g.translation
        # the yaw a grasp of the block takes: a quarter turn's multiple (the block is a box)
        yaw = round(math.atan2(g.rotation[1, 0], g.rotation[0, 0]) / (0.5 * math.pi)) * 0.5 * math.pi
        R = pin.rpy.rpyToMatrix(0.0, 0.0, yaw) @ np.diag([1.0, -1.0, -1.0])
        out.append((float(p[0]), float(p[1]), top, floor_z, pin.SE3(R, p.copy()), scene.q_to_dict(q)))
    return out


#: Random configurations in which a pair of links must collide to be taken as touching by construction.
ALWAYS_SAMPLES = 100


def always_colliding(robot: dict, allowed: list, urdf: str, seed: int) -> list[tuple[str, str]]:
    """Link pairs that collide in every one of :data:`ALWAYS_SAMPLES` random configurations
    (within the limits): parts that overlap by construction (a telescoping torso), not
    collisions a motion could avoid."""
    from ..checker.core import Checker
    from ..scene.model import SceneModel
    from ..scene.parse import parse_scene_text

    doc = {"robot": robot, "frames": [], "allowed_collisions": [p for p in allowed if "floor" not in p]}
    scene = SceneModel.from_spec(parse_scene_text(dump_yaml(doc), filename=f"<robot of {urdf}>", base_dir=Path.cwd()))
    checker = Checker(scene)
    always: set[frozenset[str]] | None = None
    for q in scene.random_q(np.random.default_rng(seed), ALWAYS_SAMPLES):
        pairs = {frozenset(p) for p in checker.collisions(q) if p[0] != p[1]}
        always = pairs if always is None else always & pairs
        if not always:
            return []
    return [tuple(sorted(p)) for p in sorted(always or (), key=sorted)]  # type: ignore[misc]
