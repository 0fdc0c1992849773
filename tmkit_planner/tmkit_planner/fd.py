"""Fast Downward as the task layer's fast planner (ROS-free).

The SMT planner (:class:`tmkit_planner.task.SmtPlanner`) finds shortest plans,
which costs time on long problems.  :class:`FastDownwardPlanner` has the same
interface (``next_plan``, ``forbid``, ``stats``, ``problem``) and runs Fast
Downward (the ``up-fast-downward`` wheel's bundled driver, as a subprocess;
alias ``lama-first`` by default) on the grounded problem.  The grounded
problem is written (:mod:`tmkit_planner.fdtask`) as a SAS+ task directly (one binary variable per fluent,
disjunctive preconditions split into several operators), so Fast Downward's
translator does not run; when a split would be too large, or the goal is
disjunctive, it gets PDDL instead: fluents keep
their predicates (the objects become constants), every ground action is a
parameterless action, and
every learned constraint "not ``action`` in states matching ``context``" is
compiled into that action's precondition as ``(not (and context))``.  So the
task-motion loop's constraints keep working; plans are valid but not always
shortest.

:func:`make_task_planner` picks the planner: the SMT planner when shortest
plans are asked for (``optimal=True``), else Fast Downward.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

from . import defaults
from .fdtask import grounded_pddl, sas_task
from .task.model import Atom, GroundAction, TaskError, TaskProblem
from .task.smt import PartialState, SmtPlanner, TaskPlan

__all__ = [
    "AUTO_SMT_ACTIONS",
    "DEFAULT_ALIAS",
    "FastDownwardError",
    "FastDownwardPlanner",
    "FdStats",
    "driver_path",
    "grounded_pddl",
    "make_task_planner",
    "sas_task",
]

#: Fast Downward configuration used by default (greedy search, FF + landmarks).
DEFAULT_ALIAS = "lama-first"

# exit codes of the Fast Downward driver (driver/returncodes.py)
_SUCCESS = (0, 1, 2, 3)
_UNSOLVABLE = (10, 11)
_OUT_OF_TIME = (21, 23, 24)


class FastDownwardError(RuntimeError):
    """Fast Downward is missing or failed (its message names the exit code and output)."""


def driver_path() -> str:
    """Path of ``fast-downward.py`` inside the installed ``up-fast-downward`` wheel.

    The package itself is not imported (its ``__init__`` needs unified_planning)."""
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise FastDownwardError("Fast Downward is not installed (pip package up-fast-downward)")
    path = os.path.join(next(iter(spec.submodule_search_locations)), "downward", "fast-downward.py")
    if not os.path.isfile(path):
        raise FastDownwardError(f"the up-fast-downward package has no driver at {path}")
    return path


# --------------------------------------------------------------------------- the planner


@dataclass
class FdStats:
    """Statistics in the shape of :class:`tmkit_planner.task.SmtStats` (where they apply)."""

    horizon: int = 0  # length of the last plan
    solver_calls: int = 0  # Fast Downward runs
    solve_time: float = 0.0  # wall time in Fast Downward
    encode_time: float = 0.0  # writing the grounded PDDL
    constraints_learned: int = 0
    invariants: int = 0
    invariant_time: float = 0.0
    translator_runs: int = 0  # runs that needed Fast Downward's translator (PDDL input)


class FastDownwardPlanner:
    """Task planning by Fast Downward with the learned constraints compiled in.

    Same interface as :class:`~tmkit_planner.task.SmtPlanner`:
    :meth:`next_plan` returns a plan consistent with every constraint learned
    so far (``None`` when Fast Downward proves none exists), :meth:`forbid`
    adds a constraint.  ``alias``: a Fast Downward alias.  ``max_horizon`` is
    accepted for interface compatibility; Fast Downward's plans are not bounded
    by it.
    """

    def __init__(self, problem: TaskProblem, max_horizon: int = defaults.MAX_HORIZON, alias: str = DEFAULT_ALIAS):
        self.problem = problem
        self.max_horizon = max_horizon
        self.alias = alias
        self.stats = FdStats()
        self._forbidden: list[tuple[frozenset[Atom] | PartialState, int]] = []
        self._index = {a: i for i, a in enumerate(problem.actions)}
        self._driver = driver_path()

    #: Process group of the last Fast Downward run (gone once next_plan returns or raises).
    last_process_group: int | None = None

    def _started(self, pid: int) -> None:
        self.last_process_group = pid

    def forbid(self, state: frozenset[Atom] | PartialState, action: GroundAction) -> None:
        """Exclude ``action`` in ``state`` (a full state, or a :class:`PartialState`)."""
        ai = self._index[action]
        if not isinstance(state, PartialState):
            state = frozenset(state)
        self._forbidden.append((state, ai))
        self.stats.constraints_learned += 1

    def next_plan(
        self,
        deadline: float | None = None,
        on_horizon: Callable[[int], None] | None = None,
    ) -> TaskPlan | None:
        """A plan that respects every learned constraint, or None when there is
        none.  Raises TimeoutError past ``deadline`` (a ``time.monotonic()``
        value) and :class:`FastDownwardError` when Fast Downward fails."""
        if deadline is not None and time.monotonic() > deadline:
            raise TimeoutError("task planning timed out before Fast Downward started")
        t0 = time.perf_counter()
        sas = sas_task(self.problem, self._forbidden)
        if sas is not None:
            inputs = {"task.sas": sas[0]}
            index = sas[1]
        else:
            domain, prob, index = grounded_pddl(self.problem, self._forbidden)
            inputs = {"domain.pddl": domain, "problem.pddl": prob}
            self.stats.translator_runs += 1
        self.stats.encode_time += time.perf_counter() - t0
        if on_horizon:
            on_horizon(0)
        with tempfile.TemporaryDirectory(prefix="tmkit-fd-") as d:
            plan_path = os.path.join(d, "plan")
            paths = []
            for name, text in inputs.items():
                paths.append(os.path.join(d, name))
                with open(paths[-1], "w") as f:
                    f.write(text)
            timeout = None if deadline is None else max(0.05, deadline - time.monotonic())
            t0 = time.perf_counter()
            try:
                r = _run_driver(
                    [sys.executable, self._driver, "--plan-file", plan_path, "--alias", self.alias, *paths],
                    d,
                    timeout,
                    started=self._started,
                )
            except subprocess.TimeoutExpired:
                raise TimeoutError("task planning timed out in Fast Downward") from None
            finally:
                self.stats.solve_time += time.perf_counter() - t0
                self.stats.solver_calls += 1
            if r.returncode in _UNSOLVABLE:
                return None
            if r.returncode in _OUT_OF_TIME:
                raise TimeoutError(f"Fast Downward ran out of time (exit code {r.returncode})")
            if r.returncode not in _SUCCESS or not os.path.exists(plan_path):
                tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-8:])
                raise FastDownwardError(f"Fast Downward failed (exit code {r.returncode}):\n{tail}")
            with open(plan_path) as f:
                lines = [ln.strip() for ln in f if ln.strip().startswith("(")]
        actions = []
        for ln in lines:
            # "(a12)" from the grounded PDDL, "(stack b1 b2 12)" from the SAS+ task: the operator number is last
            word = ln.strip("()").split()[-1]
            k = word[1:] if word.startswith("a") else word
            if not k.isdigit() or int(k) >= len(index):
                raise FastDownwardError(f"Fast Downward's plan names an unknown action {ln!r}")
            actions.append(self.problem.actions[index[int(k)]])
        states = [self.problem.init]
        for a in actions:
            states.append(self.problem.apply(states[-1], a))  # raises if the plan were not valid
        if not self.problem.holds(self.problem.goal, states[-1]):
            raise FastDownwardError("Fast Downward's plan does not reach the goal")
        self.stats.horizon = len(actions)
        return TaskPlan(actions=actions, states=states, horizon=len(actions))


#: With ``optimal=None``, problems with at most this many ground actions get the
#: SMT planner (shortest plans, fast on small problems), larger ones Fast Downward.
AUTO_SMT_ACTIONS = 400


def _run_driver(
    cmd: list[str], cwd: str, timeout: float | None, started: Callable[[int], None] | None = None
) -> subprocess.CompletedProcess:
    """Run the Fast Downward driver in a process group of its own; on a timeout
    (or any interruption) the whole group goes, the search process included."""
    proc = subprocess.Popen(
        cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    if started is not None:
        started(proc.pid)
    try:
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    finally:
        # the driver has exited: nothing of its group may outlive it
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def make_task_planner(
    problem: TaskProblem,
    optimal: bool | None = False,
    max_horizon: int = defaults.MAX_HORIZON,
    alias: str = DEFAULT_ALIAS,
) -> SmtPlanner | FastDownwardPlanner:
    """The task planner to use: the SMT planner for shortest plans
    (``optimal=True``), else Fast Downward (the SMT planner when Fast
    Downward is not installed or the problem uses a construct it is not given).
    ``optimal=None``: the SMT planner up to :data:`AUTO_SMT_ACTIONS` ground
    actions, Fast Downward above."""
    if optimal is None:
        optimal = len(problem.actions) <= AUTO_SMT_ACTIONS
    if optimal:
        return SmtPlanner(problem, max_horizon=max_horizon)
    try:
        planner = FastDownwardPlanner(problem, max_horizon=max_horizon, alias=alias)
        grounded_pddl(problem)  # the constructs must be expressible
    except (FastDownwardError, TaskError):
        return SmtPlanner(problem, max_horizon=max_horizon)
    return planner
