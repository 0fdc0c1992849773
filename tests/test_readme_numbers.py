"""The README's numbers come from runs and from the code (scripts/readme_numbers.py), never
typed: every duration its prose states is marked with its source, the code's defaults and the
Quickstart's streaming time are what the README says, and an update rewrites only marked
numbers."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
_spec = importlib.util.spec_from_file_location("readme_numbers", ROOT / "scripts" / "readme_numbers.py")
numbers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(numbers)  # type: ignore[union-attr]

#: A duration or rate in prose: 56 s, 0.5 s, 3 min, 250 Hz.
_DURATION = re.compile(r"\b\d+(?:\.\d+)?\s?(?:s|min|ms|Hz)\b")
#: Keys and where their values come from (scripts/readme_numbers.py).
KEYS = {
    "colcon",
    "setup_noop_s",
    "quickstart_s",
    "load",
    "stream_s",
    "demo_s",
    "live_s",
    "client_wait_s",
    "rate_hz",
    "stop_s",
    "flush_s",
}


def _prose(text: str) -> str:
    """``text`` without code blocks, marked numbers and inline code."""
    lines, inside = [], False
    for line in text.splitlines():
        if line.startswith("```"):
            inside = not inside
        elif not inside:
            lines.append(line)
    out = numbers.MARK.sub("", "\n".join(lines))
    return re.sub(r"`[^`]*`", "", out)


def test_every_duration_in_the_prose_is_marked_with_its_source():
    text = README.read_text()
    unmarked = [m.group(0) for m in _DURATION.finditer(_prose(text))]
    assert not unmarked, (
        f"README.md states durations no run gave (mark them, see scripts/readme_numbers.py): {unmarked}"
    )
    assert set(numbers.marked(text)) == KEYS


def test_the_parser_finds_unmarked_durations():
    assert [m.group(0) for m in _DURATION.finditer(_prose("took 56 s\n```\nsleep 3 s\n```\n`-d 2 s` at 250 Hz"))] == [
        "56 s",
        "250 Hz",
    ]


def test_the_code_s_defaults_are_what_the_readme_says():
    got = numbers.marked(README.read_text())
    for key, value in numbers.code_defaults().items():
        assert got[key] == [value], f"README.md says {key} {got[key]}, the code {value}"


def test_an_update_rewrites_only_marked_numbers():
    text = "a <!-- n:stream_s -->14 s<!-- /n --> b 14 s <!-- n:demo_s -->80 s<!-- /n -->"
    assert numbers.update(text, {"stream_s": "15.7 s"}) == (
        "a <!-- n:stream_s -->15.7 s<!-- /n --> b 14 s <!-- n:demo_s -->80 s<!-- /n -->"
    )
    assert [numbers.seconds(v) for v in (0.42, 15.74, 56.4, 182.0)] == ["0.4 s", "15.7 s", "56 s", "3 min"]


@pytest.mark.system  # runs tmkit plan
def test_the_quickstart_plan_streams_as_long_as_the_readme_says(tmp_path):
    # the README plans it with a fixed seed, bounded by work: the same plan on any machine
    plan = tmp_path / "sussman.tmp"
    numbers.quickstart_plan(plan)
    assert numbers.marked(README.read_text())["stream_s"] == [numbers.stream_seconds(plan)]
    text = README.read_text()
    assert f"--seed {numbers.SEED} --deterministic" in text and numbers.GOAL in text
