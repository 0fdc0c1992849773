# The TMKit version of the centres domain (Python 2, TMKit's runtime); kept for the
# side-by-side in the README.  It does not run here: see centers_semantics.py.
import aminopy as aa
import tmsmtpy as tm

FRAME = "end_effector_grasp"


def scene_objects(scene):
    things = ["THING"] + [f.name for f in tm.collect_frame_type(scene, "moveable")]
    things += [f.name for f in tm.collect_frame_type(scene, "surface")]
    return [things]


def scene_state(scene, configuration):
    facts = [["HANDEMPTY"]]
    supports = set()
    for f in tm.collect_frame_type(scene, "moveable"):
        facts.append(["MOVEABLE", f.name])
        facts.append(["ON", f.name, f.parent])
        supports.add(f.parent)
    for f in tm.collect_frame_type(scene, "moveable") + tm.collect_frame_type(scene, "surface"):
        if f.name not in supports:
            facts.append(["CLEAR", f.name])
    for f in tm.collect_frame_type(scene, "surface"):
        facts.append(["SURFACE", f.name])
        if centre_free(scene, f):
            facts.append(["CENTRE-FREE", f.name])
    return facts


def centre_free(scene, surface):
    for f in tm.collect_frame_type(scene, "moveable"):
        if f.parent == surface.name:
            p = aa.translation(aa.frame_fixed_tf(f))
            if (p[0] ** 2 + p[1] ** 2) ** 0.5 < 0.1:
                return False
    return True


def op_pick(scene, config, op):
    (_act, obj, _src) = op
    nop = tm.op_nop(scene, config)
    mp = tm.op_motion(nop, aa.scene_chain(scene, "", FRAME), tm.op_tf_abs(nop, obj))
    return tm.op_reparent(mp, FRAME, obj)


def op_place(scene, config, op):
    (_act, obj, dst) = op
    nop = tm.op_nop(scene, config)
    h = scene[obj].collision[0].shape.dimension[2] / 2 + scene[dst].collision[0].shape.dimension[2] / 2
    g_tf_o = aa.mul(tm.op_tf_abs(nop, dst), aa.tf2(1, [0, 0, h + 1e-4]))
    mp = tm.op_motion(nop, aa.scene_chain(scene, "", obj), g_tf_o)
    return tm.op_reparent(mp, dst, obj)


tm.bind_scene_objects(scene_objects)
tm.bind_scene_state(scene_state)
tm.bind_refine_operator(op_pick, "PICK")
tm.bind_refine_operator(op_place, "PLACE")
