"""Benchmark: what the live view costs the executor at 1 kHz, and whether it keeps up.

``python -m tmkit_executor.bench.view [--rate 1000] [--browser]`` streams the
stored Sussman plan with ``tmkit replay`` (the executor's streaming, in its own
process) at ``--rate``:

1. alone (the baseline, measured in the same run);
2. with ``tmkit view`` (live, its own process) subscribed;
3. with ``--browser``: also a headless Chromium drawing the page.

For each run: the replay process's CPU time (user + system, from ``wait4``)
over the stream's wall time, the difference to the baseline; the view
process's CPU and how many states it received and drew.  Prints a table or
JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

PLAN = Path(__file__).resolve().parents[2] / "test" / "data" / "sussman_planned.tmp"


def _cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _replay(plan: Path, rate: float, env: dict, wait: int) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "tmkit_cli",
        "replay",
        str(plan),
        "--scene",
        "panda_blocks",
        "--rate",
        str(rate),
        "--wait-subscribers",
        str(wait),
        "--wait-timeout",
        "30",
    ]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out_lines: list[str] = []
    t = threading.Thread(target=lambda: out_lines.extend(p.stdout), daemon=True)  # type: ignore[arg-type]
    t.start()
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    t.join()
    err = p.stderr.read() if p.stderr else ""
    out = "".join(out_lines)
    if p.returncode != 0:
        raise RuntimeError(f"replay failed ({p.returncode}):\n{out}\n{err}")
    m = re.search(r"(\d+) states streamed at .* in ([\d.]+) s\)", out)
    if not m:
        raise RuntimeError(f"unexpected replay output:\n{out}")
    late = re.search(r"(\d+) late ticks", out)
    return {
        "states": int(m.group(1)),
        "stream_s": float(m.group(2)),
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "late_ticks": int(late.group(1)) if late else -1,
    }


def _start_view(env: dict, port: int) -> tuple[subprocess.Popen, str]:
    p = subprocess.Popen(
        [sys.executable, "-m", "tmkit_cli", "view", "--scene", "panda_blocks", "--port", str(port)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    assert p.stdout is not None
    for line in p.stdout:
        if line.startswith("tmkit view: http"):
            threading.Thread(target=lambda: [None for _ in p.stdout], daemon=True).start()  # type: ignore[union-attr]
            return p, line.split()[2]
    raise RuntimeError(f"the view did not start: {p.stderr.read() if p.stderr else ''}")


def _stop_view(p: subprocess.Popen) -> dict:
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    m = re.search(r"(\d+) received, (\d+) drawn in (\d+) frames; .* mean ([\d.]+) ms, max ([\d.]+) ms", err or "")
    if not m:
        raise RuntimeError(f"no statistics from the view:\n{err}")
    return {
        "received": int(m.group(1)),
        "drawn": int(m.group(2)),
        "frames": int(m.group(3)),
        "age_mean_ms": float(m.group(4)),
        "age_max_ms": float(m.group(5)),
    }


def run(rate: float = 1000.0, browser: bool = False, port: int = 8131, repeat: int = 1) -> list[dict]:
    """``repeat`` rounds of every kind of run (interleaved); the row of each kind is the median round."""
    kinds = ["executor alone", "executor + view"] + (["executor + view + headless Chromium"] if browser else [])
    rounds = [_round(rate, kinds, port) for _ in range(repeat)]
    rows = []
    for i in range(len(kinds)):
        runs = sorted((r[i] for r in rounds), key=lambda r: r["added_cpu_pct"])
        row = dict(runs[len(runs) // 2])
        row["added_cpu_pct_all"] = [round(r["added_cpu_pct"], 2) for r in runs]
        rows.append(row)
    return rows


def _round(rate: float, kinds: list[str], port: int) -> list[dict]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    rows = []
    base = _replay(PLAN, rate, env, wait=0)
    rows.append({"run": kinds[0], **base})
    for kind in kinds[1:]:
        view, url = _start_view(env, port)
        b = None
        try:
            if "Chromium" in kind:
                from ..view.browser import Browser

                b = Browser(1000, 700)
                b.navigate(url)
                b.wait_for("document.body.innerText.includes('/joint_states')", 60)
            v0 = _cpu_s(view.pid)
            t0 = time.monotonic()
            r = _replay(PLAN, rate, env, wait=1)
            view_cpu = _cpu_s(view.pid) - v0
            wall = time.monotonic() - t0
        finally:
            if b is not None:
                b.close()
            stats = _stop_view(view)
        rows.append({"run": kind, **r, "view_cpu_pct": 100 * view_cpu / wall, **stats})
    for row in rows:
        row["cpu_pct_of_stream"] = 100 * row["cpu_s"] / row["stream_s"]
        row["added_cpu_pct"] = 100 * (row["cpu_s"] - base["cpu_s"]) / row["stream_s"]
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--browser", action="store_true", help="also a run with headless Chromium drawing the page")
    ap.add_argument("--repeat", type=int, default=1, help="rounds; each row is the median round")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows = run(a.rate, a.browser, repeat=a.repeat)
    if a.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(
        f"{'run':40} {'states':>7} {'stream s':>8} {'late':>5} {'exec CPU':>9} {'added':>7} "
        f"{'view CPU':>9} {'drawn':>6} {'age mean':>9} {'age max':>8}"
    )
    for r in rows:
        print(
            f"{r['run']:40} {r['states']:7d} {r['stream_s']:8.2f} {r['late_ticks']:5d} {r['cpu_pct_of_stream']:8.1f}% "
            f"{r['added_cpu_pct']:6.1f}% "
            + (
                f"{r['view_cpu_pct']:8.1f}% {r['drawn']:6d} {r['age_mean_ms']:6.1f} ms {r['age_max_ms']:5.1f} ms"
                if "drawn" in r
                else ""
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
