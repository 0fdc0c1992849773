"""TMKit plan files: parse, build and write task-motion plans.

A plan file has one statement a line (TMKit ``tmplan.h``)::

    a ACTION TEXT...      # an action; the rest of the line, trimmed
    r FRAME NEW_PARENT    # a reparent: FRAME moves under NEW_PARENT
    m VAR...              # start of a motion plan over configuration variables
    p X...                # one waypoint, one value per variable of the last m

plus ``#`` comments (whole line or trailing) and blank lines.  In memory a plan
is an ordered list of ops: :class:`Action`, :class:`MotionPlan` and
:class:`Reparent`.  Writing is lossless (shortest round-trip float text), and
every parse error is a :class:`PlanFileError` carrying file, line and column.

The module is ROS-free; see :mod:`tmkit_planner.planmsg` for the conversions to
``tmkit_msgs`` and ``trajectory_msgs``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import IO, Iterable, Iterator, Sequence, Union

import numpy as np
import orjson

__all__ = [
    "Action",
    "MotionPlan",
    "Reparent",
    "Op",
    "Plan",
    "PlanSummary",
    "PlanFileError",
    "parse_file",
    "parse_string",
    "parse_stream",
    "write",
    "write_file",
    "dumps",
    "MAX_REPORTED_ERRORS",
]

#: A parse stops collecting errors after this many (the first is always raised).
MAX_REPORTED_ERRORS = 100

_BLANKS = " \t"


class PlanFileError(ValueError):
    """A plan file could not be parsed.

    ``filename``, ``line`` and ``column`` (both 1-based) locate the first
    problem; ``errors`` lists every problem found (this one first), so that a
    validator can report them all at once.
    """

    def __init__(self, filename: str, line: int, column: int, message: str):
        self.filename = filename
        self.line = line
        self.column = column
        self.message = message
        self.errors: list[PlanFileError] = [self]
        super().__init__(f"{filename}:{line}:{column}: {message}")


def _check_name(kind: str, name: str) -> str:
    if not isinstance(name, str) or not name:
        raise ValueError(f"{kind} must be a non-empty string, got {name!r}")
    if "#" in name or any(c.isspace() for c in name):
        raise ValueError(f"{kind} {name!r} must not contain blanks or '#'")
    return name


@dataclass(frozen=True, slots=True)
class Action:
    """A discrete action, e.g. ``Action("PICK-UP block_a")``; ``""`` is TMKit's bare ``a``."""

    text: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.text, str):
            raise ValueError(f"action text must be a string, got {self.text!r}")
        if "#" in self.text or "\n" in self.text or "\r" in self.text:
            raise ValueError(f"action text {self.text!r} must not contain '#' or line breaks")
        if self.text != self.text.strip(_BLANKS):
            object.__setattr__(self, "text", self.text.strip(_BLANKS))


@dataclass(frozen=True, slots=True)
class Reparent:
    """Move ``frame`` under ``new_parent`` (keeping its world pose at that moment)."""

    frame: str
    new_parent: str

    def __post_init__(self) -> None:
        _check_name("frame name", self.frame)
        _check_name("parent frame name", self.new_parent)


@dataclass(eq=False)  # no slots: the timing fields default to None (class attributes) however built
class MotionPlan:
    """A path in configuration space, optionally timed.

    ``variables`` names the configuration variables (joint names), and
    ``waypoints`` is a float64 array of shape ``(n, len(variables))``, n >= 1:
    the geometry, which is all a plan file holds.

    A timed motion also has ``times`` (``(n,)``, seconds from the motion's
    start, starting at 0 and strictly increasing) and optionally
    ``velocities`` and ``accelerations`` (``(n, k)``), the same points a
    ``trajectory_msgs/JointTrajectory`` carries.  Between points the motion
    follows ros2_control's joint_trajectory_controller rule
    (:mod:`tmkit_planner.interp`): quintic with velocities and accelerations,
    cubic with velocities only, linear with positions only.  Derivatives
    without times are an error.  Equality compares timing too; use
    :meth:`geometry` to compare paths only.
    """

    variables: tuple[str, ...]
    waypoints: np.ndarray
    times: np.ndarray | None = None
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.variables = tuple(self.variables)
        if not self.variables:
            raise ValueError("a motion plan needs at least one variable")
        seen: set[str] = set()
        for v in self.variables:
            _check_name("variable name", v)
            if v in seen:
                raise ValueError(f"variable {v!r} named twice in a motion plan")
            seen.add(v)
        w = np.array(self.waypoints, dtype=np.float64, order="C", copy=True)
        if w.ndim == 1 and w.size == len(self.variables):
            w = w.reshape(1, -1)
        if w.ndim != 2 or w.shape[1] != len(self.variables):
            raise ValueError(
                f"waypoints must have shape (n, {len(self.variables)}), got {w.shape}"
            )
        if w.shape[0] == 0:
            raise ValueError("a motion plan needs at least one waypoint")
        if not np.isfinite(w).all():
            raise ValueError("waypoints must be finite numbers")
        w.flags.writeable = False
        self.waypoints = w
        n = w.shape[0]
        if self.times is None:
            if self.velocities is not None or self.accelerations is not None:
                raise ValueError("velocities/accelerations need times (time_from_start of every waypoint)")
            return
        t = np.array(self.times, dtype=np.float64, copy=True).reshape(-1)
        if t.shape != (n,):
            raise ValueError(f"{t.shape[0]} times for {n} waypoints")
        if not np.isfinite(t).all():
            j = int(np.flatnonzero(~np.isfinite(t))[0])
            raise ValueError(f"time of waypoint {j} is not finite ({t[j]})")
        if t[0] < 0.0:
            raise ValueError(f"time of waypoint 0 must not be negative, got {t[0]:g} s")
        d = np.diff(t)
        if (d <= 0).any():
            j = int(np.flatnonzero(d <= 0)[0]) + 1
            raise ValueError(f"times must be strictly increasing: waypoint {j} at {t[j]:g} s after {t[j - 1]:g} s")
        t.flags.writeable = False
        self.times = t
        for name in ("velocities", "accelerations"):
            a = getattr(self, name)
            if a is None:
                continue
            a = np.array(a, dtype=np.float64, order="C", copy=True)
            if a.shape != w.shape:
                raise ValueError(f"{name} must have shape {w.shape}, got {a.shape}")
            if not np.isfinite(a).all():
                j, c = (int(x[0]) for x in np.nonzero(~np.isfinite(a)))
                raise ValueError(f"{name[:-3]}y of {self.variables[c]} at waypoint {j} is not finite ({a[j, c]})")
            a.flags.writeable = False
            setattr(self, name, a)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MotionPlan):
            return NotImplemented

        def same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
            return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))

        return (
            self.variables == other.variables
            and np.array_equal(self.waypoints, other.waypoints)
            and same(self.times, other.times)
            and same(self.velocities, other.velocities)
            and same(self.accelerations, other.accelerations)
        )

    def __len__(self) -> int:
        return int(self.waypoints.shape[0])

    def __repr__(self) -> str:
        timed = "" if self.times is None else f", timed {float(self.times[-1]):.6g} s"
        return f"MotionPlan(variables={self.variables!r}, waypoints=<{len(self)}x{len(self.variables)}>{timed})"

    @property
    def timed(self) -> bool:
        """True when the motion carries per-waypoint times."""
        return self.times is not None

    @property
    def duration(self) -> float | None:
        """Time of the last waypoint (s), or None for an untimed motion."""
        return None if self.times is None else float(self.times[-1])

    def geometry(self) -> "MotionPlan":
        """The same waypoints without timing (what a plan file holds)."""
        return MotionPlan(self.variables, self.waypoints)

    def column(self, variable: str) -> np.ndarray:
        """The values of one variable along the path."""
        return self.waypoints[:, self.variables.index(variable)]


Op = Union[Action, MotionPlan, Reparent]


@dataclass(frozen=True, slots=True)
class PlanSummary:
    ops: int
    actions: int
    motion_plans: int
    waypoints: int
    reparents: int

    def __str__(self) -> str:
        return (
            f"{self.ops} ops: {self.actions} actions, {self.motion_plans} motion plans, "
            f"{self.waypoints} waypoints, {self.reparents} reparents"
        )


@dataclass(eq=True)
class Plan:
    """An ordered list of plan ops, the in-memory form of a plan file."""

    ops: list[Op] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.ops = list(self.ops)
        for i, op in enumerate(self.ops):
            if not isinstance(op, (Action, MotionPlan, Reparent)):
                raise ValueError(f"op {i} is not an Action, MotionPlan or Reparent: {op!r}")

    def __iter__(self) -> Iterator[Op]:
        return iter(self.ops)

    def __len__(self) -> int:
        return len(self.ops)

    def __getitem__(self, i: int) -> Op:
        return self.ops[i]

    def append(self, op: Op) -> None:
        if not isinstance(op, (Action, MotionPlan, Reparent)):
            raise ValueError(f"not an Action, MotionPlan or Reparent: {op!r}")
        self.ops.append(op)

    @property
    def actions(self) -> list[Action]:
        return [op for op in self.ops if isinstance(op, Action)]

    @property
    def motion_plans(self) -> list[MotionPlan]:
        return [op for op in self.ops if isinstance(op, MotionPlan)]

    @property
    def reparents(self) -> list[Reparent]:
        return [op for op in self.ops if isinstance(op, Reparent)]

    def geometry(self) -> "Plan":
        """The same plan with every motion untimed (what a plan file holds)."""
        return Plan([op.geometry() if isinstance(op, MotionPlan) else op for op in self.ops])

    def summary(self) -> PlanSummary:
        mps = self.motion_plans
        return PlanSummary(
            ops=len(self.ops),
            actions=len(self.actions),
            motion_plans=len(mps),
            waypoints=sum(len(m) for m in mps),
            reparents=len(self.reparents),
        )

    def configuration(self) -> dict[str, float]:
        """The configuration of a one-waypoint plan file (TMKit's ``-q q0.tmp``).

        Raises ValueError unless the plan is exactly one motion plan with one waypoint.
        """
        if len(self.ops) != 1 or not isinstance(self.ops[0], MotionPlan) or len(self.ops[0]) != 1:
            raise ValueError(
                "a start-configuration plan file must hold exactly one 'm' line and one 'p' line"
            )
        mp = self.ops[0]
        return dict(zip(mp.variables, mp.waypoints[0].tolist()))

    def to_string(self, header: str | None = None) -> str:
        return dumps(self, header=header)


# --------------------------------------------------------------------------- parsing


class _Parser:
    """Line-based parser with a bulk fast path for blocks of canonical ``p`` lines."""

    def __init__(self, filename: str, max_errors: int = MAX_REPORTED_ERRORS):
        self.filename = filename
        self.max_errors = max_errors
        self.errors: list[PlanFileError] = []
        self.ops: list[Op] = []
        # open motion plan: variables, line number of its 'm', collected rows
        self.m_vars: tuple[str, ...] | None = None
        self.m_line = 0
        self.m_col = 1
        self.m_blocks: list[np.ndarray] = []
        self.m_rows: list[list[float]] = []
        self.m_bad = False  # the open motion plan already had an error

    # -- error handling
    def error(self, line: int, col: int, msg: str) -> None:
        if len(self.errors) < self.max_errors:
            self.errors.append(PlanFileError(self.filename, line, col, msg))

    # -- motion plan assembly
    def close_motion(self) -> None:
        if self.m_vars is None:
            return
        if self.m_rows:
            self.m_blocks.append(np.array(self.m_rows, dtype=np.float64).reshape(-1, len(self.m_vars)))
            self.m_rows = []
        if not self.m_blocks:
            if not self.m_bad:
                self.error(self.m_line, self.m_col, "motion plan 'm' is not followed by any waypoint 'p' line")
        elif not self.m_bad:
            w = self.m_blocks[0] if len(self.m_blocks) == 1 else np.concatenate(self.m_blocks)
            mp = MotionPlan.__new__(MotionPlan)
            w.flags.writeable = False
            mp.variables = self.m_vars
            mp.waypoints = w
            self.ops.append(mp)
        self.m_vars = None
        self.m_blocks = []
        self.m_rows = []
        self.m_bad = False

    # -- main loop
    def parse(self, lines: Sequence[str]) -> Plan:
        n = len(lines)
        i = 0
        while i < n:
            line = lines[i]
            if (
                self.m_vars is not None
                and not self.m_bad
                and line.startswith("p ")
            ):
                j = self._fast_block(lines, i)
                if j > i:
                    i = j
                    continue
            self.statement(i + 1, line)
            i += 1
            if len(self.errors) >= self.max_errors:
                break
        self.close_motion()
        if self.errors:
            first = self.errors[0]
            first.errors = list(self.errors)
            raise first
        return Plan(self.ops)

    def _fast_block(self, lines: Sequence[str], i: int) -> int:
        """Parse lines[i:j] of plain ``p`` lines in bulk; return j (== i when not applicable)."""
        n = len(lines)
        j = i
        while j < n and lines[j].startswith("p "):
            j += 1
        count = j - i
        if count < 8:
            return i
        k = len(self.m_vars)  # type: ignore[arg-type]
        block = " ".join(lines[i:j])
        if "#" in block or "u" in block or "a" in block:  # comments, true/null/false/nan
            return i
        if not block.isprintable():  # tabs, CR, other control or exotic blank characters
            return i
        tokens = block.split()
        if len(tokens) != count * (k + 1) or tokens[:: k + 1].count("p") != count:
            return i
        del tokens[:: k + 1]
        joined = "," + ",".join(tokens) + ","
        if ",-0," in joined:  # JSON reads the integer -0 as +0; Python's float keeps the sign
            return i
        try:
            values = orjson.loads("[" + joined[1:-1] + "]")
            if len(values) != count * k:
                return i
            arr = np.array(values, dtype=np.float64)
        except (orjson.JSONDecodeError, TypeError, ValueError):
            return i
        if arr.shape != (count * k,) or not np.isfinite(arr).all():
            return i
        if self.m_rows:
            self.m_blocks.append(np.array(self.m_rows, dtype=np.float64).reshape(-1, k))
            self.m_rows = []
        self.m_blocks.append(arr.reshape(count, k))
        return j

    def statement(self, lineno: int, raw: str) -> None:
        line = raw[:-1] if raw.endswith("\r") else raw
        hash_at = line.find("#")
        if hash_at >= 0:
            line = line[:hash_at]
        body = line.lstrip(_BLANKS)
        if not body.strip(_BLANKS + "\r"):
            return  # blank or comment line
        col0 = len(line) - len(body)  # 0-based column of the statement letter
        letter = body[0]
        if len(body) > 1 and body[1] not in _BLANKS:
            word = _tokens_with_columns(body, 0)[0][0]
            self.error(lineno, col0 + 1, f"unknown statement {word!r}; expected 'a', 'r', 'm', 'p' or '#'")
            return
        if letter == "p":
            self.waypoint(lineno, line, col0)
            return
        if letter not in "arm":
            self.error(lineno, col0 + 1, f"unknown statement {letter!r}; expected 'a', 'r', 'm', 'p' or '#'")
            return
        self.close_motion()
        if letter == "a":
            self.ops.append(Action(body[1:].strip(_BLANKS + "\r")))
        elif letter == "r":
            names = _tokens_with_columns(line, col0 + 1)
            if len(names) != 2:
                self.error(
                    lineno,
                    col0 + 1,
                    f"reparent 'r' needs exactly two names (FRAME NEW_PARENT), got {len(names)}",
                )
                return
            self.ops.append(Reparent(names[0][0], names[1][0]))
        elif letter == "m":
            names = _tokens_with_columns(line, col0 + 1)
            self.m_line, self.m_col = lineno, col0 + 1
            self.m_vars = tuple(t for t, _ in names)
            self.m_blocks, self.m_rows, self.m_bad = [], [], False
            if not names:
                self.error(lineno, col0 + 1, "motion plan 'm' needs at least one variable name")
                self.m_bad = True
                return
            seen: dict[str, int] = {}
            for name, c in names:
                if name in seen:
                    self.error(lineno, c + 1, f"variable {name!r} named twice in motion plan 'm'")
                    self.m_bad = True
                seen[name] = c

    def waypoint(self, lineno: int, line: str, col0: int) -> None:
        if self.m_vars is None:
            self.error(
                lineno,
                col0 + 1,
                "waypoint 'p' does not follow a motion plan 'm' line or another 'p' line",
            )
            return
        toks = _tokens_with_columns(line, col0 + 1)
        k = len(self.m_vars)
        row: list[float] = []
        ok = True
        for tok, c in toks:
            try:
                x = float(tok)
            except ValueError:
                self.error(lineno, c + 1, f"malformed number {tok!r}")
                ok = False
                continue
            if not math.isfinite(x):
                self.error(lineno, c + 1, f"non-finite number {tok!r}; waypoints must be finite")
                ok = False
                continue
            row.append(x)
        if ok and len(toks) != k:
            self.error(
                lineno,
                col0 + 1,
                f"waypoint has {len(toks)} values but the motion plan 'm' on line {self.m_line} "
                f"has {k} variables",
            )
            ok = False
        if not ok:
            self.m_bad = True
        elif not self.m_bad:
            self.m_rows.append(row)


def _tokens_with_columns(line: str, start: int) -> list[tuple[str, int]]:
    """Blank-separated tokens of ``line[start:]`` with their 0-based columns."""
    out: list[tuple[str, int]] = []
    i, n = start, len(line)
    while i < n:
        while i < n and line[i] in " \t\r":
            i += 1
        if i >= n:
            break
        j = i
        while j < n and line[j] not in " \t\r":
            j += 1
        out.append((line[i:j], i))
        i = j
    return out


def parse_string(text: str, filename: str = "<string>") -> Plan:
    """Parse plan-file text.  Raises :class:`PlanFileError` on bad input."""
    if not isinstance(text, str):
        raise TypeError(f"plan-file text must be str, got {type(text).__name__}")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return _Parser(filename).parse(lines)


def parse_stream(stream: IO[str], filename: str | None = None) -> Plan:
    """Parse a plan file from an open text stream."""
    name = filename or getattr(stream, "name", None) or "<stream>"
    return parse_string(stream.read(), filename=str(name))


def parse_file(path: str | os.PathLike[str]) -> Plan:
    """Parse a plan file from a path.  A file that is not UTF-8 is a PlanFileError."""
    p = os.fspath(path)
    with open(p, "rb") as f:
        data = f.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise PlanFileError(p, line, col, "file is not UTF-8 text") from None
    return parse_string(text, filename=p)


# --------------------------------------------------------------------------- writing


def _waypoint_text(w: np.ndarray) -> str:
    """``p`` lines of a waypoint block, shortest round-trip float text."""
    body = orjson.dumps(np.ascontiguousarray(w, dtype=np.float64), option=orjson.OPT_SERIALIZE_NUMPY).decode()
    # body is "[[x,y],[z,w]]"
    return "p " + body[2:-2].replace("],[", "\np ").replace(",", " ") + "\n"


def _chunks(plan: Plan, header: str | None) -> Iterable[str]:
    if header:
        for hl in header.splitlines():
            yield f"# {hl}\n" if hl else "#\n"
    for op in plan.ops:
        if isinstance(op, Action):
            yield f"a {op.text}\n" if op.text else "a\n"
        elif isinstance(op, Reparent):
            yield f"r {op.frame} {op.new_parent}\n"
        elif isinstance(op, MotionPlan):
            yield "m " + " ".join(op.variables) + "\n"
            yield _waypoint_text(op.waypoints)
        else:  # pragma: no cover - Plan validates its ops
            raise ValueError(f"not a plan op: {op!r}")


def write(plan: Plan, stream: IO[str], header: str | None = None) -> None:
    """Write ``plan`` to a text stream; ``header`` becomes leading ``#`` comment lines."""
    for chunk in _chunks(plan, header):
        stream.write(chunk)


def dumps(plan: Plan, header: str | None = None) -> str:
    """The canonical plan-file text of ``plan``."""
    return "".join(_chunks(plan, header))


def write_file(plan: Plan, path: str | os.PathLike[str], header: str | None = None) -> None:
    """Write ``plan`` to ``path`` atomically (a temporary file renamed into place)."""
    p = os.fspath(path)
    tmp = f"{p}.tmp-{os.getpid()}"
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        write(plan, f, header=header)
    os.replace(tmp, p)

