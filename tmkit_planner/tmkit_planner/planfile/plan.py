"""The plan model: ops (:class:`Action`, :class:`MotionPlan`, :class:`Reparent`), :class:`Plan`,
and :class:`PlanFileError`, the located error of a plan file."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from .syntax import BAD_CHAR, BLANKS, NAME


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
    if not NAME.fullmatch(name):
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
        text = self.text.strip(BLANKS)
        if not text:
            raise ValueError("action text must not be empty (a plan file cannot hold an empty action)")
        bad = BAD_CHAR.search(text)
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
    (:mod:`tmkit_planner.planfile.interp`): quintic with velocities and accelerations,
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


Op = Action | MotionPlan | Reparent


@dataclass(frozen=True, slots=True)
class PlanSummary:
    """The counts of a plan, the one definition every command and node reports.

    A leading one-waypoint motion is the plan's start header (the configuration it
    starts from, :mod:`tmkit_planner.planfile.start`), not a motion of the plan: it is not
    counted in ``ops``, ``motion_plans`` or ``waypoints``; ``start_header`` says
    whether there is one.  Op *indices* (``op 4`` in messages and events) stay
    positions in the file, where a header is op 0.
    """

    ops: int
    actions: int
    motion_plans: int
    waypoints: int
    reparents: int
    start_header: bool = False

    def __str__(self) -> str:
        header = ", after a start header" if self.start_header else ""
        return (
            f"{self.ops} ops: {self.actions} actions, {self.motion_plans} motions, "
            f"{self.waypoints} waypoints, {self.reparents} reparents{header}"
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
        """The plan's counts (:class:`PlanSummary`: a start header is not counted)."""
        ops = self.ops
        first = ops[0] if ops else None
        header = isinstance(first, MotionPlan) and len(first) == 1
        if header:
            ops = ops[1:]
        mps = [op for op in ops if isinstance(op, MotionPlan)]
        return PlanSummary(
            ops=len(ops),
            actions=sum(isinstance(op, Action) for op in ops),
            motion_plans=len(mps),
            waypoints=sum(len(m) for m in mps),
            reparents=sum(isinstance(op, Reparent) for op in ops),
            start_header=header,
        )

    def configuration(self) -> dict[str, float]:
        """The configuration of a one-waypoint plan file (TMKit's ``-q q0.tmp``).

        Raises ValueError unless the plan is exactly one motion plan with one waypoint.
        """
        if len(self.ops) != 1 or not isinstance(self.ops[0], MotionPlan) or len(self.ops[0]) != 1:
            raise ValueError("a start-configuration plan file must hold exactly one 'm' line and one 'p' line")
        mp = self.ops[0]
        return dict(zip(mp.variables, mp.waypoints[0].tolist(), strict=True))
