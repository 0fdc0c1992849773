"""Plan-file parse/write throughput on a generated 7-variable plan.

Two baselines, run in the same process on the same numbers: the naive line-by-line
reader (split each line, ``float()`` each token) with no validation, and pyarrow's
CSV reader (a benchmark-only dependency, pinned in requirements.txt) on the numeric
block alone (the waypoints' values, space-separated, one row a line, read into float64
columns and then one array), from bytes in memory.  ``parse_vs_pyarrow`` is pyarrow's
time over tmkit's (above 1: tmkit is faster), tmkit enforcing TMKit's grammar and
locating errors, pyarrow only reading numbers.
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


def _pyarrow_reader(numeric: bytes, variables: int):
    """A function reading ``numeric`` (space-separated values, one row a line) with pyarrow's
    CSV reader into one ``(rows, variables)`` float64 array; None without pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pcsv
    except ImportError:
        return None
    names = [f"v{i}" for i in range(variables)]
    read = pcsv.ReadOptions(column_names=names)
    parse = pcsv.ParseOptions(delimiter=" ")
    convert = pcsv.ConvertOptions(column_types=dict.fromkeys(names, pa.float64()))

    def read_numbers() -> np.ndarray:
        table = pcsv.read_csv(pa.BufferReader(numeric), read_options=read, parse_options=parse, convert_options=convert)
        return np.column_stack([c.to_numpy() for c in table.columns])

    return read_numbers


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
    numeric = "".join(line[2:] + "\n" for line in text.split("\n") if line.startswith("p ")).encode()
    arrow = _pyarrow_reader(numeric, variables)
    t_arrow = None
    if arrow is not None:
        assert np.array_equal(arrow(), w)  # the same numbers, read to the same values
        t_arrow = _best_of(arrow, repeat)
    return {
        "waypoints": waypoints,
        "variables": variables,
        "file_mb": round(mb, 3),
        "parse_mb_per_s": round(mb / t_parse, 1),
        "write_mb_per_s": round(mb / t_write, 1),
        "baseline_naive_parse_mb_per_s": round(mb / t_naive, 1),
        "parse_ratio_vs_naive": round(t_naive / t_parse, 2),
        "baseline_pyarrow_csv_mb_per_s": None if t_arrow is None else round(len(numeric) / 1e6 / t_arrow, 1),
        "parse_vs_pyarrow": None if t_arrow is None else round(t_arrow / t_parse, 2),
        "pyarrow_s": None if t_arrow is None else round(t_arrow, 4),
        "parse_s": round(t_parse, 4),
        "write_s": round(t_write, 4),
    }
