"""``tmkit replay --record``: the execution lands in a bag that bag2plan turns back into the plan."""

import shutil
import subprocess

import pytest

from tmkit_executor.bag import bag_info
from tmkit_executor.bag.reader import read_decoded
from tmkit_planner import planfile

pytestmark = pytest.mark.system

PLAN = """a UNSTACK block_c block_a
m panda_joint1 panda_joint2 panda_joint3 panda_joint4 panda_joint5 panda_joint6 panda_joint7
p 0.0 -0.785 0.0 -2.356 0.0 1.571 0.785
p 0.1 -0.6 0.0 -2.2 0.0 1.6 0.785
a PAUSE
"""


def test_replay_records_its_execution(tmp_path):
    tmkit = shutil.which("tmkit")
    plan = tmp_path / "p.tmp"
    plan.write_text(PLAN)
    bag = tmp_path / "bag"
    r = subprocess.run(
        [tmkit, "replay", str(plan), "--scene", "panda_blocks", "--rate", "500", "--record", str(bag)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    info = bag_info(bag)
    counts = info.counts()
    assert info.complete and counts["/tmkit/action"] == 4 and counts["/joint_states"] > 10
    # TF too, so that RViz or Foxglove draws the bag (a replay leaves robot_description to an
    # executor that may be running; the recorder records it where one publishes it)
    assert counts["/tf_static"] == 1 and counts["/tf"] > 1
    static = next(m for rec, m in read_decoded(bag, ["/tf_static"]))
    assert ("world", "panda_link0") in {(t.header.frame_id, t.child_frame_id) for t in static.transforms}
    tf = next(m for rec, m in read_decoded(bag, ["/tf"]))
    assert {"panda_link1", "block_c"} <= {t.child_frame_id for t in tf.transforms}
    out = tmp_path / "back.tmp"
    r = subprocess.run([tmkit, "bag2plan", str(bag), "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    back = planfile.parse_file(out)
    assert [a.text for a in back.actions] == ["UNSTACK block_c block_a", "PAUSE"]
    assert back.summary().start_header and back.summary().motion_plans == 1
    mp = back.motion_plans[1]  # after the start header
    goal = dict(zip([f"panda_joint{i}" for i in range(1, 8)], [0.1, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785], strict=True))
    # bag2plan keeps the joints that moved: 1, 2, 4 and 6 here
    assert set(mp.variables) == {"panda_joint1", "panda_joint2", "panda_joint4", "panda_joint6"}
    for v in mp.variables:
        assert abs(mp.column(v)[-1] - goal[v]) < 1e-3
    # an existing output directory is refused, nothing streamed
    r = subprocess.run(
        [tmkit, "replay", str(plan), "--scene", "panda_blocks", "--record", str(bag)], capture_output=True, text=True
    )
    assert r.returncode == 2 and "exist" in r.stderr
