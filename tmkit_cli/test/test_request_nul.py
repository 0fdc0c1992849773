"""`tmkit request` refuses to send text holding a NUL (ROS strings end there)."""

import os
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.system  # every test here runs the tmkit command as a process


def test_request_refuses_a_problem_file_with_a_nul(tmp_path):
    problem = tmp_path / "p.pddl"
    problem.write_text("(define (problem p) (:domain blocks) (:goal (on a\0 b)))")
    r = subprocess.run(
        [shutil.which("tmkit"), "request", "--problem", str(problem), "--wait", "0.1"],
        capture_output=True,
        text=True,
        env=os.environ,
        timeout=120,
    )
    assert r.returncode == 2
    assert "problem contains a NUL character" in r.stderr and "ROS strings end at NUL" in r.stderr
