"""Plan-file parse/write throughput on a generated 7-variable plan.

The baseline, run in the same process on the same text, is the naive
line-by-line reader (split each line, ``float()`` each token) with no validation.
"""

from __future__ import annotations

import io
import time

import numpy as np

from .. import planfile as pf


def _best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _naive_parse(text: str) -> list[list[float]]:
    rows = []
    for line in text.split("\n"):
        if line.startswith("p "):
            rows.append([float(x) for x in line.split()[1:]])
    return rows


def run(waypoints: int = 100_000, variables: int = 7, repeat: int = 3, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    names = tuple(f"joint_{i}" for i in range(variables))
    w = rng.uniform(-np.pi, np.pi, size=(waypoints, variables))
    plan = pf.Plan([pf.Action("MOVE start goal"), pf.MotionPlan(names, w), pf.Reparent("obj", "hand")])
    text = pf.dumps(plan)
    mb = len(text.encode()) / 1e6

    t_write = _best_of(lambda: pf.write(plan, io.StringIO()), repeat)
    t_parse = _best_of(lambda: pf.parse_string(text), repeat)
    t_naive = _best_of(lambda: _naive_parse(text), repeat)
    assert pf.parse_string(text) == plan  # the measured parse is a lossless one
    return {
        "waypoints": waypoints,
        "variables": variables,
        "file_mb": round(mb, 3),
        "parse_mb_per_s": round(mb / t_parse, 1),
        "write_mb_per_s": round(mb / t_write, 1),
        "baseline_naive_parse_mb_per_s": round(mb / t_naive, 1),
        "parse_ratio_vs_naive": round(t_naive / t_parse, 2),
        "parse_s": round(t_parse, 4),
        "write_s": round(t_write, 4),
    }
