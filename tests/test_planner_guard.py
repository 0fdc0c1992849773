"""System test: a planner node started with `allowed_roots` refuses requests that name
other files or exceed the bounds, over real DDS, and keeps serving."""

from __future__ import annotations

import shutil
import subprocess
from importlib import resources

import pytest
from sysproc import start_planner, stop_proc

pytestmark = pytest.mark.system

TMKIT = shutil.which("tmkit")
REFUSED = "this file is outside the directories the planner may read (parameter 'allowed_roots')"


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    root = tmp_path_factory.mktemp("allowed")
    panda = (resources.files("tmkit_planner") / "scenes" / "panda_blocks.yaml").read_text()
    (root / "mine.yaml").write_text(panda)
    outside = tmp_path_factory.mktemp("outside")
    (outside / "theirs.yaml").write_text(panda)
    proc = start_planner("-p", "scene:=panda_blocks", "-p", f"allowed_roots:={root}")
    yield root, outside
    stop_proc(proc)


def request(*args):
    return subprocess.run([TMKIT, "request", "--wait", "30", *args], capture_output=True, text=True, timeout=300)


def test_files_outside_the_roots_are_refused_alike(planner):
    _root, outside = planner
    answers = []
    for scene in (outside / "theirs.yaml", outside / "missing.yaml", "/etc/passwd"):
        r = request("--goal", "(on block_c block_b)", "--scene", str(scene))
        assert r.returncode == 1
        answers.append(r.stderr.splitlines()[-1].replace(str(scene), "S"))  # the answer, not progress lines
    assert len(set(answers)) == 1 and REFUSED in answers[0]
    r = request("--goal", "(on block_c block_b)", "--domain", "/etc/passwd")
    assert r.returncode == 1 and f"domain: {REFUSED}" in r.stderr and "Token" not in r.stderr


def test_bounds_are_refused_by_field(planner):
    for args, field in [(["--timeout", "inf"], "timeout"), (["--timeout", "1e18"], "timeout")]:
        r = request("--goal", "(on block_c block_b)", *args)
        assert r.returncode == 1 and f"error: {field}: " in r.stderr, r.stderr
    r = request("--goal", "(and " * 300 + "(on block_c block_b)" + ")" * 300)
    assert r.returncode == 1 and "goal: nests parentheses 301 deep" in r.stderr


def test_a_scene_under_the_roots_is_served(planner, tmp_path):
    root, _ = planner
    out = tmp_path / "p.tmp"
    r = request("--goal", "(on block_c block_b)", "--scene", str(root / "mine.yaml"), "-o", str(out))
    assert r.returncode == 0, r.stderr
    from tmkit_planner import planfile

    assert [a.text.split()[0] for a in planfile.parse_file(out).actions][-1] == "STACK"
