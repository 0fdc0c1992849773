"""Shared fixtures of the system tests: run real processes in this test's DDS domain."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
PROCS = TESTS / "procs"


def proc_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def spawn():
    """Start ``python tests/procs/NAME.py ARGS...``; every process is ended at teardown."""
    procs: list[subprocess.Popen] = []

    def _spawn(name: str, *args: str, **kw) -> subprocess.Popen:
        p = subprocess.Popen(
            [sys.executable, str(PROCS / f"{name}.py"), *map(str, args)],
            env=proc_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            **kw,
        )
        procs.append(p)
        return p

    yield _spawn
    for p in procs:
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
