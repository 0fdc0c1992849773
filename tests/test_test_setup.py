"""The test run's own setup: domain IDs and deterministic property tests."""

import importlib.util
from pathlib import Path

import pytest
from hypothesis import settings

_spec = importlib.util.spec_from_file_location("_root_conftest", Path(__file__).resolve().parents[1] / "conftest.py")
root_conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(root_conftest)
pick = root_conftest.test_domain_id


def test_tmkit_test_domain_id_wins():
    assert pick({"TMKIT_TEST_DOMAIN_ID": "23", "ROS_DOMAIN_ID": "42"}, 5) == "23"


def test_an_explicit_ros_domain_id_takes_effect():
    assert pick({"ROS_DOMAIN_ID": "42"}, 5) == "42"


def test_each_xdist_worker_takes_the_next_id():
    env = {"ROS_DOMAIN_ID": "42"}
    assert [pick({**env, "PYTEST_XDIST_WORKER": f"gw{n}"}, 5) for n in range(3)] == ["42", "43", "44"]
    assert pick({"ROS_DOMAIN_ID": "101", "PYTEST_XDIST_WORKER": "gw1"}, 5) == "1"  # wraps within 1..101
    assert pick({"PYTEST_XDIST_WORKER": "gw1"}, 5) == pick({}, 6)


def test_otherwise_a_safe_id_from_the_pid():
    ids = {int(pick({}, pid)) for pid in range(1000)}
    assert ids == set(range(1, 102))


@pytest.mark.parametrize("bad", ["x", "-1", "233", "1.5"])
def test_a_malformed_domain_id_is_an_error(bad):
    with pytest.raises(ValueError, match="not a ROS domain ID"):
        pick({"ROS_DOMAIN_ID": bad}, 5)


def test_property_tests_are_derandomized_without_a_database():
    assert settings().derandomize is True
    assert settings().database is None
