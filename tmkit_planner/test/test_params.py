"""Node parameters from one descriptor table (tmkit_ros.params): the table's checks, and
declaring on a real rclpy node (in one process, no DDS peer needed)."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.parameter import Parameter

from tmkit_ros.params import AT_START, SAFETY, Param, declare

TABLE = (
    Param("name", "alpha", "A string."),
    Param("count", 3, "An integer.", ir=(1, 10)),
    Param("rate", 250.0, "A float that may change.", fp=(1.0, 1000.0)),
    Param("period", 0.5, "A float read at start.", AT_START),
    Param("strict", True, "A safety switch.", SAFETY),
    Param("topics", ("/a", "/b/*"), "Patterns.", AT_START),
    Param("storage", "mcap", "One of two.", AT_START, constraints="mcap|sqlite3"),
)


def test_a_param_is_typed_by_its_default_and_its_range_fits_the_type():
    assert [p.type_name for p in TABLE] == ["string", "int", "float", "float", "bool", "string[]", "string"]
    with pytest.raises(TypeError, match="parameter x: a float range on a int parameter"):
        Param("x", 1, "", fp=(0.0, 1.0))
    with pytest.raises(TypeError, match="parameter x: an integer range on a float parameter"):
        Param("x", 1.0, "", ir=(0, 1))
    with pytest.raises(TypeError, match="parameter x: default"):
        Param("x", None, "")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="at least one string"):
        Param("x", (), "")


def test_the_descriptor_says_why_a_parameter_is_read_only():
    d = TABLE[3].descriptor()
    assert d.read_only and d.description == "A float read at start. Read-only (read at start)."
    d = TABLE[2].descriptor()
    assert not d.read_only and d.description == "A float that may change."
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (1.0, 1000.0)
    assert TABLE[1].descriptor().integer_range[0].to_value == 10
    assert TABLE[6].descriptor().additional_constraints == "mcap|sqlite3"


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.system
def test_declare_gives_typed_values_that_follow_changes(context):
    node = rclpy.create_node(
        "tmkit_test_params",
        context=context,
        cli_args=["--ros-args", "-p", "rate:=300", "-p", "period:=2", "-p", "count:=4"],
    )
    try:
        v = declare(node, TABLE)
        assert v.names == tuple(p.name for p in TABLE)
        # an integer given for a float parameter is taken as a float
        assert v.rate == 300.0 and isinstance(v.rate, float)
        assert v.period == 2.0 and isinstance(v.period, float)
        assert v.count == 4 and v.name == "alpha" and v.strict is True
        assert v.topics == ("/a", "/b/*")
        assert v.of(["name", "count"]) == {"name": "alpha", "count": 4}
        # a parameter that may change: the value read is the value now, an integer is coerced again
        assert node.set_parameters([Parameter("rate", Parameter.Type.INTEGER, 500)])[0].successful
        assert v.rate == 500.0 and isinstance(v.rate, float)
        # read-only and out-of-range changes are refused, the values stay
        assert not node.set_parameters([Parameter("period", Parameter.Type.DOUBLE, 9.0)])[0].successful
        assert not node.set_parameters([Parameter("strict", Parameter.Type.BOOL, False)])[0].successful
        assert not node.set_parameters([Parameter("count", Parameter.Type.INTEGER, 11)])[0].successful
        assert (v.period, v.strict, v.count) == (2.0, True, 4)
        with pytest.raises(AttributeError, match="no parameter 'nope'"):
            _ = v.nope
    finally:
        node.destroy_node()


@pytest.mark.system
def test_a_name_declared_twice_is_refused_before_any_is_declared(context):
    node = rclpy.create_node("tmkit_test_params_twice", context=context)
    try:
        with pytest.raises(ValueError, match="parameter rate is declared twice"):
            declare(node, (Param("rate", 1.0, "a"), Param("rate", 2.0, "b")))
        assert not node.has_parameter("rate")
    finally:
        node.destroy_node()
