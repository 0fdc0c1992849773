"""The main job end to end: every node in its own process, real DDS, a real bag, real pictures."""

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from tmkit_executor.bag import bag_info, read_messages
from tmkit_planner import planfile

pytestmark = pytest.mark.system


def test_demo_plans_executes_records_and_draws(tmp_path):
    tmkit = shutil.which("tmkit")
    out = tmp_path / "demo"
    r = subprocess.run(
        [tmkit, "demo", "--out-dir", str(out), "--goal", "(on block_c block_b)", "--rate", "500", "--gif-frames", "12"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "violations" in r.stdout and "states checked (monitor)" in r.stdout
    # one line per action as the executor starts it, every action of the plan
    progress = [line.split("%", 1)[1].strip() for line in r.stdout.splitlines() if re.match(r"\s+[\d.]+%  ", line)]
    assert progress == ["UNSTACK block_c block_a", "STACK block_c block_b"]
    # one set of counts (Plan.summary: the start header is no motion) and one planning time
    table = dict(re.findall(r"│ ([a-z][a-z :/()]+?)\s+│ (\S+)", r.stdout))
    found = re.search(r"found a plan with (\d+) actions, (\d+) motions and (\d+) waypoints in ([\d.]+) s", r.stdout)
    executed = re.search(r"executed (\d+) ops", r.stdout)
    assert found and executed, r.stdout
    assert (table["actions"], table["motions"], table["waypoints"]) == found.groups()[:3]
    # 2 actions, 4 motions (the arm's and the fingers' before each reparent), 2 reparents
    assert table["ops"] == executed.group(1) == "8"
    # the monitor's numbers are its own: the counts of its final report, as it logged them
    logged = json.loads(
        next(
            x for x in reversed((out / "monitor.log").read_text().splitlines()) if x.startswith("monitor counts: ")
        ).removeprefix("monitor counts: ")
    )
    assert int(table["states received (monitor)"]) == logged["received"]
    assert int(table["states checked (monitor)"]) == logged["checked"]
    assert int(table["states skipped in certified spans (monitor)"]) == logged["skipped"]
    assert int(table["uncertified steps (monitor)"]) == logged["uncertified_steps"]
    assert int(table["violations"]) == logged["violations"] == 0
    # every state the executor streamed reached the monitor and was judged (idle states come on top)
    streamed = int(table["states streamed and checked (executor)"])
    assert logged["received"] >= streamed and logged["lost"] == logged["left"] == logged["unchecked"] == 0
    assert logged["checked"] + logged["skipped"] == logged["received"]
    # one planning time: the table's (3 decimals) and the message's (2 decimals) round the same
    # value, so they differ by at most half of each last digit (0.9149 shows as 0.915 and 0.91)
    assert abs(float(table["planning time: total"]) - float(found.group(4))) <= 0.0055
    # the plan file passes tmkit check
    plan_path = out / "plan.tmp"
    plan = planfile.parse_file(plan_path)
    assert [a.text for a in plan.actions] == ["UNSTACK block_c block_a", "STACK block_c block_b"]
    c = subprocess.run([tmkit, "check", str(plan_path), "--scene", "panda_blocks"], capture_output=True, text=True)
    assert c.returncode == 0, c.stdout + c.stderr
    # the bag reads back: JointStates, both actions' events, the reparents
    info = bag_info(out / "bag")
    counts = info.counts()
    assert info.complete and counts["/joint_states"] > 100
    assert counts["/tmkit/action"] == 4 and counts["/tmkit/reparent"] == 2
    from rclpy.serialization import deserialize_message

    from tmkit_msgs.msg import Reparent

    reparents = [deserialize_message(m.data, Reparent) for m in read_messages(out / "bag", topics=["/tmkit/reparent"])]
    assert [(m.frame, m.new_parent) for m in reparents] == [("block_c", "panda_hand_tcp"), ("block_c", "block_b")]
    # pictures decode and are not blank
    png = np.asarray(Image.open(out / "plan.png").convert("RGB"), dtype=float)
    assert png.shape[0] > 200 and png.std() > 10
    gif = Image.open(out / "plan.gif")
    assert gif.n_frames >= 5
    # a failure exits non-zero with the reason
    bad = subprocess.run(
        [tmkit, "demo", "--out-dir", str(tmp_path / "bad"), "--goal", "(on block_c block_q)", "--no-pictures"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 1 and "unknown object 'block_q'" in bad.stderr
