"""The registry of controller interfaces (``tmkit_executor.controller.link``): names to factories,
the executor node's choice of one by its parameters, and the error for a name it does not know."""

from __future__ import annotations

import pytest

from tmkit_executor.controller import create_link, link_kind, link_names, register_link
from tmkit_executor.controller.link import LinkKind
from tmkit_executor.ros.executor_params import controller_interface
from tmkit_executor.ros.robot_link import auto_interface
from tmkit_executor.sim import LockstepLink, SimRobot, build_model
from tmkit_planner.scene import load_scene


class _Values:
    def __init__(self, interface: str):
        self.controller_interface = interface


def test_the_node_the_sim_and_a_new_interface_are_registered_by_name():
    assert link_names("node")[:2] == ("topic", "action")
    assert "sim" in link_names("robot") and "sim" not in link_names("node")
    made = []
    # a new interface: a name, a factory, the host it is made on (one of its own here)
    register_link(
        "test_echo", lambda host, scene, controller, **kw: made.append((host, controller, kw)) or host, host="test"
    )
    assert create_link("test_echo", "the host", None, "arm_controller", robot_source="driver") == "the host"
    assert made == [("the host", "arm_controller", {"robot_source": "driver"})]
    assert isinstance(link_kind("test_echo"), LinkKind) and link_kind("test_echo", host="test").host == "test"
    with pytest.raises(ValueError, match="'test_echo' is not one of topic, action"):
        link_kind("test_echo", host="node")
    with pytest.raises(ValueError, match="without surrounding blanks"):
        register_link(" x", lambda *a, **k: None)


def test_an_unknown_interface_names_the_registered_ones():
    with pytest.raises(ValueError, match=r"^controller interface: 'serial' is not one of ") as e:
        link_kind("serial")
    assert {"topic", "action", "sim"} <= set(str(e.value).rpartition(" one of ")[2].split(", "))
    with pytest.raises(ValueError, match=r"^controller interface: 'serial' is not one of topic, action$"):
        link_kind("serial", host="node")
    with pytest.raises(ValueError, match=r"^parameter controller_interface: 'sim' is not one of auto, topic, action$"):
        controller_interface(_Values("sim"))  # the sim's link is made on a SimRobot, not on the node
    assert controller_interface(_Values("topic")) == "topic"
    assert controller_interface(_Values("auto")) == auto_interface() in ("topic", "action")


def test_the_sim_interface_makes_a_lockstep_link_on_a_robot():
    scene = load_scene("panda_blocks")
    robot = SimRobot(build_model(scene))
    link = create_link("sim", robot, scene, "joint_trajectory_controller", rate=125.0)
    assert isinstance(link, LockstepLink) and link.rate == 125.0 and link.ready() is None
