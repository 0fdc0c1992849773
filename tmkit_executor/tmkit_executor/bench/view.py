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

``--clients N`` measures viewers instead: ``tmkit view`` playing the stored plan
(its own process), N viewers (:class:`~.viewclient.ViewClient`, a real websocket
client) connecting, getting their panel, scrubbing their own timeline and
disconnecting one after another; the view's RSS after a warm-up, after the
cycles and after the last disconnect settled, and whether one viewer more than
``--max-clients`` is refused.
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


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return int(re.search(r"VmRSS:\s+(\d+)", f.read()).group(1)) / 1024  # type: ignore[union-attr]


def run_clients(cycles: int = 250, port: int = 8132, max_clients: int = 4, warmup: int = 10) -> dict:
    """Viewers connecting and disconnecting ``cycles`` times; the view's RSS (MB) along the way."""
    from .viewclient import ViewClient

    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    cmd = [sys.executable, "-m", "tmkit_cli", "view", str(PLAN), "--scene", "panda_blocks", "--port", str(port)]
    p = subprocess.Popen(
        [*cmd, "--max-clients", str(max_clients), "--loop"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        assert p.stdout is not None
        url = ""
        for line in p.stdout:
            if line.startswith("tmkit view: http"):
                url = line.split()[2]
                break
        if not url:
            raise RuntimeError("the view did not start")
        threading.Thread(target=lambda: [None for _ in p.stdout], daemon=True).start()  # type: ignore[union-attr]

        def one(k: int) -> None:
            with ViewClient(url) as c:
                c.wait_for(lambda v: v.element("Time (s)") is not None, 60, "the viewer's panel")
                c.set("Time (s)", float(k % 10 + 1))  # this viewer scrubs its own timeline (its own robot nodes)

        for k in range(warmup):
            one(k)
        start = _rss_mb(p.pid)
        t0 = time.monotonic()
        for k in range(cycles):
            one(k)
        wall = time.monotonic() - t0
        after = _rss_mb(p.pid)
        time.sleep(2.0)  # the last disconnect's teardown
        settled = _rss_mb(p.pid)
        # one viewer more than the most: refused politely
        held = [ViewClient(url) for _ in range(max_clients)]
        for c in held:
            c.wait_for(lambda v: v.element("Time (s)") is not None, 60, "a viewer's panel")
        extra = ViewClient(url)
        code = extra.wait_closed(30)
        extra.close()
        for c in held:
            c.close()
        return {
            "cycles": cycles,
            "warmup": warmup,
            "rss_start_mb": start,
            "rss_after_mb": after,
            "rss_settled_mb": settled,
            "growth_mb": settled - start,
            "cycles_per_s": cycles / wall,
            "max_clients": max_clients,
            "extra_client_close_code": code,
        }
    finally:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--browser", action="store_true", help="also a run with headless Chromium drawing the page")
    ap.add_argument("--repeat", type=int, default=1, help="rounds; each row is the median round")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--clients", type=int, default=0, help="measure N viewer connect/disconnect cycles instead")
    a = ap.parse_args(argv)
    if a.clients:
        r = run_clients(a.clients)
        if a.json:
            print(json.dumps(r, indent=1))
            return 0
        print(
            f"{'viewer cycles':>13} {'RSS start':>10} {'after':>8} {'settled':>8} {'growth':>8} {'cycles/s':>9} "
            f"{'max viewers':>11} {'one more':>9}"
        )
        print(
            f"{r['cycles']:13d} {r['rss_start_mb']:7.0f} MB {r['rss_after_mb']:5.0f} MB {r['rss_settled_mb']:5.0f} MB "
            f"{r['growth_mb']:+5.0f} MB {r['cycles_per_s']:9.2f} {r['max_clients']:11d} "
            f"{'closed ' + str(r['extra_client_close_code']):>9}"
        )
        return 0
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
