"""Task-motion planning benchmark on panda_blocks-style scenes.

Problems: the Sussman anomaly (3 blocks), towers of 4, 5 and 6 blocks built
from blocks standing apart on the table, and towers of 8 and 10 blocks on the
bundled ``panda_tower_room`` scene (a wider table, blocks 14 cm or more
apart); each over several seeds.  ``optimal``: the task planner
(:class:`TampOptions`; None, the default, picks by problem size).  Reported per
problem: success rate, median total time, time in the task and motion layers,
motion plans and plan length.
"""

from __future__ import annotations

import copy
import statistics
from importlib import resources

import yaml

from ..scene import SceneModel, load_scene, parse_scene_dict
from ..tamp import TampOptions, plan_tamp

COLORS = ["red", "blue", "green", "yellow", [1.0, 0.5, 0.0], [0.6, 0.2, 0.8], [0.0, 0.8, 0.8], "gray"]


def tower_scene(n: int) -> SceneModel:
    """panda_blocks with ``n`` blocks standing apart on the table (b0 ... b{n-1})."""
    path = resources.files("tmkit_planner") / "scenes" / "panda_blocks.yaml"
    data = yaml.safe_load(path.read_text())
    frames = [f for f in data["frames"] if "moveable" not in f.get("types", [])]
    proto = next(f for f in data["frames"] if f["name"] == "block_a")
    spots = [(-0.05, y) for y in (0.3, 0.15, 0.0, -0.15, -0.3)] + [(0.15, y) for y in (0.3, 0.15, 0.0, -0.15, -0.3)]
    for i in range(n):
        b = copy.deepcopy(proto)
        b["name"] = f"b{i}"
        b["parent"] = "table"
        b["pose"] = {"translation": [spots[i][0], spots[i][1], 0.125]}
        b["geometry"]["color"] = COLORS[i % len(COLORS)]
        frames.append(b)
    data["frames"] = frames
    data["name"] = f"panda_tower{n}"
    return SceneModel.from_spec(parse_scene_dict(data, filename=f"<tower {n}>", base_dir=str(path.parent)))


def room_scene(n: int) -> SceneModel:
    """The bundled ``panda_tower_room`` scene with its first ``n`` blocks (b0 ... b{n-1}, 1 <= n <= 10)."""
    path = resources.files("tmkit_planner") / "scenes" / "panda_tower_room.yaml"
    data = yaml.safe_load(path.read_text())
    blocks = [f for f in data["frames"] if "moveable" in f.get("types", [])]
    if not 1 <= n <= len(blocks):
        raise ValueError(f"panda_tower_room has {len(blocks)} blocks; asked for {n}")
    keep = {f["name"] for f in blocks[:n]}
    data["frames"] = [f for f in data["frames"] if "moveable" not in f.get("types", []) or f["name"] in keep]
    data["name"] = f"panda_tower_room{n}"
    return SceneModel.from_spec(parse_scene_dict(data, filename=str(path), base_dir=str(path.parent)))


def tower_goal(n: int) -> str:
    return "(and " + " ".join(f"(on b{i + 1} b{i})" for i in range(n - 1)) + ")"


def problems() -> list[tuple[str, SceneModel, str]]:
    out = [("sussman", load_scene("panda_blocks"), "(and (on block_a block_b) (on block_b block_c))")]
    for n in (4, 5, 6):
        out.append((f"tower{n}", tower_scene(n), tower_goal(n)))
    for n in (8, 10):
        out.append((f"room_tower{n}", room_scene(n), tower_goal(n)))
    return out


def run(seeds: int = 5, timeout: float = 120.0, optimal: bool | None = None, only: tuple[str, ...] = ()) -> dict:
    rows = []
    for name, scene, goal in problems():
        if only and name not in only:
            continue
        times, task_t, motion_t, motions, lengths, ok = [], [], [], [], [], 0
        for seed in range(seeds):
            res = plan_tamp(scene, goal=goal, options=TampOptions(timeout=timeout, seed=seed, optimal=optimal))
            times.append(res.stats.total_time)
            task_t.append(res.stats.task_time)
            motion_t.append(res.stats.motion_time)
            if res.ok:
                ok += 1
                s = res.plan.summary()
                motions.append(s.motion_plans)
                lengths.append(s.actions)
        rows.append(
            {
                "problem": name,
                "blocks": len([f for f in scene.frames if "moveable" in scene.frames[f].types]),
                "success": f"{ok}/{seeds}",
                "median_total_s": round(statistics.median(times), 3),
                "max_total_s": round(max(times), 3),
                "median_task_s": round(statistics.median(task_t), 3),
                "median_motion_s": round(statistics.median(motion_t), 3),
                "motion_plans": round(statistics.mean(motions), 1) if motions else None,
                "plan_length": round(statistics.mean(lengths), 1) if lengths else None,
            }
        )
    planner = {
        True: "smt (shortest plans)",
        False: "fast downward",
        None: "auto (smt up to 400 ground actions, else fast downward)",
    }[optimal]
    return {"rows": rows, "seeds": seeds, "timeout_s": timeout, "task_planner": planner}
