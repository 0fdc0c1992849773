"""The work one plan check may do: ops per plan and CPU time, and stopping a check early.

A check request reaches the planner or the executor from any DDS peer, so its work is
bounded: at most :data:`~tmkit_planner.defaults.MAX_PLAN_OPS` ops per plan
(:func:`ops_refusal`, :func:`op_lines_over`) and at most
:data:`~tmkit_planner.defaults.CHECK_CPU_LIMIT` seconds of the checking thread's CPU time
(:class:`CheckBudget`).  A :class:`CheckBudget` is what a walker calls before each op
(:func:`~tmkit_planner.checker.check_plan_with` and the executor's schedule and path check
take it as ``stop``): it raises :class:`CheckBudgetExceeded` when the CPU time is spent
and :class:`CheckCanceled` as soon as its ``cancel`` says so.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable

from .. import defaults

__all__ = [
    "CheckBudget",
    "CheckBudgetExceeded",
    "CheckCanceled",
    "CheckStopped",
    "op_lines_over",
    "ops_refusal",
]

#: A line that starts an op statement (``a``, ``m`` or ``r`` then a blank, after leading blanks).
#: Every such line is an op or a parse error, so their count is a lower bound of the ops.
_OP_LINE = re.compile(r"^[ \t]*[amr][ \t]", re.MULTILINE)
#: Wall seconds between two looks at the CPU clock (reading it costs about as much as an action
#: op, so it is read when this much time passed on the cheap wall clock, not before every op).
CLOCK_PERIOD = 0.01


def ops_refusal(n_ops: int, field: str = "plan_file", limit: int = defaults.MAX_PLAN_OPS) -> str | None:
    """Why a plan of ``n_ops`` ops is refused (more than ``limit``), or None."""
    if n_ops <= limit:
        return None
    return (
        f"{field}: has {n_ops} ops, more than the maximum of {limit} of one plan "
        "(tmkit_planner.defaults.MAX_PLAN_OPS); split it into shorter plans"
    )


def op_lines_over(text: str, field: str = "plan_file", limit: int = defaults.MAX_PLAN_OPS) -> str | None:
    """Before parsing: why plan-file ``text`` is refused because it has more than ``limit`` lines
    that start an op (each is an op or a parse error), or None.  Stops counting at ``limit`` + 1,
    so a huge text is refused without being parsed."""
    for k, _ in enumerate(_OP_LINE.finditer(text)):
        if k >= limit:
            return (
                f"{field}: has more than {limit} op statements, the maximum of one plan "
                "(tmkit_planner.defaults.MAX_PLAN_OPS); split it into shorter plans"
            )
    return None


class CheckStopped(Exception):
    """A check stopped before its end (``op_index``: the op it was about to check)."""

    def __init__(self, message: str, op_index: int):
        super().__init__(message)
        self.message = message
        self.op_index = op_index


class CheckCanceled(CheckStopped):
    """The check was canceled (a cancel request, the node shutting down)."""


class CheckBudgetExceeded(CheckStopped):
    """The check used up its CPU time (:data:`~tmkit_planner.defaults.CHECK_CPU_LIMIT`)."""


class CheckBudget:
    """The CPU time a check may take on its thread, and an optional cancel.

    Call it (``budget(op_index)``) before each op of the check: it raises
    :class:`CheckCanceled` when ``cancel()`` is true (looked at every call) and
    :class:`CheckBudgetExceeded` once the calling thread has used more than ``cpu_limit``
    seconds of CPU time since its first call (its CPU clock is read when
    :data:`CLOCK_PERIOD` has passed since the last reading).  ``n_ops`` (optional) is quoted in the messages; ``what``
    names the work.  One budget may span several phases of one check (the executor's
    schedule, then its path check), all on the same thread.
    """

    def __init__(
        self,
        cpu_limit: float = defaults.CHECK_CPU_LIMIT,
        cancel: Callable[[], bool] | None = None,
        what: str = "checking the plan",
        n_ops: int | None = None,
        canceled_message: str = "the check was canceled",
    ):
        if not cpu_limit > 0:
            raise ValueError(f"cpu_limit must be a positive number of seconds, got {cpu_limit!r}")
        self.cpu_limit = float(cpu_limit)
        self.cancel = cancel
        self.what = what
        self.n_ops = n_ops
        self.canceled_message = canceled_message
        self._t0: float | None = None  # the thread's CPU time at the first call
        self._next = 0.0  # perf_counter() value of the next CPU clock reading

    def used(self) -> float:
        """CPU seconds the calling thread has used since the first call (0 before it)."""
        return 0.0 if self._t0 is None else time.thread_time() - self._t0

    def __call__(self, op_index: int) -> None:
        if self.cancel is not None and self.cancel():
            raise CheckCanceled(f"{self.canceled_message} (at op {op_index}{self._of()})", op_index)
        now = time.perf_counter()
        if self._t0 is None:
            self._t0, self._next = time.thread_time(), now + CLOCK_PERIOD
            return
        if now < self._next:
            return
        self._next = now + CLOCK_PERIOD
        if time.thread_time() - self._t0 > self.cpu_limit:
            raise CheckBudgetExceeded(
                f"{self.what} took more than {self.cpu_limit:g} s of CPU time, the limit of one check "
                f"(tmkit_planner.defaults.CHECK_CPU_LIMIT), and stopped at op {op_index}{self._of()}; "
                "send a shorter plan",
                op_index,
            )

    def _of(self) -> str:
        return "" if self.n_ops is None else f" of {self.n_ops}"
