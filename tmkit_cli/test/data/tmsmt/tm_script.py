# A domain script written for TMKit's runtime (Python 2, aminopy/tmsmtpy).
GRID = 0.1

import tmsmtpy as tm  # noqa: E402 (TMKit scripts set constants before importing, as here)


def scene_objects(scene):
    return [["BLOCK"] + [f.name for f in tm.collect_frame_type(scene, "moveable")]]


tm.bind_scene_objects(scene_objects)
