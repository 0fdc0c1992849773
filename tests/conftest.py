"""Shared fixtures of the system tests: run real processes in this test's DDS domain."""

from __future__ import annotations

import subprocess

import pytest
from sysproc import start_proc, stop_proc


@pytest.fixture
def spawn():
    """Start ``python tests/procs/NAME.py ARGS...``; every process is ended at teardown."""
    procs: list[subprocess.Popen] = []

    def _spawn(name: str, *args: str, **kw) -> subprocess.Popen:
        p = start_proc(name, *args, **kw)
        procs.append(p)
        return p

    yield _spawn
    for p in procs:
        stop_proc(p)
