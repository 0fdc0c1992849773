"""TMKit plan files: parse, build and write task-motion plans.

A plan file has one statement a line (TMKit ``tmplan.h``; the grammar is the one
of TMKit's lexer ``src/planfile.l``, see the comment above :class:`_Parser`)::

    a ACTION TEXT...      # an action; the rest of the line, trimmed
    r FRAME NEW_PARENT    # a reparent: FRAME moves under NEW_PARENT
    m VAR...              # start of a motion plan over configuration variables
    p X...                # one waypoint, one value per variable of the last m

plus ``#`` comments (whole line or trailing) and blank lines.  In memory a plan
is an ordered list of ops: :class:`Action`, :class:`MotionPlan` and
:class:`Reparent`.  Writing is lossless (shortest round-trip float text), and
every parse error is a :class:`PlanFileError` carrying file, line and column.

The module is ROS-free; see :mod:`tmkit_planner.ros.planmsg` for the conversions to
``tmkit_msgs`` and ``trajectory_msgs``.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import stat
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import IO, Union

import numpy as np
import orjson

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_REPORTED_ERRORS",
    "TMKIT_NUMBER",
    "Action",
    "MotionPlan",
    "Op",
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


def _check_name(kind: str, name: str, comment_start: bool = False) -> str:
    """A name as TMKit's lexer reads it: ``[!-~]+`` (``#`` may not start a variable name)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"{kind} must be a non-empty string, got {name!r}")
    if not _NAME.fullmatch(name):
        raise ValueError(f"{kind} {name!r} must be printable ASCII without blanks")
    if comment_start and name.startswith("#"):
        raise ValueError(f"{kind} {name!r} must not start with '#' (it would start a comment)")
    return name


@dataclass(frozen=True, slots=True)
class Action:
    """A discrete action, e.g. ``Action("PICK-UP block_a")``.

    The text is trimmed of blanks and must be non-empty, without ``#``, line
    breaks or control characters other than tab: TMKit's lexer reads no empty
    action (its writer's bare ``a`` is rejected by its own lexer), so none exists here.
    """

    text: str

    def __post_init__(self) -> None:
        if not isinstance(self.text, str):
            raise ValueError(f"action text must be a string, got {self.text!r}")
        text = self.text.strip(_BLANKS)
        if not text:
            raise ValueError("action text must not be empty (a plan file cannot hold an empty action)")
        bad = _BAD_CHAR.search(text)
        if "#" in text or bad is not None:
            raise ValueError(f"action text {text!r} must not contain '#', line breaks or control characters")
        if text != self.text:
            object.__setattr__(self, "text", text)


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
            _check_name("variable name", v, comment_start=True)
            if v in seen:
                raise ValueError(f"variable {v!r} named twice in a motion plan")
            seen.add(v)
        w = np.array(self.waypoints, dtype=np.float64, order="C", copy=True)
        if w.ndim == 1 and w.size == len(self.variables):
            w = w.reshape(1, -1)
        if w.ndim != 2 or w.shape[1] != len(self.variables):
            raise ValueError(f"waypoints must have shape (n, {len(self.variables)}), got {w.shape}")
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

    def geometry(self) -> MotionPlan:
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

    def geometry(self) -> Plan:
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
            raise ValueError("a start-configuration plan file must hold exactly one 'm' line and one 'p' line")
        mp = self.ops[0]
        return dict(zip(mp.variables, mp.waypoints[0].tolist(), strict=True))

    def to_string(self, header: str | None = None) -> str:
        return dumps(self, header=header)


# --------------------------------------------------------------------------- parsing
#
# The grammar is TMKit's lexer (``src/planfile.l``), line by line:
#
# * ``[ \t]*`` then ``#...`` or nothing: a comment or blank line.
# * ``[ \t]*`` then one of ``a m p r`` then ``[ \t]+`` starts a statement.
# * ``a``: the text up to the first ``#`` (which starts a comment), trimmed; it
#   must not be empty.
# * ``m``: names ``[!-~]+`` separated by blanks; a name cannot start with ``#``
#   (there ``#`` starts a comment), but may contain it (``m j#1 j2``).
# * ``p``: numbers separated by blanks; ``#`` anywhere starts a comment.
# * ``r``: exactly two names ``[!-~]+`` (here ``#`` is part of a name, even at its
#   start); after them a comment, or another statement on the same line.
#
# Extensions (input TMKit rejects, read here): CRLF line ends, the number
# spellings ``+1``, ``.5``, ``1E5``, ``1e+5``, and trailing blanks or a comment on a
# last line without a line end.  Deliberately
# stricter than TMKit: an action must have text, a motion plan at least one
# variable and one waypoint, every waypoint one finite value per variable, and no
# control character (other than tab) may appear anywhere, comments included.

#: TMKit's number token: ``-?[0-9]+(\.[0-9]*)?(e-?[0-9]+)?``.
TMKIT_NUMBER = re.compile(r"-?[0-9]+(?:\.[0-9]*)?(?:e-?[0-9]+)?")
#: Numbers read here: TMKit's, plus a leading ``+``, ``.5``, ``E`` and ``e+``.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: TMKit's ``[[:graph:]]+`` (C locale): printable ASCII without the space.
_NAME = re.compile(r"[!-~]+")
_TOKEN = re.compile(r"[^ \t]+")
#: Control characters (except tab; line feeds never reach a line) and the Unicode
#: line and paragraph separators.
_BAD_CHAR = re.compile("[\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]")
#: A line that is not a plain waypoint line (used to find blocks of ``p`` lines).
_NOT_P_LINE = re.compile(r"\n(?!p )")
#: Bytes a bulk block of waypoint lines may hold.
_BULK_BYTES = b"p 0123456789.-+eE\n"
#: A waypoint block as one JSON array: each row's ``p`` becomes a 0 marker, blanks and line ends commas.
_TO_JSON = bytes.maketrans(b"p \n", b"0,,")
#: Waypoint blocks are parsed in bulk in pieces of about this many characters.
_BULK_CHUNK = 1 << 20


def _char_name(c: str) -> str:
    return f"U+{ord(c):04X}"


class _Parser:
    """TMKit's grammar, line by line, with a bulk path for blocks of plain ``p`` lines.

    The bulk path only ever takes a block when every line in it is ``p`` followed
    by numbers in JSON's number syntax separated by single spaces (a subset of
    the exact grammar, read to the same values); any other block goes line by line.
    """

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

    @property
    def full(self) -> bool:
        return len(self.errors) >= self.max_errors

    # -- motion plan assembly
    def _flush_rows(self) -> None:
        if self.m_rows:
            self.m_blocks.append(np.array(self.m_rows, dtype=np.float64).reshape(-1, len(self.m_vars)))
            self.m_rows = []

    def close_motion(self) -> None:
        if self.m_vars is None:
            return
        self._flush_rows()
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
    def parse(self, text: str) -> Plan:
        n = len(text)
        cur, lineno = 0, 1
        starts = _NOT_P_LINE.finditer(text)
        first = 0 if not text.startswith("p ") else None
        while not self.full:
            if first is not None:
                s, first = first, None
            else:
                m = next(starts, None)
                s = n if m is None else m.end()
            if s > cur:  # text[cur:s] is a run of lines that all start with "p "
                lineno = self.p_lines(text, cur, s, lineno)
                if self.full:
                    break
            if s >= n:
                break
            e = text.find("\n", s)
            if e < 0:
                e = n
            self.statement(lineno, text[s:e])
            lineno += 1
            cur = e + 1
        self.close_motion()
        if self.errors:
            first_error = self.errors[0]
            first_error.errors = list(self.errors)
            raise first_error
        return Plan(self.ops)

    def p_lines(self, text: str, start: int, end: int, lineno: int) -> int:
        """Parse the ``p`` lines of ``text[start:end]`` (which ends at a line end); return the next line number."""
        while start < end and not self.full:
            stop = end
            if end - start > _BULK_CHUNK:
                stop = text.find("\n", start + _BULK_CHUNK, end) + 1 or end
            block = text[start:stop]
            rows = block.count("\n") + (0 if block.endswith("\n") else 1)
            if not (self.m_vars is not None and not self.m_bad and self._bulk(block, rows)):
                lines = block.split("\n")
                if block.endswith("\n"):
                    lines.pop()
                for k, line in enumerate(lines):
                    self.statement(lineno + k, line)
                    if self.full:
                        break
            lineno += rows
            start = stop
        return lineno

    def _bulk(self, block: str, rows: int) -> bool:
        """Read a block of canonical waypoint lines at once; False when it is not one.

        Every row becomes a marker followed by its numbers in one flat JSON array;
        the markers must then fall exactly at every (k+1)-th place, which checks
        the width of every row without a Python loop over rows.
        """
        b = block.encode()
        if len(b) != len(block) or b.translate(None, _BULK_BYTES):
            return False  # other characters: the exact path reports or reads them
        if b.endswith(b"\n"):
            b = b[:-1]
        if b.count(b"p") != rows:
            return False
        k = len(self.m_vars)  # type: ignore[arg-type]
        # Fast form: every "p" a 0 marker.  Blanks other than single spaces and empty
        # rows are invalid JSON.  When the only zeros are the rows' markers and they
        # sit at every (k+1)-th place, every row has exactly k values.
        try:
            flat = np.array(orjson.loads(b"[" + b.translate(_TO_JSON) + b"]"), dtype=np.float64)
        except (orjson.JSONDecodeError, ValueError, TypeError, OverflowError):
            return False
        if flat.shape == (rows * (k + 1),) and np.count_nonzero(flat == 0.0) == rows:
            grid = flat.reshape(rows, k + 1)
            if not grid[:, 0].any() and np.isfinite(grid).all():
                self._flush_rows()
                self.m_blocks.append(np.ascontiguousarray(grid[:, 1:]))
                return True
            return False
        # Values that are zero: null markers instead (JSON's integer -0 is +0, so -0 goes the exact way).
        j = b"[" + b[2:].replace(b"\np ", b",null,").replace(b" ", b",") + b",null]"
        if b"-0," in j:
            return False  # JSON's integer -0 is +0; the exact path keeps the sign
        try:
            flat = np.array(orjson.loads(j), dtype=np.float64)
        except (orjson.JSONDecodeError, ValueError, TypeError, OverflowError):
            return False
        if flat.shape != (rows * (k + 1),):
            return False
        grid = flat.reshape(rows, k + 1)
        arr = grid[:, :k]
        if not np.isnan(grid[:, k]).all() or not np.isfinite(arr).all():
            return False
        self._flush_rows()
        self.m_blocks.append(np.ascontiguousarray(arr))
        return True

    # -- one line
    def statement(self, lineno: int, raw: str) -> None:
        line = raw[:-1] if raw.endswith("\r") else raw
        bad = _BAD_CHAR.search(line)
        if bad is not None:
            c = bad.group()
            if c == "\r":
                msg = "carriage return not followed by a line feed (line ends are LF or CRLF)"
            else:
                msg = f"control character {_char_name(c)} is not allowed in a plan file"
            self.error(lineno, bad.start() + 1, msg)
            if self.m_vars is not None:
                self.m_bad = True
            return
        self._statement(lineno, line, 0)

    def _statement(self, lineno: int, line: str, i: int) -> None:
        n = len(line)
        while i < n and line[i] in _BLANKS:
            i += 1
        if i >= n or line[i] == "#":
            return  # blank or comment
        letter = line[i]
        if i + 1 < n and line[i + 1] not in _BLANKS:
            word = _TOKEN.match(line, i).group()
            self.error(lineno, i + 1, f"unknown statement {word!r}; expected 'a', 'r', 'm', 'p' or '#'")
            return
        if letter == "p":
            self.waypoint(lineno, line, i)
            return
        if letter not in "arm":
            self.error(lineno, i + 1, f"unknown statement {letter!r}; expected 'a', 'r', 'm', 'p' or '#'")
            return
        self.close_motion()
        if letter == "a":
            hash_at = line.find("#", i + 1)
            text = line[i + 1 : n if hash_at < 0 else hash_at].strip(_BLANKS)
            if not text:
                self.error(lineno, i + 1, "action 'a' has no text (TMKit's plan files have no empty action)")
                return
            self.ops.append(Action(text))
        elif letter == "r":
            self.reparent(lineno, line, i)
        else:
            self.motion(lineno, line, i)

    def _names(self, lineno: int, line: str, tokens: list[re.Match]) -> bool:
        ok = True
        for t in tokens:
            if not _NAME.fullmatch(t.group()):
                off = next(k for k, c in enumerate(t.group()) if not ("!" <= c <= "~"))
                c = t.group()[off]
                self.error(
                    lineno,
                    t.start() + off + 1,
                    f"character {_char_name(c)} is not allowed in a name (names are printable ASCII without blanks)",
                )
                ok = False
        return ok

    def reparent(self, lineno: int, line: str, i: int) -> None:
        tokens = []
        pos = i + 1
        for t in _TOKEN.finditer(line, pos):
            tokens.append(t)
            if len(tokens) == 2:
                break
        if len(tokens) != 2:
            self.error(lineno, i + 1, f"reparent 'r' needs exactly two names (FRAME NEW_PARENT), got {len(tokens)}")
            return
        if not self._names(lineno, line, tokens):
            return
        self.ops.append(Reparent(tokens[0].group(), tokens[1].group()))
        rest = tokens[1].end()
        tail = _TOKEN.search(line, rest)
        if tail is None or tail.group().startswith("#"):
            return
        if tail.group() in ("a", "r", "m", "p"):
            self._statement(lineno, line, rest)  # as in TMKit, another statement may follow
            return
        self.error(
            lineno,
            tail.start() + 1,
            f"unexpected {tail.group()!r} after the two names of reparent 'r' "
            "(expected a comment or the end of the line)",
        )

    def motion(self, lineno: int, line: str, i: int) -> None:
        tokens = []
        for t in _TOKEN.finditer(line, i + 1):
            if t.group().startswith("#"):
                break  # a comment
            tokens.append(t)
        self.m_line, self.m_col = lineno, i + 1
        self.m_vars = tuple(t.group() for t in tokens)
        self.m_blocks, self.m_rows, self.m_bad = [], [], False
        if not tokens:
            self.error(lineno, i + 1, "motion plan 'm' needs at least one variable name")
            self.m_bad = True
            return
        if not self._names(lineno, line, tokens):
            self.m_bad = True
        seen: set[str] = set()
        for t in tokens:
            name = t.group()
            if name in seen:
                self.error(lineno, t.start() + 1, f"variable {name!r} named twice in motion plan 'm'")
                self.m_bad = True
            seen.add(name)

    def waypoint(self, lineno: int, line: str, i: int) -> None:
        if self.m_vars is None:
            self.error(
                lineno,
                i + 1,
                "waypoint 'p' does not follow a motion plan 'm' line or another 'p' line",
            )
            return
        hash_at = line.find("#", i + 1)
        end = len(line) if hash_at < 0 else hash_at
        toks = list(_TOKEN.finditer(line, i + 1, end))
        k = len(self.m_vars)
        row: list[float] = []
        ok = True
        for t in toks:
            tok = t.group()
            if not _NUMBER.fullmatch(tok):
                self.error(lineno, t.start() + 1, f"malformed number {tok!r}")
                ok = False
                continue
            x = float(tok)
            if not math.isfinite(x):
                self.error(lineno, t.start() + 1, f"number {tok!r} is out of range; waypoints must be finite")
                ok = False
                continue
            row.append(x)
        if ok and len(toks) != k:
            self.error(
                lineno,
                i + 1,
                f"waypoint has {len(toks)} values but the motion plan 'm' on line {self.m_line} has {k} variables",
            )
            ok = False
        if not ok:
            self.m_bad = True
        elif not self.m_bad:
            self.m_rows.append(row)


#: Largest plan file :func:`parse_file` and :func:`parse_stream` read (bytes).
MAX_FILE_BYTES = 256 * 1024 * 1024


def parse_string(text: str, filename: str = "<string>") -> Plan:
    """Parse plan-file text.  Raises :class:`PlanFileError` on bad input."""
    if not isinstance(text, str):
        raise TypeError(f"plan-file text must be str, got {type(text).__name__}")
    return _Parser(filename).parse(text)


def _too_big(name: str) -> PlanFileError:
    return PlanFileError(
        name, 1, 1, f"plan file is larger than the maximum of {MAX_FILE_BYTES} bytes (planfile.MAX_FILE_BYTES)"
    )


def parse_stream(stream: IO, filename: str | None = None) -> Plan:
    """Parse a plan file from an open stream, text or binary (at most :data:`MAX_FILE_BYTES`)."""
    name = str(filename or getattr(stream, "name", None) or "<stream>")
    data = stream.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise _too_big(name)
    if isinstance(data, bytes):
        data = decode(data, name)
    return parse_string(data, filename=name)


def decode(data: bytes, filename: str) -> str:
    """Plan-file bytes as text; bytes that are not UTF-8 are a located PlanFileError."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = len(data[data.rfind(b"\n", 0, e.start) + 1 : e.start].decode("utf-8", "replace")) + 1
        raise PlanFileError(filename, line, col, "file is not UTF-8 text") from None


def read_bytes(path: str | os.PathLike[str], limit: int | None = None) -> bytes:
    """The bytes of a regular file of at most ``limit`` (default :data:`MAX_FILE_BYTES`) bytes.

    Devices, FIFOs, sockets and directories are refused at once (the file is opened
    without blocking and checked before anything is read); so is a file that is or
    grows larger than the limit: :class:`PlanFileError` at ``path:1:1``.  A file that
    cannot be opened (missing, no permission) is the ``OSError`` of ``open``.
    """
    p = os.fspath(path)
    limit = MAX_FILE_BYTES if limit is None else limit
    fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))  # OSError: missing, no permission
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise PlanFileError(p, 1, 1, "not a regular file (devices, FIFOs and directories are refused)")
        if st.st_size > limit:
            raise PlanFileError(p, 1, 1, f"file is larger than the maximum of {limit} bytes")
        chunks = []
        total = 0
        while True:
            chunk = os.read(fd, min(1 << 24, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise PlanFileError(p, 1, 1, f"file is larger than the maximum of {limit} bytes")
        return b"".join(chunks)
    finally:
        os.close(fd)


def parse_file(path: str | os.PathLike[str]) -> Plan:
    """Parse a plan file from a path (a regular file of at most :data:`MAX_FILE_BYTES` bytes).

    Too large, not a regular file or not UTF-8 is a PlanFileError; a file that cannot
    be opened is an ``OSError``.
    """
    p = os.fspath(path)
    return parse_string(decode(read_bytes(p), p), filename=p)


# --------------------------------------------------------------------------- writing


def _waypoint_text(w: np.ndarray) -> str:
    """``p`` lines of a waypoint block, shortest round-trip float text."""
    body = orjson.dumps(np.ascontiguousarray(w, dtype=np.float64), option=orjson.OPT_SERIALIZE_NUMPY).decode()
    # body is "[[x,y],[z,w]]"; TMKit's numbers have no "+" in the exponent
    return "p " + body[2:-2].replace("],[", "\np ").replace(",", " ").replace("e+", "e") + "\n"


def _chunks(plan: Plan, header: str | None) -> Iterable[str]:
    if header:
        for hl in header.split("\n"):
            hl = hl[:-1] if hl.endswith("\r") else hl
            if _BAD_CHAR.search(hl):
                raise ValueError(f"header line {hl!r} holds a control character; a plan file cannot")
            yield f"# {hl}\n" if hl else "#\n"
    for op in plan.ops:
        if isinstance(op, Action):
            yield f"a {op.text}\n"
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


_tmp_counter = 0
_tmp_lock = threading.Lock()


def write_file(plan: Plan, path: str | os.PathLike[str], header: str | None = None) -> None:
    """Write ``plan`` to ``path`` atomically (a temporary file renamed into place).

    On any failure the temporary file is removed and ``path`` is left as it was.
    """
    global _tmp_counter
    p = os.fspath(path)
    with _tmp_lock:
        _tmp_counter += 1
        tmp = f"{p}.tmp-{os.getpid()}-{_tmp_counter}"
    try:
        with open(tmp, "x", encoding="utf-8", newline="\n") as f:
            write(plan, f, header=header)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
