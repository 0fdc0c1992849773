"""Start headers: the plan's own start configuration (ROS-free).

TMKit's writer begins every plan with a one-waypoint motion (``m`` with one
``p``), the configuration the plan starts from, and TMKit's loader reads it as
the initial configuration.  The helpers below give that reading to every
consumer (``check``, ``replay``, pictures, the executor):

* :func:`start_header` -- the configuration ``{variable: value}`` of a plan's
  leading one-waypoint motion, or None;
* :func:`plan_start` -- the start to use: an explicitly given start (a
  one-waypoint plan or a mapping) wins, else the plan's header, else None
  (the scene's start);
* :func:`with_start_header` -- a plan with a header for ``q`` in front (what
  ``tmkit tmsmt``, ``tmkit plan`` and the planner node write);
* :func:`settle_start_header` -- for a consumer that cannot move the robot to
  the header first (the executor): a header that matches the current
  configuration becomes a motion of length zero there; one that does not is
  refused (:class:`StartHeaderMismatch`).

A header is an ordinary motion as far as streaming and checking go: starting
from it, it is a motion of length zero.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .plan import MotionPlan, Plan

__all__ = [
    "StartHeaderMismatch",
    "header_file",
    "plan_start",
    "settle_start_header",
    "start_header",
    "with_start_header",
]


def start_header(plan: Plan) -> dict[str, float] | None:
    """``{variable: value}`` of the plan's leading one-waypoint motion, or None.

    Only a motion that is the first op counts (comments are not ops); a plan
    that is nothing but that motion (TMKit's ``q0.tmp``) is its own header.
    """
    if len(plan) == 0:
        return None
    first = plan[0]
    if not isinstance(first, MotionPlan) or len(first) != 1:
        return None
    return {v: float(x) for v, x in zip(first.variables, first.waypoints[0], strict=True)}


def plan_start(plan: Plan, explicit: Plan | Mapping[str, float] | None = None) -> dict[str, float] | None:
    """The start configuration a consumer of ``plan`` should use.

    ``explicit`` (``--start q0.tmp`` as a parsed plan, or a mapping) wins;
    otherwise the plan's start header; otherwise None (the scene's start).
    Raises ValueError when ``explicit`` is a plan that is not one waypoint.
    """
    if explicit is not None:
        if isinstance(explicit, Plan):
            return dict(explicit.configuration())
        return {k: float(v) for k, v in explicit.items()}
    return start_header(plan)


def with_start_header(plan: Plan, variables: Sequence[str], q: Sequence[float]) -> Plan:
    """``plan`` with a one-waypoint motion at ``q`` (over ``variables``) in front.

    A plan that already begins with a header gets it replaced.
    """
    values = np.asarray(q, dtype=np.float64).reshape(1, -1)
    if values.shape[1] != len(variables):
        raise ValueError(f"start header needs {len(variables)} values, got {values.shape[1]}")
    ops = list(plan.ops)
    if start_header(plan) is not None:
        ops = ops[1:]
    return Plan([MotionPlan(list(variables), values), *ops])


def header_file(text: str) -> str | None:
    """For consumers that take a start *file*: the path of a one-waypoint plan file
    holding the start header of plan-file ``text`` (None when it has none, or when
    the text does not parse; the consumer reports that).  The file is removed at exit.
    """
    import atexit
    import os
    import tempfile

    from .. import planfile

    try:
        plan = planfile.parse_string(text)
    except planfile.PlanFileError:
        return None
    if start_header(plan) is None:
        return None
    fd, path = tempfile.mkstemp(prefix="tmkit_start_", suffix=".tmp")
    os.close(fd)
    atexit.register(lambda: os.path.exists(path) and os.remove(path))
    planfile.write_file(Plan([plan[0]]), path)
    return path


class StartHeaderMismatch(ValueError):
    """A plan's start header is not where the robot is."""


def settle_start_header(plan: Plan, current: Mapping[str, float], tolerance: float) -> Plan:
    """``plan`` with its start header (if any) set to the ``current`` configuration.

    The header is the configuration the plan starts from; a robot that is already
    there (every header value within ``tolerance`` of ``current``) has nothing to
    move, so the header's values are replaced by the current ones (a motion of
    length zero: no jump, no motion).  Variables ``current`` does not name are left
    as they are, for the consumer to report.  Raises :class:`StartHeaderMismatch`
    naming the joints (header value, current value) when the header differs by more
    than ``tolerance``.  A plan without a header is returned unchanged.
    """
    header = start_header(plan)
    if header is None:
        return plan
    off = [
        (v, x, float(current[v]))
        for v, x in header.items()
        if v in current and not abs(x - float(current[v])) <= tolerance
    ]
    if off:
        shown = ", ".join(f"{v} = {x:g} (robot at {c:g})" for v, x, c in off[:6])
        more = f" and {len(off) - 6} more" if len(off) > 6 else ""
        raise StartHeaderMismatch(
            f"op 0 is a start header (a one-waypoint motion: the configuration the plan starts from) "
            f"that does not match where the robot is: {shown}{more}, beyond the jump tolerance "
            f"{tolerance:g}; move the robot there first, or drop the header to start from here"
        )
    first: MotionPlan = plan[0]
    row = np.array(
        [
            [
                float(current[v]) if v in current else float(x)
                for v, x in zip(first.variables, first.waypoints[0], strict=True)
            ]
        ],
        dtype=np.float64,
    )
    settled = MotionPlan(list(first.variables), row, first.times, first.velocities, first.accelerations)
    return Plan([settled, *list(plan.ops)[1:]])
