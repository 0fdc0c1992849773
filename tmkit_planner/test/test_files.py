"""Bounded reads: only regular files within their size limit are read, and never block."""

from __future__ import annotations

import os

import pytest

from tmkit_planner import files, task


def test_a_regular_file_is_read(tmp_path):
    p = tmp_path / "d.pddl"
    p.write_text("(define (domain x))\n", encoding="utf-8")
    assert files.read_text(p, "PDDL domain") == "(define (domain x))\n"


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "domain.fifo"
    os.mkfifo(fifo)  # no writer: a blocking open would wait forever
    with pytest.raises(files.FileRefused, match="not a regular file") as info:
        files.read_text(fifo, "PDDL domain")
    assert info.value.path == str(fifo)


@pytest.mark.parametrize("kind", ["PDDL domain", "PDDL problem", "start world", "plan file", "scene"])
def test_a_device_is_refused_before_reading(kind):
    with pytest.raises(files.FileRefused, match=f"not a regular file \\(a {kind} must be one"):
        files.read_bytes("/dev/zero", kind)


def test_a_directory_is_refused(tmp_path):
    with pytest.raises(files.FileRefused, match="a directory"):
        files.read_text(tmp_path, "PDDL domain")


def test_a_file_over_its_limit_is_refused_before_reading(tmp_path):
    big = tmp_path / "big.pddl"
    big.write_bytes(b";" * (2 * 1024 * 1024 + 1))  # 2 MB+, the PDDL limit is 1 MiB
    with pytest.raises(files.FileRefused, match=f"larger than the maximum of {files.MAX_PDDL_BYTES} bytes"):
        files.read_text(big, "PDDL domain")
    assert files.LIMITS["PDDL domain"] == files.MAX_PDDL_BYTES < big.stat().st_size


def test_an_explicit_limit_wins(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"x" * 11)
    assert files.read_bytes(p, limit=11) == b"x" * 11
    with pytest.raises(files.FileRefused, match="maximum of 10 bytes"):
        files.read_bytes(p, limit=10)


def test_bytes_that_are_not_utf8_are_located(tmp_path):
    p = tmp_path / "bin.pddl"
    p.write_bytes(b"(define\n  (dom\xffain x))\n")
    with pytest.raises(files.FileRefused) as info:
        files.read_text(p, "PDDL domain")
    e = info.value
    assert (e.line, e.column) == (2, 7) and str(e).startswith(f"{p}:2:7: not UTF-8 text")


def test_a_missing_file_is_oserror_or_refused(tmp_path):
    with pytest.raises(FileNotFoundError):
        files.read_bytes(tmp_path / "nope")
    with pytest.raises(files.FileRefused, match="cannot read the PDDL problem: No such file"):
        files.read_input(tmp_path / "nope", "PDDL problem")


def test_domain_files_go_through_the_bounds(tmp_path):
    fifo = tmp_path / "d.fifo"
    os.mkfifo(fifo)
    with pytest.raises(task.TaskError, match="not a regular file"):
        task.load_domain_file(str(fifo))
    with pytest.raises(task.TaskError, match="not a regular file"):
        task.read_domain_file("/dev/zero")


def test_a_bag_holding_a_fifo_or_a_device_is_refused(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(b"")
    files.check_bag(bag)  # regular files only: fine
    os.mkfifo(bag / "metadata.yaml")
    with pytest.raises(files.FileRefused, match=r"metadata\.yaml: not a regular file"):
        files.check_bag(bag)
    with pytest.raises(files.FileRefused, match="not a regular file or directory"):
        files.check_bag("/dev/zero")
    big = tmp_path / "big"
    big.mkdir()
    with open(big / "metadata.yaml", "wb") as f:
        f.truncate(files.MAX_BAG_METADATA_BYTES + 1)  # sparse: no disk used
    with pytest.raises(files.FileRefused, match="larger than the maximum"):
        files.check_bag(big)


def test_a_urdf_is_read_with_its_root(tmp_path):
    p = tmp_path / "r.urdf"
    p.write_text('<?xml version="1.0"?>\n<robot name="r">\n  <link name="base"/>\n</robot>\n')
    text, root = files.read_urdf(p)
    assert text.startswith("<?xml") and root.tag == "robot" and root.get("name") == "r"
    assert [el.get("name") for el in root.findall("link")] == ["base"]


def test_a_broken_urdf_is_located(tmp_path):
    p = tmp_path / "r.urdf"
    p.write_text('<robot name="r">\n  <link name="base">\n</robot>\n')
    with pytest.raises(files.FileRefused, match=r"shown\.urdf:3:3: not a readable URDF: mismatched tag") as e:
        files.read_urdf(p, "shown.urdf")
    assert (e.value.line, e.value.column) == (3, 3)
    q = tmp_path / "s.urdf"
    q.write_text("<sdf/>")
    with pytest.raises(files.FileRefused, match=r"root element is <sdf>, not <robot>"):
        files.read_urdf(q)


def test_a_urdf_that_is_not_a_file_is_refused(tmp_path):
    fifo = tmp_path / "fifo.urdf"
    os.mkfifo(fifo)
    with pytest.raises(files.FileRefused, match="not a regular file"):
        files.read_urdf(fifo)
    with pytest.raises(files.FileRefused, match="cannot read the URDF"):
        files.read_urdf(tmp_path / "missing.urdf")
