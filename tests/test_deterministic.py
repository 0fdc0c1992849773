"""Deterministic mode: the same request on the same world gives the same plan file, byte for
byte, on any machine load.

``tmkit plan --deterministic`` bounds the motion layer by work (OMPL iterations, IK attempts)
instead of wall time, and the task layer (Fast Downward) is deterministic by itself.  The
second run plans beside two CPU hogs (busy processes, one per core), so that every time limit
of the default mode would be hit at other points of the search.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from sysproc import proc_env, start, tmkit_cmd

GOAL = "(and (on block_a block_b) (on block_b block_c))"
HOG = "import time\nt = time.time()\nwhile time.time() - t < 600:\n    pass\n"


def _plan(out, *extra) -> bytes:
    r = subprocess.run(
        tmkit_cmd("plan", "-s", "panda_blocks", "--goal", GOAL, "--deterministic", "-o", out, *extra),
        capture_output=True,
        text=True,
        env=proc_env(),
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    return out.read_bytes()


@pytest.mark.system
def test_the_same_request_gives_the_same_bytes_beside_a_cpu_hog(tmp_path):
    quiet = _plan(tmp_path / "quiet.tmp")
    hogs = [start([sys.executable, "-c", HOG]) for _ in range(2)]
    try:
        loaded = _plan(tmp_path / "loaded.tmp")
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    assert loaded == quiet
    assert b"found a plan with 6 actions" in quiet
