"""The README's numbers, from runs and from the code, never typed by hand.

Every duration the README's prose states is written between markers,
``<!-- n:KEY -->15.7 s<!-- /n -->`` (invisible once rendered), and comes from one source:

* ``stream_s``: how long the Quickstart's plan streams, from its schedule (the plan is
  planned with a fixed seed, bounded by work, so it is the same plan on any machine);
* ``rate_hz``, ``client_wait_s``, ``flush_s``, ``stop_s``: the code's defaults (the
  executor's rate, a client's wait for its server, the recorder's flush period, the
  nodes' exit deadline, rounded up);
* ``colcon``: the last colcon build of ``ros_ws`` (its log's summary line);
* ``setup_noop_s``: a ``make setup`` with nothing to do, timed here;
* ``quickstart_s``, ``demo_s``, ``live_s``, ``load``: the README's own run, as ``tests/test_readme.py``
  records it in ``out/readme_timings.json`` (the block's seconds; the machine's load
  average while the blocks ran).

    python scripts/readme_numbers.py update [--plan PLAN]   # rewrite the marked numbers
    python scripts/readme_numbers.py show                   # print the marked numbers

``make figures`` runs ``update`` with the plan it draws.  ``tests/test_readme_numbers.py``
checks that every duration in the prose is marked, that the code's defaults and the
stream's duration are what the README says.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TIMINGS = ROOT / "out" / "readme_timings.json"
SCENE = "panda_blocks"
#: The Quickstart's goal and the plan's fixed seed (the README plans it with --seed 0 --deterministic).
GOAL = "(and (on block_a block_b) (on block_b block_c))"
SEED = 0
MARK = re.compile(r"<!-- n:(?P<key>[a-z_]+) -->(?P<value>.*?)<!-- /n -->")


def marked(text: str) -> dict[str, list[str]]:
    """``{key: [value, ...]}`` of the marked numbers of ``text``, in order."""
    out: dict[str, list[str]] = {}
    for m in MARK.finditer(text):
        out.setdefault(m.group("key"), []).append(m.group("value"))
    return out


def seconds(value: float) -> str:
    """A duration as the README writes it: 0.4 s, 15.7 s, 56 s, 3 min."""
    if value >= 150:
        return f"{round(value / 60)} min"
    if value >= 20:
        return f"{round(value)} s"
    return f"{value:.1f} s"


def code_defaults() -> dict[str, str]:
    """The numbers the README quotes from the code's defaults."""
    from tmkit_cli.request_cmd import request
    from tmkit_executor.ros.recorder_node import RecorderConfig
    from tmkit_executor.stream.schedule import DEFAULT_RATE
    from tmkit_ros.nodeutil import EXIT_DEADLINE

    wait = next(p.default for p in request.params if p.name == "wait")
    return {
        "rate_hz": f"{DEFAULT_RATE:g} Hz",
        "client_wait_s": f"{float(wait):g} s",
        "flush_s": f"{RecorderConfig.flush_period:g} s",
        "stop_s": f"{math.ceil(EXIT_DEADLINE):g} s",
    }


def quickstart_plan(path: Path) -> None:
    """Plan the Quickstart's goal as the README does (fixed seed, bounded by work) into ``path``."""
    subprocess.run(
        ["tmkit", "plan", "--scene", SCENE, "--goal", GOAL, "--seed", str(SEED), "--deterministic", "-o", str(path)],
        check=True,
        capture_output=True,
        text=True,
    )


def stream_seconds(plan_path: Path) -> str:
    """How long ``plan_path`` streams at the executor's rate (its schedule's duration)."""
    from tmkit_executor.stream import build_schedule
    from tmkit_planner import planfile
    from tmkit_planner.scene import load_scene

    schedule = build_schedule(load_scene(SCENE), planfile.parse_file(plan_path))
    return f"{schedule.duration:.1f} s"


def colcon_build() -> str | None:
    """The duration of the last colcon build of ros_ws (its summary line), or None."""
    log = ROOT / "ros_ws" / "log" / "last_build.txt"
    if not log.is_file():
        return None
    m = re.search(r"Summary: \d+ packages? finished \[(?:(\d+)min )?([\d.]+)s\]", log.read_text())
    if not m:
        return None
    return seconds(60 * int(m.group(1) or 0) + float(m.group(2)))


def setup_noop() -> str:
    """A ``make setup`` with nothing to do: the median of 3 runs."""
    took = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run(["bash", "scripts/setup.sh"], cwd=ROOT, check=True, capture_output=True)
        took.append(time.perf_counter() - t0)
    return seconds(sorted(took)[1])


def readme_run() -> dict[str, str]:
    """The README's own run (tests/test_readme.py): the Quickstart's, the demo's and the live
    block's seconds, the load."""
    if not TIMINGS.is_file():
        return {}
    t = json.loads(TIMINGS.read_text())
    out = {"quickstart_s": seconds(t["quickstart_s"]), "demo_s": seconds(t["demo_s"])}
    if "live_s" in t:
        out["live_s"] = seconds(t["live_s"])
    lo, hi = t["load"]
    out["load"] = f"{math.floor(lo)}-{math.ceil(hi)}" if math.ceil(hi) > math.floor(lo) else f"{round(hi)}"
    return out


def update(text: str, values: dict[str, str]) -> str:
    """``text`` with each marked number whose key is in ``values`` replaced."""

    def sub(m: re.Match) -> str:
        key = m.group("key")
        return f"<!-- n:{key} -->{values.get(key, m.group('value'))}<!-- /n -->"

    return MARK.sub(sub, text)


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("update", "show"):
        print(__doc__.split("\n\n")[-2], file=sys.stderr)
        return 2
    if argv[0] == "show":
        for key, values in marked(README.read_text()).items():
            print(f"{key}: {', '.join(values)}")
        return 0
    values: dict[str, str] = dict(code_defaults())
    sources: list[tuple[str, Callable[[], dict[str, str]]]] = [
        ("the README's run (out/readme_timings.json)", readme_run),
        ("colcon's log", lambda: {"colcon": v} if (v := colcon_build()) else {}),
        ("make setup", lambda: {"setup_noop_s": setup_noop()}),
    ]
    plan = Path(argv[argv.index("--plan") + 1]) if "--plan" in argv else None
    if plan is None:
        import tempfile

        plan = Path(tempfile.mkdtemp(prefix="tmkit_numbers_")) / "sussman.tmp"
        quickstart_plan(plan)
    values["stream_s"] = stream_seconds(plan)
    for what, source in sources:
        got = source()
        if not got:
            print(f"readme_numbers: nothing from {what}; its numbers stay as they are", file=sys.stderr)
        values.update(got)
    text = README.read_text()
    new = update(text, values)
    if new != text:
        README.write_text(new)
    for key, vals in marked(new).items():
        print(f"{key}: {', '.join(vals)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
