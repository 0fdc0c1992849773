"""``tmkit demo`` runs end to end and leaves a plan file that passes the checker."""

import shutil
import subprocess

from tmkit_planner import planfile


def test_demo_runs_and_writes_a_valid_plan(tmp_path):
    tmkit = shutil.which("tmkit")
    assert tmkit, "tmkit is not on PATH: source env.sh"
    r = subprocess.run([tmkit, "demo", "-o", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "plan valid" in r.stdout
    out = tmp_path / "sussman_panda.tmp"
    plan = planfile.parse_file(out)
    assert plan.summary().actions == 6
    r = subprocess.run([tmkit, "check", str(out), "--scene", "panda_blocks", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
