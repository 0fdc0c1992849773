"""``tmkit validate`` and ``tmkit cat``, run as the installed command."""

import json
import os
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.system  # every test here runs the tmkit command as a process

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


def test_validate_counts_a_start_header_apart(tmp_path):
    q0 = tmp_path / "q0.tmp"
    q0.write_text("m a b\np 1 2\n")
    plan = tmp_path / "plan.tmp"
    plan.write_text("m a b\np 1 2\na PICK-UP a\nm a b\np 1 2\np 2 2\n")
    r = run("validate", str(q0), str(plan))
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [
        f"{q0}: ok: a start configuration: 1 motion plan of 1 waypoint, 2 variables; no ops after it",
        f"{plan}: ok: 2 ops, 1 actions, 1 motion plans, 2 waypoints, 0 reparents, "
        "after a start header (1 motion plan of 1 waypoint, 2 variables)",
    ]


def test_validate_reports_every_error_with_location(files):
    good, bad = files
    r = run("validate", str(good), str(bad))
    assert r.returncode == 1
    assert r.stdout.startswith(f"{good}: ok")
    errs = r.stderr.splitlines()
    assert errs[0] == f"{bad}:2:6: error: variable 'j1' named twice in motion plan 'm'"
    assert errs[1] == f"{bad}:4:3: error: malformed number 'nan'"
    assert errs[2].startswith(f"{bad}:5:1: error: unknown statement 'q'")
    assert len(errs) == 3


def test_validate_missing_file(tmp_path):
    r = run("validate", str(tmp_path / "nope.tmp"))
    assert r.returncode == 1 and "nope.tmp: error:" in r.stderr


@pytest.mark.parametrize(
    "data,where",
    [
        (b"a a\ra\n", ":1:4: error: carriage return"),
        (b"r a\xc2\xa0b c\n", ":1:4: error: character U+00A0"),
        (b"a ok\na \xff\n", ":2:3: error: file is not UTF-8"),
        (b"# c\ra x\r", ":1:4: error: carriage return"),
    ],
)
def test_validate_bad_bytes_are_located_errors_not_tracebacks(tmp_path, data, where):
    path = tmp_path / "odd.tmp"
    path.write_bytes(data)
    r = run("validate", str(path))
    assert r.returncode == 1
    assert r.stderr.startswith(f"{path}{where}"), r.stderr
    assert "Traceback" not in r.stderr


def test_validate_refuses_devices_and_fifos(tmp_path):
    r = run("validate", "/dev/zero")
    assert r.returncode == 1 and r.stderr.startswith("/dev/zero:1:1: error: not a regular file")
    fifo = tmp_path / "p.fifo"
    os.mkfifo(fifo)
    r = subprocess.run([TMKIT, "validate", str(fifo)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "not a regular file" in r.stderr


def test_validate_stdin_that_is_not_utf8():
    r = subprocess.run([TMKIT, "validate", "-"], input=b"a \xff\n", capture_output=True)
    assert r.returncode == 1 and r.stderr.decode().startswith("<stdin>:1:3: error: file is not UTF-8")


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
    # pyarrow's CSV reader on the same numbers, in the same run (a pinned benchmark dependency)
    assert res["parse_vs_pyarrow"] > 0 and res["baseline_pyarrow_csv_mb_per_s"] > 0
