"""Blocks-world semantics (TMKit's ``tm-blocks`` domain), written against the plug-in interface.

Symbols from a scene:

* blocks: the scene's ``moveable`` frames;
* locations: cells of a square grid on each working surface -- the ``surface``
  frames that hold a block in the start scene, plus any listed in
  ``surfaces`` -- named ``<surface>_<i>_<j>``.  The grid is aligned with the
  surface's sides and anchored at the first block standing on it, so that
  blocks of the start scene sit on cells; a block that sits off the grid gets a
  location of its own (``<surface>_<block>_start``) and the cells it covers are
  dropped.  Cells the robot cannot reach (no IK solution for a top-down grasp
  pose there, collisions ignored) are dropped too, so the task layer never
  proposes them;
* ``(on x y)`` when block x's parent frame is block y, ``(ontable x l)`` when
  its parent is a working surface and it stands on cell l, ``(clear x)`` for
  blocks and cells with nothing on them, ``(holding x)`` / ``(handempty)``
  from the frames that hang from the robot.

Refinement (one motion per action, then a reparent, as TMKit writes plans):

* ``pick-up x l`` / ``unstack x y``: move to a top-down grasp of x (every yaw
  the gripper allows, the nearest first), then ``r x END_EFFECTOR``;
* ``put-down x l``: move so that x stands upright at cell l, then ``r x SURFACE``;
* ``stack x y``: move so that x stands centred on y, then ``r x y``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pinocchio as pin

from .. import defaults
from ..checker import Checker
from ..checker.reparents import tool_reach
from ..motion.ik import IKOptions, IKSolver, MotionPlanningError
from ..scene import WORLD, SceneModel, SceneState
from ..task.grounded import Atom, GroundAction
from ..task.smt import PartialState
from . import Attach, MoveTo, RefinementError, Semantics, Step, World
from .grasps import gripper_for, object_top, place_poses, top_down_rotation, top_grasps

__all__ = ["BlocksSemantics", "Location"]


@dataclass(frozen=True)
class Location:
    """A place on a surface: ``offset`` (world dx, dy) from the centre of its top face."""

    name: str
    surface: str
    offset: tuple[float, float]
    center: tuple[float, float, float]  # world position of the cell centre on the top face


#: How far (m) the robot's geometry reaches past the end-effector frame along its approach
#: axis (:func:`tmkit_planner.checker.reparents.tool_reach`, the reach the reparent judge allows).
tool_protrusion = tool_reach


class BlocksSemantics(Semantics):
    """The blocks world over a scene; see the module docstring."""

    name = "blocks"

    def __init__(
        self,
        scene: SceneModel,
        cell: float = 0.1,
        surfaces: tuple[str, ...] = (),
        reach_filter: bool = True,
        grasp_depth: float | None = None,
    ):
        if not cell > 0:
            raise ValueError(f"grid cell size must be positive, got {cell}")
        self.scene = scene
        self.cell = float(cell)
        # tool point below the top face of a grasped block: 2 cm into the fingers of a
        # gripper; 2 mm above the face for a bare flange or suction tool (no fingers)
        if grasp_depth is None:
            # without finger joints among the gripper links the hand may still reach past
            # the tool frame (Baxter's closed fingers): hover 2 mm beyond its farthest part
            grasp_depth = (
                0.02
                if gripper_for(scene).max_opening is not None
                else -defaults.GRASP_STANDOFF - tool_protrusion(scene)
            )
        self.grasp_depth = float(grasp_depth)
        self.checker = Checker(scene)
        self.blocks = [f for f in scene.frames if "moveable" in scene.frames[f].types]
        q0 = scene.start_q
        st = scene.initial_state
        working = set(surfaces)
        for b in self.blocks:
            p = st.parent(b)
            if p in scene.frames and "surface" in scene.frames[p].types:
                working.add(p)
        for s in surfaces:
            if s not in scene.frames or "surface" not in scene.frames[s].types:
                raise ValueError(f"'{s}' is not a surface frame of scene {scene.name}")
        self.surfaces = sorted(working)
        self.locations: dict[str, Location] = {}
        for s in self.surfaces:
            for loc in self._grid(s, q0, st):
                self.locations[loc.name] = loc
        if reach_filter:
            self._drop_unreachable(q0)

    # ------------------------------------------------------------------ grid
    def _grid(self, surface: str, q: np.ndarray, state: SceneState) -> list[Location]:
        top = object_top(self.checker, surface, q, state)
        if len(top.axes) != 2:
            raise ValueError(f"surface '{surface}' must be a box to carry a grid of locations")
        u, v = top.axes
        wu, wv = top.widths
        c = self.cell
        on_it = [b for b in self.blocks if state.parent(b) == surface]
        # anchor the grid at the first block on the surface (fractional cell offset)
        au = av = 0.0
        if on_it:
            d = self.checker.frame_pose(on_it[0], q, state).translation - top.center
            au, av = float(d @ u), float(d @ v)
        half_u, half_v = wu / 2 - c / 2 + 1e-9, wv / 2 - c / 2 + 1e-9
        iu = np.arange(math.ceil((-half_u - au) / c), math.floor((half_u - au) / c) + 1)
        iv = np.arange(math.ceil((-half_v - av) / c), math.floor((half_v - av) / c) + 1)
        cells: list[tuple[str, float, float]] = []
        for i, ku in enumerate(iu):
            for j, kv in enumerate(iv):
                cells.append((f"{surface}_{i}_{j}", au + ku * c, av + kv * c))
        out: list[Location] = []
        taken: list[tuple[float, float]] = []
        for b in on_it:
            d = self.checker.frame_pose(b, q, state).translation - top.center
            bu, bv = float(d @ u), float(d @ v)
            near = [(n, cu, cv) for n, cu, cv in cells if abs(cu - bu) < 1e-3 and abs(cv - bv) < 1e-3]
            if not near:
                name = f"{surface}_{b}_start"
                out.append(self._location(name, surface, top, u, v, bu, bv))
                taken.append((bu, bv))
        for n, cu, cv in cells:
            if any(math.hypot(cu - tu, cv - tv) < c - 1e-9 for tu, tv in taken):
                continue
            out.append(self._location(n, surface, top, u, v, cu, cv))
        return out

    @staticmethod
    def _location(name: str, surface: str, top, u, v, du: float, dv: float) -> Location:
        w = du * u + dv * v
        center = top.center + w
        return Location(name, surface, (float(w[0]), float(w[1])), tuple(float(x) for x in center))

    def _drop_unreachable(self, q0: np.ndarray) -> None:
        ik = IKSolver(
            self.scene,
            self.checker,
            # bounded by attempts, not time: the same places are dropped on any machine load
            options=IKOptions(attempts=12, timeout=None, position_tolerance=1e-4, orientation_tolerance=1e-3),
        )
        heights = [2 * object_top(self.checker, b, q0).half_height for b in self.blocks] or [0.05]
        h = max(heights)
        g = gripper_for(self.scene)
        occupied = {self._cell_of(b, q0, self.scene.initial_state) for b in self.blocks}
        self.unreachable: dict[str, Location] = {}
        for name, loc in list(self.locations.items()):
            if name in occupied:
                continue
            p = np.array(loc.center) + np.array([0.0, 0.0, h])
            targets = [pin.SE3(top_down_rotation(y, g), p) for y in (0.0, math.pi / 2, math.pi, -math.pi / 2)]
            try:
                ik.solve(targets, q0, collision_free=False)
            except MotionPlanningError:
                self.unreachable[name] = self.locations.pop(name)

    def _cell_of(self, block: str, q: np.ndarray, state: SceneState) -> str | None:
        p = self.checker.frame_pose(block, q, state).translation
        best, dist = None, math.inf
        for name, loc in self.locations.items():
            if loc.surface != state.parent(block):
                continue
            d = math.hypot(p[0] - loc.center[0], p[1] - loc.center[1])
            if d < dist:
                best, dist = name, d
        return best if dist < self.cell / 2 else None

    # ------------------------------------------------------------------ symbols
    def domain_text(self) -> str:
        return (resources.files("tmkit_planner") / "domains" / "tm-blocks.pddl").read_text()

    def objects(self, world: World) -> dict[str, str]:
        out = {b: "block" for b in self.blocks}
        out.update({n: "location" for n in self.locations})
        return out

    def _holder(self, state: SceneState, frame: str) -> bool:
        cur = frame
        while cur in self.scene.frames:
            cur = state.parent(cur)
        return cur != WORLD

    def initial_state(self, world: World) -> set[Atom]:
        st, q = world.state, world.q
        atoms: set[Atom] = set()
        occupied: set[str] = set()
        held = [b for b in self.blocks if self._holder(st, b)]
        for b in self.blocks:
            if b in held:
                atoms.add(("holding", b))
                continue
            p = st.parent(b)
            if p in self.blocks:
                atoms.add(("on", b, p))
            elif p in self.surfaces:
                cell = self._cell_of(b, q, st)
                if cell is None:
                    raise RefinementError("off_grid", f"{b} stands on {p} but on none of its locations")
                atoms.add(("ontable", b, cell))
                occupied.add(cell)
            else:
                raise RefinementError(
                    "unsupported", f"{b} stands on '{p}', which is neither a block nor a working surface"
                )
        supports = {st.parent(b) for b in self.blocks}
        for b in self.blocks:
            if b not in held and b not in supports:
                atoms.add(("clear", b))
        for n in self.locations:
            if n not in occupied:
                atoms.add(("clear", n))
        if not held:
            atoms.add(("handempty",))
        return atoms

    def goal_from_scene(self, world: World, goal_scene: SceneModel) -> str:
        """A goal formula placing every block as in ``goal_scene``."""
        parts = []
        gst = goal_scene.initial_state
        gchk = Checker(goal_scene)
        named = getattr(goal_scene, "goal_frames", None)  # a partial goal scene constrains only these
        for b in self.blocks:
            if b not in goal_scene.frames or (named is not None and b not in named):
                continue
            p = gst.parent(b)
            if p in self.blocks:
                parts.append(f"(on {b} {p})")
            elif p in self.surfaces:
                pos = gchk.frame_pose(b, goal_scene.start_q, gst).translation
                best = min(
                    (
                        loc
                        for loc in list(self.locations.values()) + list(getattr(self, "unreachable", {}).values())
                        if loc.surface == p
                    ),
                    key=lambda loc: math.hypot(pos[0] - loc.center[0], pos[1] - loc.center[1]),
                    default=None,
                )
                if best is None or math.hypot(pos[0] - best.center[0], pos[1] - best.center[1]) > self.cell / 2:
                    raise ValueError(
                        f"{goal_scene.spec.filename if hasattr(goal_scene, 'spec') else 'goal scene'}: "
                        f"{b} is not on a location of {p}"
                    )
                parts.append(f"(ontable {b} {best.name})")
            else:
                raise ValueError(f"goal scene puts {b} on '{p}', which is neither a block nor a working surface")
        if not parts:
            raise ValueError("the goal scene places none of the blocks")
        return "(and " + " ".join(parts) + ")"

    def unreachable_in(self, goal_text: str) -> list[str]:
        """Locations named in a goal that the robot cannot reach."""
        return [
            n for n in getattr(self, "unreachable", {}) if n in goal_text.replace("(", " ").replace(")", " ").split()
        ]

    def failure_context(self, action: GroundAction, state, reason: str):
        """The symbolic situation a refinement failure depends on.

        An unreachable pose (pure kinematics, collisions ignored) for ``pick-up``
        or ``put-down`` depends only on the fixed location: the action is
        forbidden in every state.  Anything else (collisions, no path, a stack
        whose height depends on the tower) depends on the whole state.
        """
        if reason == "unreachable_pose" and action.name in ("pick-up", "put-down"):
            return PartialState()
        return state

    # ------------------------------------------------------------------ refinement
    def refine(self, action: GroundAction, world: World) -> list[Step]:
        name, args = action.name, action.args
        ee = self.scene.end_effector
        chk, q, st = world.checker, world.q, world.state
        try:
            if name in ("pick-up", "unstack"):
                x = args[0]
                grasps = top_grasps(chk, x, q, st, depth=self.grasp_depth)
                return [MoveTo(poses=[g.pose for g in grasps], label=f"grasp {x}"), Attach(x, ee)]
            if name == "put-down":
                x, loc_name = args
                loc = self.locations[loc_name]
                top = object_top(chk, loc.surface, q, st)
                offset = (loc.center[0] - top.center[0], loc.center[1] - top.center[1])
                poses = place_poses(chk, x, loc.surface, q, st, offset=offset)
                return [MoveTo(poses=poses, label=f"place {x} at {loc_name}"), Attach(x, loc.surface)]
            if name == "stack":
                x, y = args
                poses = place_poses(chk, x, y, q, st)
                return [MoveTo(poses=poses, label=f"stack {x} on {y}"), Attach(x, y)]
        except (ValueError, KeyError) as e:
            raise RefinementError("no_target", f"{action}: {e}") from None
        raise RefinementError("unknown_action", f"blocks semantics cannot refine action '{name}'")
