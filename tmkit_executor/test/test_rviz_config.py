"""The shipped RViz configuration and Foxglove layout show what the executor publishes: its topics and frame."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from tmkit_executor.ros.recorder_node import DEFAULT_TOPICS
from tmkit_ros.interfaces import (
    ACTION_TOPIC,
    CHECK_TOPIC,
    JOINT_STATES_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    SCENE_MARKERS_TOPIC,
)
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


FOXGLOVE = CONFIG.parents[1] / "foxglove" / "tmkit.json"


def _panels(node) -> list[str]:
    """The panel ids a Foxglove layout tree places (a leaf is a panel id)."""
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def test_the_foxglove_layout_places_its_panels_on_the_executors_topics():
    layout = json.loads(FOXGLOVE.read_text())
    placed = _panels(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"]), "every panel placed once, every placed panel configured"
    three_d = layout["configById"]["3D!tmkit"]
    assert three_d["followTf"] == "world"
    urdf = [v for v in three_d["layers"].values() if v["layerId"] == "foxglove.Urdf"]
    assert [u["topic"] for u in urdf] == ["/" + ROBOT_DESCRIPTION_TOPIC]
    assert "/" + SCENE_MARKERS_TOPIC in three_d["topics"]
    raw = {v["topicPath"] for k, v in layout["configById"].items() if k.startswith("RawMessages!")}
    assert raw == {"/" + ACTION_TOPIC, "/" + CHECK_TOPIC}
    plotted = [p["value"] for p in layout["configById"]["Plot!tmkit"]["paths"]]
    assert plotted == [f"/{JOINT_STATES_TOPIC}.position[{i}]" for i in range(7)]
    # everything the layout shows is in a default recording, so a bag opens with it as well
    recorded = set(DEFAULT_TOPICS)
    shown = {"/" + ROBOT_DESCRIPTION_TOPIC, "/" + JOINT_STATES_TOPIC, "/tf", "/tf_static"}
    assert shown <= recorded
    assert all(t.startswith("/tmkit/") for t in raw | {"/" + SCENE_MARKERS_TOPIC}) and "/tmkit/*" in recorded
