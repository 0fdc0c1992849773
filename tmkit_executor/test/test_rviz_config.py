"""The shipped RViz configuration shows what the executor publishes: its topics and frame."""

from __future__ import annotations

from pathlib import Path

import yaml

from tmkit_ros.interfaces import ROBOT_DESCRIPTION_TOPIC, SCENE_MARKERS_TOPIC
from tmkit_ros.tf import TF_STATIC_QOS

CONFIG = Path(__file__).resolve().parents[2] / "examples" / "rviz" / "tmkit.rviz"


def test_the_rviz_config_names_the_executors_topics_and_root_frame():
    cfg = yaml.safe_load(CONFIG.read_text())
    vm = cfg["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "world"
    displays = {d["Class"]: d for d in vm["Displays"]}
    robot = displays["rviz_default_plugins/RobotModel"]
    assert robot["Description Topic"]["Value"] == "/" + ROBOT_DESCRIPTION_TOPIC.lstrip("/")
    assert robot["Description Topic"]["Durability Policy"] == "Transient Local"  # it is latched
    assert "rviz_default_plugins/TF" in displays
    markers = displays["rviz_default_plugins/MarkerArray"]
    assert markers["Topic"]["Value"] == "/" + SCENE_MARKERS_TOPIC.lstrip("/")
    assert TF_STATIC_QOS.durability.name == "TRANSIENT_LOCAL"
