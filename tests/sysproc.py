"""Process helpers shared by the system tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

PROCS = Path(__file__).resolve().parent / "procs"


def proc_env() -> dict[str, str]:
    """The environment of a test's child process: this process's, DDS on loopback."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_exec_node(*ros_args: str) -> subprocess.Popen:
    """Start the executor node (tests/procs/exec_node.py) with ROS arguments."""
    return subprocess.Popen(
        [sys.executable, str(PROCS / "exec_node.py"), "--ros-args", *ros_args],
        env=proc_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def stop_proc(p: subprocess.Popen) -> str:
    """Terminate ``p`` (kill after 10 s) and return its stderr."""
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    if p.stderr is None or p.stderr.closed:
        return ""
    return p.stderr.read()
