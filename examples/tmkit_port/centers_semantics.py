"""The centres domain ported from its TMKit script (centers_tmkit.py) to this project:

    tmkit plan --scene panda_blocks --domain examples/tmkit_port/centers.pddl \
        --semantics examples/tmkit_port/centers_semantics.py --goal "(on block_c table)" -o out.tmp
"""

from tmkit_planner.semantics import Attach, MoveTo, RefinementError, Semantics
from tmkit_planner.semantics.grasps import place_poses, top_grasps


class Centers(Semantics):
    name = "centers"

    def __init__(self, scene):
        self.scene = scene

    # scene_objects: one type, the moveable and the surface frames
    def objects(self, world):
        names = world.scene.frames_of_type("moveable") + world.scene.frames_of_type("surface")
        return {n: "thing" for n in names}

    # scene_state: the parent of every moveable frame, and what has nothing on it
    def initial_state(self, world):
        moveable = world.scene.frames_of_type("moveable")
        facts = {("moveable", b) for b in moveable}
        held = [b for b in moveable if world.scene.is_robot_frame(world.state.parent(b))]
        facts |= {("holding", b) for b in held}
        facts |= {("on", b, world.state.parent(b)) for b in moveable if b not in held}
        if not held:
            facts.add(("handempty",))
        supports = {world.state.parent(b) for b in moveable}
        facts |= {("clear", n) for n in self.objects(world) if n not in supports and n not in held}
        for s in world.scene.frames_of_type("surface"):
            facts.add(("surface", s))
            if self._centre_free(world, s):
                facts.add(("centre-free", s))
        return facts

    def _centre_free(self, world, surface):
        """Nothing stands on the surface within 10 cm of its centre."""
        for b in world.scene.frames_of_type("moveable"):
            if world.state.parent(b) == surface:
                x, y = world.state.pose(b).translation[:2]  # in the surface's frame
                if (x * x + y * y) ** 0.5 < 0.1:
                    return False
        return True

    # refine operators: op_pick and op_place
    def refine(self, action, world):
        chk, q, st = world.checker, world.q, world.state
        if action.name == "pick":
            obj, _src = action.args
            grasps = top_grasps(chk, obj, q, st, depth=0.02)
            if not grasps:
                raise RefinementError("no_grasp", f"no top-down grasp of {obj}")
            return [MoveTo(poses=[g.pose for g in grasps], label=f"grasp {obj}"), Attach(obj, world.scene.end_effector)]
        if action.name == "place":
            obj, dst = action.args
            try:
                poses = place_poses(chk, obj, dst, q, st)  # the held object on the centre of dst
            except ValueError as e:
                raise RefinementError("no_target", f"{action}: {e}") from None
            return [MoveTo(poses=poses, label=f"place {obj} on {dst}"), Attach(obj, dst)]
        raise RefinementError("unknown_action", f"no refinement for {action.name}")


def make_semantics(scene):
    return Centers(scene)
