"""The executor's own bounds of a goal agree with the planner's request guard (ROS-free).

The executor refuses a goal's ``speed_scale`` and plan-file text with its own small
checks (bounds from ``tmkit_planner.defaults``); a request the planner's guard refuses
is refused by the executor with the same message, and one it accepts is accepted.
"""

from __future__ import annotations

import math

import pytest

from tmkit_executor.execution import plan_text_refusal, speed_scale_refusal
from tmkit_planner import defaults
from tmkit_planner.service.guard import RequestGuard, RequestRefused


def _guard_message(call) -> str | None:
    try:
        call()
    except RequestRefused as e:
        return str(e)
    return None


@pytest.mark.parametrize(
    "scale", [0, 0.0, 1e-300, 1e-4, defaults.MIN_SPEED_SCALE, 0.5, 1, 1.0, 1.0000001, 5.0, -0.5, math.nan, math.inf]
)
def test_speed_scale_bounds_are_the_guards(scale):
    expected = _guard_message(lambda: RequestGuard().speed_scale(scale))
    assert speed_scale_refusal(scale) == expected


def test_speed_scale_refusal_names_the_field_and_range():
    assert speed_scale_refusal(2.0) == "speed_scale: must be 0 (the default) or in [0.001, 1], got 2.0"
    assert speed_scale_refusal(0) is None


@pytest.mark.parametrize(
    "text", ["", "motion-plan\n", "a\0b", "x" * defaults.MAX_PLAN_CHARS, "x" * (defaults.MAX_PLAN_CHARS + 1)]
)
def test_plan_text_bounds_are_the_guards(text):
    g = RequestGuard()
    expected = _guard_message(lambda: g.text("plan_file", text, g.limits.max_plan_chars))
    assert plan_text_refusal(text) == expected


def test_plan_text_refusal_says_why():
    assert plan_text_refusal("ab\0") == "plan_file: contains a NUL character at offset 2"
    long = "x" * (defaults.MAX_PLAN_CHARS + 1)
    assert plan_text_refusal(long) == (
        f"plan_file: is {len(long)} characters long, more than the maximum of {defaults.MAX_PLAN_CHARS}"
    )
