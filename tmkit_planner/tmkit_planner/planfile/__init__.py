"""TMKit plan files: parse, build and write task-motion plans.

A plan file has one statement a line (TMKit ``tmplan.h``; the grammar is the one
of TMKit's lexer ``src/planfile.l``, see :mod:`.parser`)::

    a ACTION TEXT...      # an action; the rest of the line, trimmed
    r FRAME NEW_PARENT    # a reparent: FRAME moves under NEW_PARENT
    m VAR...              # start of a motion plan over configuration variables
    p X...                # one waypoint, one value per variable of the last m

plus ``#`` comments (whole line or trailing) and blank lines.  In memory a plan
is an ordered list of ops: :class:`Action`, :class:`MotionPlan` and
:class:`Reparent`.  Writing is lossless (shortest round-trip float text), and
every parse error is a :class:`PlanFileError` carrying file, line and column.

The package is ROS-free; see :mod:`tmkit_ros.planmsg` for the conversions to
``tmkit_msgs`` and ``trajectory_msgs``.
"""

import importlib

#: Where each name of the package lives; a module is imported on first use of one of its
#: names (PEP 562), so that a process writing an action-only plan does not import NumPy.
_WHERE = {
    **dict.fromkeys(
        (
            "MAX_FILE_BYTES",
            "MAX_REPORTED_ERRORS",
            "Parser",
            "decode",
            "parse_file",
            "parse_stream",
            "parse_string",
            "read_bytes",
        ),
        "parser",
    ),
    **dict.fromkeys(("Action", "MotionPlan", "Op", "Plan", "PlanFileError", "PlanSummary", "Reparent"), "plan"),
    "TMKIT_NUMBER": "syntax",
    **dict.fromkeys(("dumps", "write", "write_file"), "writer"),
}


def __getattr__(name: str):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{where}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


__all__ = [
    "MAX_FILE_BYTES",
    "MAX_REPORTED_ERRORS",
    "TMKIT_NUMBER",
    "Action",
    "MotionPlan",
    "Op",
    "Parser",
    "Plan",
    "PlanFileError",
    "PlanSummary",
    "Reparent",
    "decode",
    "dumps",
    "parse_file",
    "parse_stream",
    "parse_string",
    "read_bytes",
    "write",
    "write_file",
]
