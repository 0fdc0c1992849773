"""env.sh's Fast DDS profile: one change (the participants' announcement period), applied only
when the user has chosen no profile, and read by Fast DDS itself (a profile it cannot parse is
reported by the RMW, which is how this test sees that the file is read)."""

from __future__ import annotations

import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytestmark = pytest.mark.system  # it runs bash and rclpy processes

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "config" / "fastdds.xml"
NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _env_after_sourcing(**env: str) -> dict[str, str]:
    base = {k: v for k, v in os.environ.items() if "PROFILES_FILE" not in k}
    out = subprocess.run(
        ["bash", "-c", f"source {ROOT / 'env.sh'} >/dev/null && env -0"],
        env={**base, **env},
        capture_output=True,
        check=True,
    ).stdout
    return dict(kv.split("=", 1) for kv in out.decode().split("\0") if "=" in kv)


def test_the_profile_shortens_the_announcement_period_and_nothing_else():
    root = ET.parse(PROFILE).getroot()
    participants = root.findall("p:participant", NS)
    assert len(participants) == 1 and participants[0].get("is_default_profile") == "true"
    period = participants[0].find("p:rtps/p:builtin/p:discovery_config/p:leaseAnnouncement", NS)
    seconds = int(period.find("p:sec", NS).text) + int(period.find("p:nanosec", NS).text) * 1e-9
    assert seconds == 0.25
    # no transports, locators or peers: rmw_fastrtps keeps those (LOCALHOST: loopback only)
    rtps = participants[0].find("p:rtps", NS)
    assert [c.tag.split("}")[1] for c in rtps] == ["builtin"]
    assert [c.tag.split("}")[1] for c in rtps.find("p:builtin", NS)] == ["discovery_config"]


def test_env_sh_applies_it_unless_a_profile_is_chosen():
    env = _env_after_sourcing()
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILE)
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(PROFILE)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    mine = _env_after_sourcing(FASTRTPS_DEFAULT_PROFILES_FILE="/etc/my_profile.xml")
    assert mine["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/etc/my_profile.xml"
    assert "FASTDDS_DEFAULT_PROFILES_FILE" not in mine


def test_fast_dds_reads_the_file_it_names(tmp_path):
    """A broken copy of the profile makes Fast DDS say so: the variable reaches it."""
    broken = tmp_path / "broken.xml"
    broken.write_text(PROFILE.read_text().replace("</profiles>", ""))
    code = "import rclpy; rclpy.init(); rclpy.create_node('tmkit_profile_probe'); rclpy.shutdown()"
    env = {**os.environ, "FASTRTPS_DEFAULT_PROFILES_FILE": str(broken), "FASTDDS_DEFAULT_PROFILES_FILE": str(broken)}
    bad = subprocess.run(["python", "-c", code], env=env, capture_output=True, text=True, timeout=60)
    good = subprocess.run(["python", "-c", code], capture_output=True, text=True, timeout=60)
    assert good.returncode == 0 and "XMLPARSER" not in good.stderr + good.stdout, good.stderr
    assert f"Error parsing '{broken}'" in bad.stderr + bad.stdout, bad.stderr
