"""Malformed scene files are SceneErrors naming file and key, exit status 2 from the CLI (issue 14)."""

from __future__ import annotations

import os
import shutil
import subprocess
from importlib import resources

import pytest

from tmkit_planner import scene as sc

PANDA = (resources.files("tmkit_planner") / "scenes" / "panda_blocks.yaml").read_text()
HUGE = "1" + "0" * 5000


@pytest.mark.parametrize(
    "text,where",
    [
        (PANDA.replace("size: [2.0, 2.0, 0.02]", f"size: [{HUGE}, 2.0, 0.02]", 1), "integer too large"),
        (PANDA.replace("size: [2.0, 2.0, 0.02]", f"size: [1{'0' * 400}, 2.0, 0.02]", 1), "frames[0].geometry.size"),
        (PANDA + "\ncontact_tolerance: " + "1" + "0" * 400 + "\n", "contact_tolerance"),
        (PANDA + "\nextra: " + "[" * 200 + "]" * 200 + "\n", "nesting deeper than 32"),
        (PANDA + "\nname: twice\n", "duplicate key 'name'"),
        (PANDA + "\n? [a, b]\n: 1\n", "a list cannot be a mapping key"),
        (PANDA + "\n{x: 1}: 2\n", "a mapping cannot be a mapping key"),
        (PANDA.replace("robot:", "robot:\n  [urdf]: 1", 1), "a list cannot be a mapping key"),
    ],
)
def test_malformed_scene_text_is_a_scene_error(tmp_path, text, where):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(sc.SceneError) as info:
        sc.parse_scene_file(path)
    assert str(info.value).startswith(f"{path}: ") and where in str(info.value)
    assert len(str(info.value)) < 400  # a bounded message, whatever the value
    with pytest.raises(sc.SceneError):
        sc.parse_scene_text(text, "<request scene>")


def test_scene_files_are_bounded_and_regular(tmp_path, monkeypatch):
    with pytest.raises(sc.SceneError, match="not a regular file"):
        sc.parse_scene_file("/dev/zero")
    fifo = tmp_path / "s.fifo"
    os.mkfifo(fifo)
    with pytest.raises(sc.SceneError, match="not a regular file"):
        sc.parse_scene_file(fifo)
    big = tmp_path / "big.yaml"
    big.write_text(PANDA)
    monkeypatch.setattr(sc.yamlio, "MAX_SCENE_BYTES", 100)
    with pytest.raises(sc.SceneError, match="more than the maximum of 100"):
        sc.parse_scene_file(big)


@pytest.mark.system  # runs the tmkit command as a process
def test_the_cli_exits_2_on_a_huge_integer(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(PANDA.replace("size: [2.0, 2.0, 0.02]", f"size: [{HUGE}, 2.0, 0.02]", 1))
    plan = tmp_path / "p.tmp"
    plan.write_text("a X\n")
    r = subprocess.run(
        [shutil.which("tmkit"), "check", str(plan), "--scene", str(path)],
        capture_output=True,
        text=True,
        env=os.environ,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith(f"error: {path}: invalid YAML: line ") and "Traceback" not in r.stderr


def test_a_list_as_a_mapping_key_is_located(tmp_path):
    path = tmp_path / "key.yaml"
    path.write_text("name: x\n? [a, b]\n: 1\n")
    with pytest.raises(sc.SceneError, match=r"line 2, column 3: a list cannot be a mapping key"):
        sc.parse_scene_file(path)


@pytest.mark.system
def test_a_list_as_a_mapping_key_is_one_line_from_the_cli(tmp_path):
    path = tmp_path / "key.yaml"
    path.write_text("name: x\n? [a, b]\n: 1\n")
    plan = tmp_path / "p.tmp"
    plan.write_text("a X\n")
    r = subprocess.run(
        [shutil.which("tmkit"), "check", str(plan), "--scene", str(path)], capture_output=True, text=True
    )
    assert r.returncode == 2 and "a list cannot be a mapping key" in r.stderr and "Traceback" not in r.stderr
