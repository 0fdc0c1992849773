"""What a planning or checking request may ask for (ROS-free).

A request reaches the planner from any DDS peer, so it can name neither an
arbitrary file nor an unbounded amount of work:

* **Files.** Files named in a request (scene, domain; the URDF, SRDF and meshes
  of a scene sent as YAML text) are read only under the *allowed roots*, fixed
  when the node starts (parameter ``allowed_roots``; by default the bundled
  scenes and domains, example-robot-data, the ``share`` directories of the
  ament/ROS package paths, plus the files the node's own parameters name).  Any
  other file is refused with one message (:data:`scene.REFUSED_MESSAGE`) before
  anything about it is looked at, so the answer does not tell whether it
  exists.  Semantics plug-ins are code and come only from node parameters.
* **Work.** Every bound of :class:`RequestLimits` is refused with a message naming
  the request field.

:class:`RequestRefused` carries the field and the message.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources

import numpy as np

from .. import defaults
from .. import scene as _scene
from ..checker.budget import op_lines_over, ops_refusal
from ..planfile.plan import MotionPlan

__all__ = ["RequestGuard", "RequestLimits", "RequestRefused", "default_roots", "nesting_depth"]


class RequestRefused(ValueError):
    """A request field is out of bounds or names a file the planner may not read."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


@dataclass(frozen=True)
class RequestLimits:
    """Bounds of one request (documented in the README, "RequestLimits of requests")."""

    #: planning timeout, seconds (0 = the node's default; anything else in (0, max])
    max_timeout: float = defaults.MAX_TIMEOUT
    #: PDDL goal formula text, characters
    max_goal_chars: int = 64 * 1024
    #: PDDL problem or domain text, characters
    max_pddl_chars: int = 1024 * 1024
    #: nesting of parentheses in a goal, problem or domain
    max_formula_depth: int = 64
    #: scene YAML text sent in a request, characters
    max_scene_chars: int = 1024 * 1024
    #: plan-file text sent to CheckPlan, characters
    max_plan_chars: int = defaults.MAX_PLAN_CHARS
    #: finest checking resolution (radians, max-norm between checked states)
    min_resolution: float = defaults.MIN_CHECK_RESOLUTION
    #: states one CheckPlan may check at its resolution
    max_check_states: int = 200_000
    #: ops of one plan sent to CheckPlan
    max_plan_ops: int = defaults.MAX_PLAN_OPS
    #: CPU time of one CheckPlan's check, seconds of the checking thread's CPU time
    max_check_cpu: float = defaults.CHECK_CPU_LIMIT
    #: joints in a request's start state
    max_start_joints: int = 1000
    #: executor speed scale range (as the executor's ``speed_scale`` parameter)
    min_speed_scale: float = defaults.MIN_SPEED_SCALE
    max_speed_scale: float = defaults.MAX_SPEED_SCALE


def nesting_depth(text: str) -> int:
    """Deepest nesting of parentheses in ``text`` (comments included, which only over-counts)."""
    parens = re.sub(r"[^()]", "", text)
    if not parens:
        return 0
    steps = np.frombuffer(parens.encode("ascii"), dtype=np.uint8)
    return int(np.cumsum(np.where(steps == 40, 1, -1)).max(initial=0))


def default_roots() -> list[str]:
    """The directories requests may read by default (bundled data and package share dirs)."""
    roots = [
        str(resources.files("tmkit_planner") / "scenes"),
        str(resources.files("tmkit_planner") / "domains"),
    ]
    roots.extend(_scene.package_dirs())
    return roots


def _no_nul(field: str, text: str) -> None:
    at = text.find("\0")
    if at >= 0:
        raise RequestRefused(field, f"contains a NUL character at offset {at}")


class RequestGuard:
    """Decides which files a request may name and whether its fields are within bounds.

    ``roots`` are directories (everything under them may be read); ``files`` are
    single files (the node's own parameters).  Paths are compared after resolving
    symbolic links and ``..``, so neither leads out of a root.
    """

    def __init__(self, roots: Iterable[str] = (), files: Iterable[str] = (), limits: RequestLimits | None = None):
        self.limits = limits or RequestLimits()
        self.roots = tuple(dict.fromkeys(os.path.realpath(r) for r in roots if r))
        self.files = frozenset(os.path.realpath(f) for f in files if f)

    # ------------------------------------------------------------------ files
    def allows(self, path: str | os.PathLike[str]) -> bool:
        """True when ``path`` is one of the allowed files or lies under an allowed root."""
        real = os.path.realpath(os.fspath(path))
        if real in self.files:
            return True
        return any(real == root or real.startswith(root.rstrip(os.sep) + os.sep) for root in self.roots)

    def file(self, field: str, path: str | os.PathLike[str]) -> str:
        """``path`` itself when it may be read; otherwise :class:`RequestRefused` (one message for all)."""
        if not self.allows(path):
            raise RequestRefused(field, _scene.REFUSED_MESSAGE)
        return os.fspath(path)

    # ------------------------------------------------------------------ fields
    def text(self, field: str, text: str, max_chars: int, depth: bool = False) -> None:
        _no_nul(field, text)
        if len(text) > max_chars:
            raise RequestRefused(field, f"is {len(text)} characters long, more than the maximum of {max_chars}")
        if depth:
            d = nesting_depth(text)
            if d > self.limits.max_formula_depth:
                raise RequestRefused(
                    field, f"nests parentheses {d} deep, more than the maximum of {self.limits.max_formula_depth}"
                )

    def timeout(self, timeout: float, field: str = "timeout") -> None:
        lim = self.limits.max_timeout
        if not isinstance(timeout, (int, float)) or math.isnan(timeout) or timeout < 0 or timeout > lim:
            raise RequestRefused(
                field, f"must be 0 (the node's default) or a number of seconds in (0, {lim:g}], got {timeout!r}"
            )

    def start(self, start: Mapping[str, float], field: str = "start") -> None:
        if len(start) > self.limits.max_start_joints:
            raise RequestRefused(
                field, f"names {len(start)} joints, more than the maximum of {self.limits.max_start_joints}"
            )
        for name, v in start.items():
            _no_nul(f"{field}.name", name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise RequestRefused(f"{field}.position", f"joint {name[:64]!r} has a non-finite position {v!r}")

    def plan_request(
        self, domain: str, problem: str, goal: str, scene: str, start: Mapping[str, float], timeout: float
    ) -> None:
        """Bounds of a PlanTask request (files are checked where they are resolved)."""
        lim = self.limits
        self.text("goal", goal, lim.max_goal_chars, depth=True)
        self.text("problem", problem, lim.max_pddl_chars, depth=True)
        self.text("domain", domain, lim.max_pddl_chars, depth=domain.lstrip().startswith("("))
        self.text("scene", scene, lim.max_scene_chars)
        self.start(start)
        self.timeout(timeout)

    def resolution(self, resolution: float, field: str = "resolution") -> None:
        lim = self.limits.min_resolution
        if (
            not isinstance(resolution, (int, float))
            or math.isnan(resolution)
            or resolution < 0
            or math.isinf(resolution)
        ):
            raise RequestRefused(
                field, f"must be 0 (the default) or a finite number >= {lim:g} rad, got {resolution!r}"
            )
        if 0 < resolution < lim:
            raise RequestRefused(field, f"{resolution:g} rad is finer than the minimum of {lim:g} rad")

    def plan_text_ops(self, text: str, field: str = "plan_file") -> None:
        """Before parsing: refused when ``text`` has more op lines than :attr:`RequestLimits.max_plan_ops`."""
        why = op_lines_over(text, field, self.limits.max_plan_ops)
        if why is not None:
            raise RequestRefused(field, why.removeprefix(f"{field}: "))

    def plan_ops(self, plan, field: str = "plan_file") -> None:
        """Refused when ``plan`` has more ops than :attr:`RequestLimits.max_plan_ops`."""
        why = ops_refusal(len(plan.ops), field, self.limits.max_plan_ops)
        if why is not None:
            raise RequestRefused(field, why.removeprefix(f"{field}: "))

    def check_states(self, plan, resolution: float, field: str = "plan_file") -> int:
        """States a check of ``plan`` at ``resolution`` visits (an upper estimate); refused over the budget."""
        total = 0
        for op in plan:
            if isinstance(op, MotionPlan):
                w = op.waypoints
                total += len(w)
                if len(w) > 1:
                    steps = np.abs(np.diff(w, axis=0)).max(axis=1) / resolution
                    total += int(np.ceil(steps).sum())
            if total > self.limits.max_check_states:
                raise RequestRefused(
                    field,
                    f"checking it at {resolution:g} rad takes more than {self.limits.max_check_states} states "
                    "(the budget of one request); use a coarser resolution or a shorter plan",
                )
        return total

    def speed_scale(self, scale: float, field: str = "speed_scale") -> None:
        lo, hi = self.limits.min_speed_scale, self.limits.max_speed_scale
        if scale == 0:
            return  # 0 means the default
        if not isinstance(scale, (int, float)) or not math.isfinite(scale) or not lo <= scale <= hi:
            raise RequestRefused(field, f"must be 0 (the default) or in [{lo:g}, {hi:g}], got {scale!r}")


def nul_refusal(fields: Mapping[str, str]) -> str | None:
    """For clients: a message naming the first field holding a NUL (ROS strings end there), or None."""
    for name, value in fields.items():
        at = value.find("\0") if isinstance(value, str) else -1
        if at >= 0:
            return (
                f"{name} contains a NUL character at offset {at}: ROS strings end at NUL, "
                "so the node would receive only the text before it; remove it"
            )
    return None
