"""``tmkit bench e2e``: ``tmkit plan`` of the Sussman anomaly end to end, split into phases.

Runs the README's command as a fresh process N times (``--timings`` makes it say when each
phase ended) and reports the median of each phase next to the median wall time:

- start + imports: from the process's spawn to the planning command having imported what it needs
- scene build: loading the scene (URDF, meshes, collision models)
- set-up: the planning session (checkers, semantics, PDDL, grounding, task and motion planners)
- task, motion, check: the task layer, the motion layer (IK, OMPL, timing) and the final
  certification of the plan, as the planner's own statistics count them
- other planning: the rest of the planning loop
- write: the plan file
- summary + exit: the summary table and the interpreter's exit

The load average of the machine before and after is part of the result: numbers from a
loaded machine are not the idle machine's.  So is the median CPU time (user + system) of the
process and its children, which the load changes much less than the wall time.
"""

from __future__ import annotations

import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["GOAL", "TARGET_S", "run"]

#: The README quickstart's goal (the Sussman anomaly) and the target of its wall time.
GOAL = "(and (on block_a block_b) (on block_b block_c))"
TARGET_S = 1.5

PHASES = (
    "start + imports",
    "scene build",
    "set-up",
    "task",
    "motion",
    "check",
    "other planning",
    "write",
    "summary + exit",
)


def _tmkit() -> list[str]:
    import shutil

    exe = shutil.which("tmkit")
    return [exe] if exe else [sys.executable, "-m", "tmkit_cli"]


def _load() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover - not Unix
        return float("nan")


def _one(argv: list[str], tmp: Path, i: int) -> dict[str, float]:
    out, timings = tmp / f"plan{i}.tmp", tmp / f"timings{i}.json"
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t_spawn = time.time()
    p0 = time.perf_counter()
    proc = subprocess.run(
        [*argv, "--output", str(out), "--timings", str(timings)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    wall = time.perf_counter() - p0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t_end = t_spawn + wall
    if proc.returncode != 0:
        raise RuntimeError(f"tmkit plan exited with {proc.returncode}: {proc.stderr.strip()[-500:]}")
    d = json.loads(timings.read_text(encoding="utf-8"))
    s, st = d["stamps"], d["stats"]
    planning = s["planned"] - s["plan_start"]
    return {
        "wall": wall,
        # CPU time of the process and its children (Fast Downward): what load changes least
        "cpu": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime),
        "start + imports": s["imported"] - t_spawn,
        "scene build": s["scene"] - s["imported"],
        "set-up": max(planning - st["total_time"], 0.0) + (s["plan_start"] - s["scene"]),
        "task": st["task_time"],
        "motion": st["motion_time"],
        "check": st["check_time"],
        "other planning": max(st["total_time"] - st["task_time"] - st["motion_time"] - st["check_time"], 0.0),
        "write": s["written"] - s["planned"],
        "summary + exit": t_end - s["written"],
    }


def _speed_probe() -> float:
    """Seconds of a fixed pure-Python loop (3 million additions), the best of 3: how fast this
    machine runs Python right now, so that runs on a virtual machine whose speed changes from
    hour to hour can be compared (the planner's phases scale with it)."""
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        s = 0
        for i in range(3_000_000):
            s += i
        best = min(best, time.perf_counter() - t0)
    return best


def run(runs: int = 5, deterministic: bool = False) -> dict:
    """Median wall time and phases (s) of ``runs`` fresh ``tmkit plan`` processes on the Sussman anomaly."""
    if runs < 1:
        raise ValueError(f"runs must be at least 1, got {runs}")
    argv = [*_tmkit(), "plan", "--scene", "panda_blocks", "--goal", GOAL]
    if deterministic:
        argv.append("--deterministic")
    load_before = _load()
    probe = _speed_probe()
    with tempfile.TemporaryDirectory(prefix="tmkit_bench_e2e_") as tmp:
        samples = [_one(argv, Path(tmp), i) for i in range(runs)]
    load_after = _load()
    from tmkit_planner.checker import kernels  # which kernels the runs loaded (the same environment)

    med = {k: statistics.median(s[k] for s in samples) for k in ("wall", "cpu", *PHASES)}
    return {
        "command": f"tmkit plan --scene panda_blocks --goal {GOAL!r}" + (" --deterministic" if deterministic else ""),
        "runs": runs,
        "phases": [{"phase": k, "median (s)": med[k], "share": med[k] / med["wall"]} for k in PHASES],
        "wall, median (s)": med["wall"],
        "wall, min (s)": min(s["wall"] for s in samples),
        "wall, max (s)": max(s["wall"] for s in samples),
        "cpu (user + system), median (s)": med["cpu"],
        "target (s)": TARGET_S,
        "under target": med["wall"] <= TARGET_S,
        "load average before": load_before,
        "load average after": load_after,
        "cpus": os.cpu_count(),
        "checker kernels": kernels.load().origin,
        "speed probe (s)": probe,
    }
