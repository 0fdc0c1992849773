"""Fast Downward as the task layer's fast planner (ROS-free).

The SMT planner (:class:`tmkit_planner.task.SmtPlanner`) finds shortest plans,
which costs time on long problems.  :class:`FastDownwardPlanner` has the same
interface (``next_plan``, ``forbid``, ``stats``, ``problem``) and runs Fast
Downward (the ``up-fast-downward`` wheel's bundled driver, as a subprocess;
alias ``lama-first`` by default) on the grounded problem.  The grounded
problem is written (:mod:`tmkit_planner.task.fdtask`) as a SAS+ task directly (one binary variable per fluent,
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
import time
from collections.abc import Callable

from .. import defaults
from .fdtask import FdTranslation, grounded_pddl, op_key, sas_task
from .grounded import Atom, GroundAction, Record, TaskError, TaskProblem
from .plans import PlanChecker
from .smt import PartialState, SmtPlanner, TaskPlan

__all__ = [
    "DEFAULT_ALIAS",
    "LAMA_FIRST",
    "SMT_REPLAN_STEPS",
    "FastDownwardError",
    "FastDownwardPlanner",
    "FdStats",
    "driver_path",
    "grounded_pddl",
    "make_task_planner",
    "sas_task",
    "search_binary",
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

#: Fast Downward's ``lama-first`` alias (driver/aliases.py), run by the search binary directly.
LAMA_FIRST = (
    "let(hlm, eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),pref=false),"
    "cost_type=one),let(hff, eval_modify_costs(ff(),cost_type=one),"
    "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))"
)

#: The anytime part of Fast Downward's ``lama`` alias (its weighted-A* iterations, unit
#: costs), bounded by the best plan so far: every plan it writes is shorter than the last.
LAMA_IMPROVE = (
    "let(hlm, landmark_sum(lm_reasonable_orders_hps(lm_rhw()),pref=false),let(hff, ff(),"
    "iterated([lazy_wastar([hff,hlm],preferred=[hff,hlm],w=5),lazy_wastar([hff,hlm],preferred=[hff,hlm],w=3),"
    "lazy_wastar([hff,hlm],preferred=[hff,hlm],w=2),lazy_wastar([hff,hlm],preferred=[hff,hlm],w=1)],"
    "repeat_last=true,bound={bound})))"
)

#: search configurations by alias: these run the search binary on our own task file
SEARCH_CONFIGS = {"lama-first": LAMA_FIRST}


#: With ``replan_shortest``, plans after a learned constraint are made shortest by the SMT
#: planner when (plan length x ground actions) is at most this: measured, the SMT planner
#: needs about 1 s for a 20-step plan over 144 ground actions (8 blocks); it deepens from
#: the shortest horizon, so its cost follows the length of the plan it finds.
SMT_REPLAN_STEPS = 6000


def search_binary() -> str:
    """Path of Fast Downward's search binary inside the up-fast-downward wheel."""
    path = os.path.join(os.path.dirname(driver_path()), "builds", "release", "bin", "downward")
    if not os.path.isfile(path):
        raise FastDownwardError(f"the up-fast-downward package has no search binary at {path}")
    return path


class FdStats(Record):
    """Statistics in the shape of :class:`tmkit_planner.task.SmtStats` (where they apply)."""

    _fields = (
        "horizon",
        "solver_calls",
        "solve_time",
        "encode_time",
        "constraints_learned",
        "invariants",
        "invariant_time",
        "translator_runs",
        "route",
        "eliminated",
        "improvements",
    )
    _defaults = dict.fromkeys(_fields, 0) | {"solve_time": 0.0, "encode_time": 0.0, "invariant_time": 0.0, "route": ""}

    horizon: int  # length of the last plan
    solver_calls: int  # Fast Downward runs
    solve_time: float  # wall time in Fast Downward's search
    encode_time: float  # translating the problem and writing the task
    constraints_learned: int
    invariants: int  # finite-domain variables of the translated task
    invariant_time: float  # Fast Downward's translator (part of encode_time)
    translator_runs: int  # runs of Fast Downward's translator
    route: str  # "translator", "sas" (binary SAS+ of our grounding) or "pddl" (grounded PDDL)
    eliminated: int  # actions removed from Fast Downward's plans by action elimination
    improvements: int  # shorter plans found by improve()


class FastDownwardPlanner:
    """Task planning by Fast Downward with the learned constraints compiled in.

    Same interface as :class:`~tmkit_planner.task.SmtPlanner`:
    :meth:`next_plan` returns a plan consistent with every constraint learned
    so far (``None`` when Fast Downward proves none exists), :meth:`forbid`
    adds a constraint; :meth:`improve` looks for a shorter one while time allows.

    Route (chosen once per problem, deterministically): Fast Downward's own
    translator, run in this process on the lifted domain and the problem (its
    invariant synthesis gives finite-domain variables); learned constraints go
    into the translated task as derived variables, so the translator runs once.
    When the translator cannot take the problem: the grounded problem written as
    a binary SAS+ task (:func:`~tmkit_planner.task.fdtask.sas_task`), else as grounded
    PDDL.  The search binary runs as a subprocess (``lama-first``); its plan is
    shortened by greedy action elimination and checked against the grounded
    problem.  ``alias``: another Fast Downward alias runs through its driver.
    ``max_horizon`` is accepted for interface compatibility; Fast Downward's
    plans are not bounded by it.
    """

    #: the routes, in the order they are tried
    ROUTES = ("translator", "sas", "pddl")

    def __init__(
        self,
        problem: TaskProblem,
        max_horizon: int = defaults.MAX_HORIZON,
        alias: str = DEFAULT_ALIAS,
        route: str | None = None,
        replan_shortest: bool = False,
    ):
        if route is not None and route not in self.ROUTES:
            raise ValueError(f"route must be one of {', '.join(self.ROUTES)}, got {route!r}")
        self.problem = problem
        self.max_horizon = max_horizon
        self.alias = alias
        #: once constraints are learned, plans come from :meth:`shortest` where the SMT
        #: planner is cheap (see :data:`SMT_REPLAN_STEPS`)
        self.replan_shortest = replan_shortest
        self.stats = FdStats()
        self._forbidden: list[tuple[frozenset[Atom] | PartialState, int]] = []
        self._index = {a: i for i, a in enumerate(problem.actions)}
        self._driver = driver_path()
        self._translation: FdTranslation | None = None
        self._route: str | None = route
        #: the last plan :meth:`next_plan` or :meth:`improve` returned
        self.best: TaskPlan | None = None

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
        tr = self._translation
        if tr is not None and tr.needs_unimportant(state):
            self._translation = None  # translated again, keeping every variable
            self._keep_unimportant = True
        if self.best is not None and not PlanChecker(self.problem, self._forbidden[-1:]).states(self.best.actions):
            self.best = None
        self.proven_shortest = False

    _keep_unimportant = False

    @property
    def route(self) -> str:
        """How the problem reaches Fast Downward ("translator", "sas" or "pddl"); fixed by the problem."""
        if self._route is None:
            self._prepare()
        assert self._route is not None
        return self._route

    def _prepare(self) -> None:
        """Choose the route (once) and translate the problem when the route needs it."""
        if self._route == "sas" and not self.stats.route and sas_task(self.problem) is None:
            self._route = "pddl"  # a task the binary SAS+ encoding cannot write (an 'or' goal)
        if self._route in ("sas", "pddl") or (self._route == "translator" and self._translation is not None):
            self.stats.route = self._route
            return
        t0 = time.perf_counter()
        try:
            self._translation = FdTranslation(self.problem, keep_unimportant=self._keep_unimportant)
            self._route = "translator"
            self.stats.translator_runs += 1
            self.stats.invariants = sum(1 for x in self._translation.sas.variables.axiom_layers if x == -1)
        except TaskError:
            if self._route == "translator":
                raise
            self._route = "sas" if sas_task(self.problem) is not None else "pddl"
        finally:
            dt = time.perf_counter() - t0
            self.stats.invariant_time += dt
            self.stats.encode_time += dt
        self.stats.route = self._route

    def _inputs(self) -> tuple[dict[str, str], Callable[[str], int | None]]:
        """Input files for Fast Downward and the map from a plan line to an action index."""
        self._prepare()
        t0 = time.perf_counter()
        try:
            if self._route == "translator":
                assert self._translation is not None
                if any(self._translation.needs_unimportant(c) for c, _ in self._forbidden):
                    self._keep_unimportant = True
                    self._translation = None
                    self._prepare()
                    assert self._translation is not None
                tr = self._translation
                return {"task.sas": tr.task_text(self._forbidden)}, lambda ln: tr.action_of_text.get(op_key(ln))
            if self._route == "sas":
                sas = sas_task(self.problem, self._forbidden)
                if sas is not None:
                    index = sas[1]
                    return {"task.sas": sas[0]}, lambda ln: _numbered(ln, index)
            domain, prob, index = grounded_pddl(self.problem, self._forbidden)
            self.stats.translator_runs += 1
            return {"domain.pddl": domain, "problem.pddl": prob}, lambda ln: _numbered(ln, index)
        finally:
            self.stats.encode_time += time.perf_counter() - t0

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
        inputs, action_of = self._inputs()
        if on_horizon:
            on_horizon(0)
        config = SEARCH_CONFIGS.get(self.alias) if "task.sas" in inputs else None
        plans = self._run(inputs, deadline, config, anytime=False)
        if plans is None:
            return None
        plan = self._plan(plans[-1], action_of)
        self.best = plan
        self.proven_shortest = False
        if (
            self.replan_shortest
            and self._forbidden
            and len(plan.actions) * len(self.problem.actions) <= SMT_REPLAN_STEPS
        ):
            # a learned constraint sends lama-first on detours; a shortest plan around it
            # costs the SMT planner little on a problem this small
            shorter = self.shortest(deadline if deadline is not None else time.monotonic() + 60.0)
            if shorter is not None:
                return shorter
        return self.best

    def improve(self, deadline: float) -> TaskPlan | None:
        """A plan shorter than the last one returned, respecting every learned constraint,
        found before ``deadline`` (a ``time.monotonic()`` value) by Fast Downward's anytime
        search (the weighted-A* iterations of its ``lama`` alias, bounded by the current
        length); None when none was found in time.  A plan found becomes the new best.
        Without a plan so far this is :meth:`next_plan`."""
        if self.best is None:
            try:
                return self.next_plan(deadline=deadline)
            except TimeoutError:
                return None
        if not self.best.actions or time.monotonic() >= deadline:
            return None
        inputs, action_of = self._inputs()
        if "task.sas" not in inputs:
            return None
        config = LAMA_IMPROVE.format(bound=len(self.best.actions))
        try:
            plans = self._run(inputs, deadline, config, anytime=True)
        except TimeoutError:
            return None
        if not plans:
            return None
        plan = self._plan(plans[-1], action_of)
        if len(plan.actions) >= len(self.best.actions):
            return None
        self.best = plan
        self.stats.improvements += 1
        return plan

    def shortest(self, deadline: float) -> TaskPlan | None:
        """A shortest plan, by the SMT planner (every learned constraint replayed into it),
        searching only horizons below the current plan's length: a shorter plan, which
        becomes the new best, or None.  None with :attr:`proven_shortest` set means the
        current plan is a shortest one; without it, the deadline (a ``time.monotonic()``
        value) came first."""
        if self.best is None:
            self.improve(deadline)
            if self.best is None:
                return None
        if self.proven_shortest or not self.best.actions:
            self.proven_shortest = True
            return None
        smt = SmtPlanner(self.problem, max_horizon=len(self.best.actions) - 1)
        for state, ai in self._forbidden:
            smt.forbid(state, self.problem.actions[ai])
        t0 = time.perf_counter()
        try:
            plan = smt.next_plan(deadline=deadline)
        except TimeoutError:
            return None
        finally:
            self.stats.solve_time += time.perf_counter() - t0
            self.stats.solver_calls += 1
        if plan is None:
            self.proven_shortest = True
            return None
        self.best = plan
        self.proven_shortest = True  # the SMT planner's plans are the shortest
        self.stats.improvements += 1
        self.stats.horizon = len(plan.actions)
        return plan

    #: the current best plan is a shortest one (shown by :meth:`shortest`)
    proven_shortest: bool = False

    def _run(
        self, inputs: dict[str, str], deadline: float | None, config: str | None, anytime: bool
    ) -> list[list[str]] | None:
        """Run Fast Downward; the plans it wrote (each a list of action lines; the last is
        the best), None when it proved there is none.  With ``anytime`` the run is
        stopped at ``deadline`` and the plans written so far are kept."""
        with _scratch_dir() as d:
            plan_path = os.path.join(d, "plan")
            paths = []
            for name, text in inputs.items():
                paths.append(os.path.join(d, name))
                with open(paths[-1], "w") as f:
                    f.write(text)
            if config is not None:
                cmd = [search_binary(), "--search", config, "--internal-plan-file", plan_path]
                stdin = paths[0]
            else:
                cmd = [sys.executable, self._driver, "--plan-file", plan_path, "--alias", self.alias, *paths]
                stdin = None
            timeout = None if deadline is None else max(0.05, deadline - time.monotonic())
            t0 = time.perf_counter()
            timed_out = False
            try:
                r = run_driver(cmd, d, timeout, started=self._started, stdin=stdin)
            except subprocess.TimeoutExpired:
                if not anytime:
                    raise TimeoutError("task planning timed out in Fast Downward") from None
                timed_out = True
                r = None
            finally:
                self.stats.solve_time += time.perf_counter() - t0
                self.stats.solver_calls += 1
            files = sorted(
                (f for f in os.listdir(d) if f == "plan" or (f.startswith("plan.") and f[5:].isdigit())),
                key=lambda f: int(f[5:]) if "." in f else 0,
            )
            plans = []
            for name in files:
                with open(os.path.join(d, name)) as f:
                    lines = [ln.strip() for ln in f if ln.strip().startswith("(")]
                plans.append(lines)
        if timed_out or (r is not None and r.returncode in (*_SUCCESS, 12, 13) and anytime):
            return plans
        assert r is not None
        if r.returncode in _UNSOLVABLE:
            return None
        if r.returncode in _OUT_OF_TIME:
            raise TimeoutError(f"Fast Downward ran out of time (exit code {r.returncode})")
        if r.returncode not in _SUCCESS or not plans:
            tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-8:])
            raise FastDownwardError(f"Fast Downward failed (exit code {r.returncode}):\n{tail}")
        return plans

    def _plan(self, lines: list[str], action_of: Callable[[str], int | None]) -> TaskPlan:
        actions = []
        for ln in lines:
            k = action_of(ln)
            if k is None:
                raise FastDownwardError(f"Fast Downward's plan names an unknown action {ln!r}")
            actions.append(self.problem.actions[k])
        checker = PlanChecker(self.problem, self._forbidden)
        if checker.states(actions) is None:
            raise FastDownwardError("Fast Downward's plan is not valid for the grounded problem")
        short = checker.shorten(actions)
        self.stats.eliminated += len(actions) - len(short)
        states = checker.states(short)
        assert states is not None  # action elimination keeps a plan valid
        self.stats.horizon = len(short)
        return TaskPlan(actions=short, states=states, horizon=len(short))


@contextlib.contextmanager
def _scratch_dir():
    """A new private directory (mode 0700) for one Fast Downward run, removed with what the run
    left in it: ``tempfile.TemporaryDirectory`` without importing ``tempfile`` (with ``shutil``,
    ``random`` and the compression modules, a tenth of a small task plan's start)."""
    base = os.environ.get("TMPDIR") or "/tmp"
    for _ in range(100):
        d = os.path.join(base, f"tmkit-fd-{os.urandom(6).hex()}")
        try:
            os.mkdir(d, 0o700)
            break
        except FileExistsError:
            continue
        except OSError:  # no usable TMPDIR: the standard library's search of a directory
            import tempfile

            d = tempfile.mkdtemp(prefix="tmkit-fd-")
            break
    else:
        raise FileExistsError(f"no new directory for Fast Downward under {base}")
    try:
        yield d
    finally:
        try:
            with os.scandir(d) as it:
                entries = list(it)
            for e in entries:
                if e.is_dir(follow_symlinks=False):
                    import shutil

                    shutil.rmtree(e.path, ignore_errors=True)
                else:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(e.path)
            os.rmdir(d)
        except OSError:
            import shutil

            shutil.rmtree(d, ignore_errors=True)


def _numbered(line: str, index: list[int]) -> int | None:
    """ "(a12)" from the grounded PDDL, "(stack b1 b2 12)" from the SAS+ task: the operator number is last."""
    word = line.strip("()").split()[-1]
    k = word[1:] if word.startswith("a") else word
    if not k.isdigit() or int(k) >= len(index):
        return None
    return index[int(k)]


def run_driver(
    cmd: list[str],
    cwd: str,
    timeout: float | None,
    started: Callable[[int], None] | None = None,
    stdin: str | None = None,
) -> subprocess.CompletedProcess:
    """Run Fast Downward (its driver or its search binary, ``stdin`` a file to read) in a
    process group of its own; on a timeout (or any interruption) the whole group goes,
    the search process included."""
    with contextlib.ExitStack() as stack:
        inp = stack.enter_context(open(stdin)) if stdin is not None else subprocess.DEVNULL
        # a process group of its own in the caller's session: killable as a group, and
        # scheduled with the caller (the kernel's autogroups share the CPU by session)
        proc = subprocess.Popen(
            cmd, cwd=cwd, stdin=inp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, process_group=0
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
    optimal: bool | None = None,
    max_horizon: int = defaults.MAX_HORIZON,
    alias: str = DEFAULT_ALIAS,
) -> SmtPlanner | FastDownwardPlanner:
    """The task planner to use.

    ``optimal=True``: the SMT planner (shortest plans, proven).  Otherwise
    (``False`` or ``None``): :class:`FastDownwardPlanner`, whose first plan
    comes from Fast Downward's translator and ``lama-first``; on every family and
    size ``tmkit bench task`` measures, that is the fastest way to a first plan
    (the SMT planner is slower from 3 blocks on, see docs/task-planning.md), and
    its plans, after action elimination, are never longer than Fast Downward's
    own.  Shorter plans come from its :meth:`~FastDownwardPlanner.improve`
    (Fast Downward's anytime search) and
    :meth:`~FastDownwardPlanner.shortest` (the SMT planner, bounded by the
    current length: a proof when it finds nothing shorter).  With ``optimal=None``
    the plans after a learned constraint are made shortest that way when the
    problem is small (:data:`SMT_REPLAN_STEPS`): lama-first goes around a forbidden
    state on detours, the SMT planner finds another shortest plan.  The choice
    depends on ``optimal`` and on what is installed only, never on timing:
    the same problem always gets the same planner.  Without Fast Downward, the
    SMT planner.
    """
    if optimal:
        return SmtPlanner(problem, max_horizon=max_horizon)
    try:
        return FastDownwardPlanner(problem, max_horizon=max_horizon, alias=alias, replan_shortest=optimal is None)
    except FastDownwardError:
        return SmtPlanner(problem, max_horizon=max_horizon)
