"""Shared fixtures of the system tests: run real processes in this test's DDS domain."""

from __future__ import annotations

import subprocess
import sys

import pytest
from sysproc import PROCS, proc_env, stop_proc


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
        stop_proc(p)
