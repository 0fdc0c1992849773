"""``tmkit bench sim``: the Sussman plan on the MuJoCo robot at several speed scales, through the
controller's topic and its FollowJointTrajectory action.

Each speed scale and interface is one ``tmkit demo --sim --json --no-pictures`` run (planner, sim,
executor in controller mode, monitor, recorder, each a process): the tracking error
(max and RMS per joint) against the timed plan, the final object pose errors, the sim's
real-time factor and the CPU seconds of each process.  Wall-clock numbers depend on the
machine's load; the run says so by printing the load average.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

__all__ = ["run"]


def _one(speed_scale: float, out_dir: str, timeout: float, interface: str = "auto") -> dict:
    cmd = [
        sys.executable,
        "-m",
        "tmkit_cli",
        "demo",
        "--sim",
        "--json",
        "--no-pictures",
        "--speed-scale",
        str(speed_scale),
        "--controller-interface",
        interface,
        "--out-dir",
        os.path.join(out_dir, f"{interface}_speed_{speed_scale:g}"),
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    lines = p.stdout.strip().splitlines()
    try:
        return json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        return {"success": False, "message": f"no JSON from the demo (exit {p.returncode}): {p.stderr[-500:]}"}


def run(
    speed_scales: tuple[float, ...] = (1.0, 0.5),
    out_dir: str = "out/bench_sim",
    timeout: float = 1200.0,
    interfaces: tuple[str, ...] = ("topic", "action"),
) -> dict:
    rows = []
    joints = []
    for interface, s in ((i, s) for i in interfaces for s in speed_scales):
        r = _one(s, out_dir, timeout, interface)
        tr = r.get("tracking", {})
        row = {
            "controller_interface": r.get("controller_interface", interface),
            "speed_scale": s,
            "success": r.get("success"),
            "plan_duration_s": r.get("plan_duration_s"),
            "tracking_max_rad": r.get("tracking_error_max_rad"),
            "objects_max_error_mm": 1000 * r["objects_max_error_m"] if "objects_max_error_m" in r else None,
            "objects_max_tilt_deg": r.get("objects_max_tilt_deg"),
            "sim_real_time_factor": r.get("sim_real_time_factor"),
            **{f"cpu_s_{k}": v for k, v in (r.get("cpu_s") or {}).items()},
            "message": r.get("message", ""),
        }
        rows.append(row)
        for j, mx in tr.get("max_rad", {}).items():
            joints.append(
                {"interface": interface, "speed_scale": s, "joint": j, "max_rad": mx, "rms_rad": tr["rms_rad"][j]}
            )
        for name, e in (r.get("objects") or {}).items():
            row[f"{name}_mm"] = 1000 * e["position_error_m"]
    return {"load_average": os.getloadavg()[0], "runs": rows, "joints": joints}
