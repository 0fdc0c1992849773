"""`tmkit demo --view`: the live view runs beside the demo's nodes, prints its URL, and follows the execution."""

import re
import urllib.request

import pytest
from sysproc import start_tmkit

pytestmark = pytest.mark.system


@pytest.mark.timeout(600)
def test_demo_serves_the_live_view_while_it_runs(tmp_path):
    out = tmp_path / "demo"
    p = start_tmkit("demo", "--out-dir", out, "--goal", "(on block_c block_b)", "--no-pictures", "--view", "8130")
    served = None
    lines = []
    for line in p.stdout:
        lines.append(line)
        m = re.search(r"3D view: (http://127\.0\.0\.1:\d+/)", line)
        if m and served is None:
            with urllib.request.urlopen(m.group(1), timeout=30) as r:  # the page is up while the demo runs
                served = (m.group(1), r.status)
    err = p.stderr.read()
    assert p.wait(timeout=60) == 0, "".join(lines)[-3000:] + err[-3000:]
    assert served is not None and served[1] == 200, "".join(lines)
    assert served[0].startswith("http://127.0.0.1:")
    # the view followed the execution: it drew states and stopped cleanly with the nodes
    log = (out / "view.log").read_text()
    m = re.search(r"(\d+) received, (\d+) drawn", log)
    assert m and int(m.group(2)) > 10, log
