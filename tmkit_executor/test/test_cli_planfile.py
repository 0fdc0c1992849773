"""``tmkit validate`` and ``tmkit cat``, run as the installed command."""

import json
import os
import shutil
import subprocess

import pytest

TMKIT = shutil.which("tmkit")
GOOD = "# demo\na PICK-UP a\nm j1 j2\np 0 1.5\np 2. -1e-3\nr a hand\n"


def run(*args, stdin=None):
    assert TMKIT, "tmkit is not on PATH: source env.sh"
    return subprocess.run([TMKIT, *args], input=stdin, capture_output=True, text=True, env=os.environ)


@pytest.fixture
def files(tmp_path):
    good = tmp_path / "good.tmp"
    good.write_text(GOOD)
    bad = tmp_path / "bad.tmp"
    bad.write_text("a x\nm j1 j1\np 1 2\np nan 1\nq\n")
    return good, bad


def test_validate_summarises_each_file(files):
    good, _ = files
    r = run("validate", str(good), str(good))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines == [f"{good}: ok: 3 ops, 1 actions, 1 motion plans, 2 waypoints, 1 reparents"] * 2


def test_validate_reports_every_error_with_location(files):
    good, bad = files
    r = run("validate", str(good), str(bad))
    assert r.returncode == 1
    assert r.stdout.startswith(f"{good}: ok")
    errs = r.stderr.splitlines()
    assert errs[0] == f"{bad}:2:6: error: variable 'j1' named twice in motion plan 'm'"
    assert errs[1] == f"{bad}:4:3: error: non-finite number 'nan'; waypoints must be finite"
    assert errs[2].startswith(f"{bad}:5:1: error: unknown statement 'q'")
    assert len(errs) == 3


def test_validate_missing_file(tmp_path):
    r = run("validate", str(tmp_path / "nope.tmp"))
    assert r.returncode == 1 and "nope.tmp: error:" in r.stderr


def test_cat_canonical_and_json(files):
    good, bad = files
    r = run("cat", str(good))
    assert r.returncode == 0
    assert r.stdout == "a PICK-UP a\nm j1 j2\np 0.0 1.5\np 2.0 -0.001\nr a hand\n"
    r = run("cat", "--json", str(good))
    assert json.loads(r.stdout) == {
        "ops": [
            {"type": "action", "action": "PICK-UP a"},
            {"type": "motion_plan", "variables": ["j1", "j2"], "waypoints": [[0.0, 1.5], [2.0, -0.001]]},
            {"type": "reparent", "frame": "a", "new_parent": "hand"},
        ]
    }
    r = run("cat", "-", stdin=GOOD)
    assert r.stdout.startswith("a PICK-UP a\n")
    r = run("cat", str(bad))
    assert r.returncode == 1 and r.stdout == "" and f"{bad}:2:6: error:" in r.stderr


def test_bench_planfile_json_small():
    r = run("bench", "planfile", "--json", "--waypoints", "2000", "--repeat", "1")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["waypoints"] == 2000 and res["parse_mb_per_s"] > 0 and res["write_mb_per_s"] > 0
