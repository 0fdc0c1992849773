"""``tmkit bench cli``: how long the ``tmkit`` command takes to start.

Times ``tmkit --help`` and ``tmkit validate FILE`` (a small generated plan
file) as fresh processes, the median of N runs each, next to the start of a bare
``python -c pass`` measured in the same run (the floor no command can beat).
The target for ``tmkit --help`` is 0.3 s.
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["HELP_TARGET_S", "run"]

HELP_TARGET_S = 0.3

_PLAN = (
    "# a small plan file for tmkit bench cli\n"
    "m a b\np 0 0\np 0.5 0.25\n"
    "a PICK-UP x\nr x hand\n"
    "m a b\np 0.5 0.25\np 1 0.5\n"
)


def _tmkit() -> list[str]:
    exe = shutil.which("tmkit")
    return [exe] if exe else [sys.executable, "-m", "tmkit_cli"]


def _median_s(argv: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run(runs: int = 11) -> dict:
    """Median start-up times (s) of ``tmkit --help``, ``tmkit validate FILE`` and ``python -c pass``."""
    if runs < 1:
        raise ValueError(f"runs must be at least 1, got {runs}")
    tmkit = _tmkit()
    with tempfile.TemporaryDirectory(prefix="tmkit_bench_cli_") as tmp:
        plan = Path(tmp) / "plan.tmp"
        plan.write_text(_PLAN, encoding="utf-8")
        python_s = _median_s([sys.executable, "-c", "pass"], runs)
        help_s = _median_s([*tmkit, "--help"], runs)
        validate_s = _median_s([*tmkit, "validate", str(plan)], runs)
    return {
        "runs": runs,
        "python -c pass (s)": python_s,
        "tmkit --help (s)": help_s,
        "tmkit validate FILE (s)": validate_s,
        "help / python": help_s / python_s,
        "validate / python": validate_s / python_s,
        "help target (s)": HELP_TARGET_S,
        "help under target": help_s < HELP_TARGET_S,
    }
