"""Fast Downward as the task layer's fast planner (ROS-free).

The SMT planner (:class:`tmkit_planner.task.SmtPlanner`) finds shortest plans,
which costs time on long problems.  :class:`FastDownwardPlanner` has the same
interface (``next_plan``, ``forbid``, ``stats``, ``problem``) and runs Fast
Downward (the ``up-fast-downward`` wheel's bundled driver, as a subprocess;
alias ``lama-first`` by default) on the grounded problem.  The grounded
problem is written as a SAS+ task directly (one binary variable per fluent,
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
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from pddl.logic.base import And, Formula, Imply, Not, Or
from pddl.logic.predicates import EqualTo, Predicate

from .task.model import Atom, GroundAction, TaskError, TaskProblem, _atom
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


# --------------------------------------------------------------------------- grounded PDDL


def _lit(a: Atom) -> str:
    return "(" + " ".join(a) + ")"


def _fmt(f: Formula, fidx: dict[Atom, int], static_true: frozenset[Atom]) -> str | bool:
    """``f`` over the fluents (statics folded in); True/False when it is constant."""
    if isinstance(f, Predicate):
        a = _atom(f)
        if a in fidx:
            return _lit(a)
        return a in static_true
    if isinstance(f, EqualTo):
        return f.left.name == f.right.name
    if isinstance(f, Not):
        x = _fmt(f.argument, fidx, static_true)
        return (not x) if isinstance(x, bool) else f"(not {x})"
    if isinstance(f, (And, Or)):
        is_and = isinstance(f, And)
        parts = []
        for op in f.operands:
            x = _fmt(op, fidx, static_true)
            if isinstance(x, bool):
                if x != is_and:  # a false conjunct / a true disjunct decides
                    return x
                continue
            parts.append(x)
        if not parts:
            return is_and
        if len(parts) == 1:
            return parts[0]
        return f"({'and' if is_and else 'or'} {' '.join(parts)})"
    if isinstance(f, Imply):
        a = _fmt(Not(f.operands[0]), fidx, static_true)
        b = _fmt(f.operands[1], fidx, static_true)
        if a is True or b is True:
            return True
        if a is False:
            return b
        if b is False:
            return a
        return f"(or {a} {b})"
    raise TaskError(f"unsupported construct {type(f).__name__} ({f}) for Fast Downward")


def _context(state: frozenset[Atom] | PartialState, problem: TaskProblem, fidx: dict[Atom, int]) -> str | bool:
    """The conjunction a learned constraint's state stands for (True: every state)."""
    if isinstance(state, PartialState):
        true, false = state.true, state.false
    else:
        true = frozenset(state)
        false = frozenset(f for f in problem.fluents if f not in state)
    if any(a not in fidx and a not in problem.static_true for a in true) or any(
        a in problem.static_true for a in false
    ):
        return False  # asks for a fact that never holds (or one that always holds to be false): no state matches
    lits = [_lit(a) for a in sorted(true) if a in fidx]
    lits += [f"(not {_lit(a)})" for a in sorted(false) if a in fidx]
    if not lits:
        return True
    return lits[0] if len(lits) == 1 else f"(and {' '.join(lits)})"


def grounded_pddl(
    problem: TaskProblem,
    forbidden: Sequence[tuple[frozenset[Atom] | PartialState, int]] = (),
) -> tuple[str, str, list[int]]:
    """``(domain text, problem text, action index of each emitted action)``.

    ``forbidden``: learned constraints as ``(context, index into problem.actions)``.
    Emitted action ``a<k>`` is ``problem.actions[index[k]]``; actions whose
    precondition is constantly false, or that a constraint forbids everywhere,
    are left out.
    """
    fidx = {f: i for i, f in enumerate(problem.fluents)}
    extra: dict[int, list[str]] = {}
    never: set[int] = set()
    for state, ai in forbidden:
        c = _context(state, problem, fidx)
        if c is True:
            never.add(ai)
        elif c is not False:
            extra.setdefault(ai, []).append(f"(not {c})")
    acts, index = [], []
    for ai, a in enumerate(problem.actions):
        if ai in never:
            continue
        pre = _fmt(a.pre, fidx, problem.static_true)
        if pre is False:
            continue
        parts = ([] if pre is True else [pre]) + extra.get(ai, [])
        eff = [_lit(f) for f in sorted(a.add) if f in fidx]
        eff += [f"(not {_lit(f)})" for f in sorted(a.delete - a.add) if f in fidx]
        k = len(index)
        index.append(ai)
        pre_text = "(and)" if not parts else (parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})")
        acts.append(f" (:action a{k}\n  :parameters ()\n  :precondition {pre_text}\n  :effect (and {' '.join(eff)}))")
    # predicates keep their names and objects (untyped constants): Fast Downward's
    # invariant synthesis then finds the mutex groups it finds in the lifted task
    arity: dict[str, int] = {}
    for f in problem.fluents:
        arity.setdefault(f[0], len(f) - 1)
    preds = " ".join("(" + " ".join([p, *(f"?x{i}" for i in range(n))]) + ")" for p, n in sorted(arity.items()))
    consts = " ".join(sorted({o for f in problem.fluents for o in f[1:]}))
    domain = (
        "(define (domain grounded)\n (:requirements :strips :negative-preconditions :disjunctive-preconditions)\n"
        + (f" (:constants {consts})\n" if consts else "")
        + f" (:predicates {preds})\n"
        + "\n".join(acts)
        + ")\n"
    )
    goal = _fmt(problem.goal, fidx, problem.static_true)
    goal_text = None if goal is False else "(and)" if goal is True else goal
    init = " ".join(_lit(f) for f in problem.fluents if f in problem.init)
    prob = (
        "(define (problem grounded-problem) (:domain grounded)\n"
        f" (:init {init})\n (:goal {goal_text if goal_text is not None else '(or)'}))\n"
    )
    return domain, prob, index


# --------------------------------------------------------------------------- SAS+ directly

#: Most operators one ground action may become (disjunctions are split).
MAX_SPLIT = 64
#: Learned contexts of up to this many literals are split into operators; longer
#: ones (a full state) become a derived variable set by one axiom.
SPLIT_LITERALS = 3

_Term = dict  # fluent index -> required value (True: holds)


def _and_dnf(a: list[_Term], b: list[_Term], limit: int) -> list[_Term] | None:
    out: list[_Term] = []
    for x in a:
        for y in b:
            if any(y.get(k, v) != v for k, v in x.items()):
                continue  # contradictory
            out.append({**x, **y})
            if len(out) > limit:
                return None
    return out


def _dnf(f: Formula, fidx: dict[Atom, int], static_true: frozenset[Atom], neg: bool, limit: int) -> list[_Term] | None:
    """Disjunctive normal form of ``f`` (negated when ``neg``) over fluent
    indices; ``[{}]`` is true, ``[]`` false; None when it would exceed ``limit`` terms."""
    if isinstance(f, Predicate):
        a = _atom(f)
        if a in fidx:
            return [{fidx[a]: not neg}]
        return [{}] if (a in static_true) != neg else []
    if isinstance(f, EqualTo):
        return [{}] if (f.left.name == f.right.name) != neg else []
    if isinstance(f, Not):
        return _dnf(f.argument, fidx, static_true, not neg, limit)
    if isinstance(f, Imply):
        return _dnf(Or(Not(f.operands[0]), f.operands[1]), fidx, static_true, neg, limit)
    if isinstance(f, (And, Or)):
        conj = isinstance(f, And) != neg
        parts = [_dnf(op, fidx, static_true, neg, limit) for op in f.operands]
        if any(p is None for p in parts):
            return None
        if conj:
            acc: list[_Term] | None = [{}]
            for p in parts:
                acc = _and_dnf(acc, p, limit)  # type: ignore[arg-type]
                if acc is None:
                    return None
            return acc
        out = [t for p in parts for t in p]  # type: ignore[union-attr]
        return out if len(out) <= limit else None
    raise TaskError(f"unsupported construct {type(f).__name__} ({f}) for Fast Downward")


def sas_task(
    problem: TaskProblem,
    forbidden: Sequence[tuple[frozenset[Atom] | PartialState, int]] = (),
    limit: int = MAX_SPLIT,
) -> tuple[str, list[int]] | None:
    """The problem as a Fast Downward SAS+ task (one binary variable per fluent),
    learned constraints compiled into the operators' preconditions, and the
    action index of each operator; None when a precondition or the goal needs
    more than ``limit`` operators or a disjunctive goal (then
    :func:`grounded_pddl` and Fast Downward's translator are used instead)."""
    fidx = {f: i for i, f in enumerate(problem.fluents)}
    st = problem.static_true
    goal = _dnf(problem.goal, fidx, st, False, limit)
    if goal is None or len(goal) > 1:
        return None
    ctx: dict[int, list[list[tuple[int, bool]]]] = {}
    # contexts of more than SPLIT_LITERALS literals (a full state, typically), and
    # those that would split an action into more than ``limit`` operators, become
    # derived variables: an axiom sets "context j holds", the action requires it not to
    axioms: list[list[tuple[int, bool]]] = []
    blocked: dict[int, list[int]] = {}
    for state, ai in forbidden:
        if isinstance(state, PartialState):
            true, false = state.true, state.false
        else:
            true = frozenset(state)
            false = frozenset(f for f in problem.fluents if f not in state)
        if any(a not in fidx and a not in st for a in true) or any(a in st for a in false):
            continue  # matches no state
        lits = sorted([(fidx[a], True) for a in true if a in fidx] + [(fidx[a], False) for a in false if a in fidx])
        ctx.setdefault(ai, []).append(lits)  # type: ignore[arg-type]
    ops, index = [], []
    for ai, a in enumerate(problem.actions):
        terms = _dnf(a.pre, fidx, st, False, limit)
        if terms is None:
            return None
        for lits in ctx.get(ai, []):
            if len(lits) <= SPLIT_LITERALS:
                # not (l1 and ... and lk) = (not l1) or ... or (not lk); false when k = 0
                split = _and_dnf(terms, [{v: not val} for v, val in lits], limit)
                if split is not None:
                    terms = split
                    continue
            blocked.setdefault(ai, []).append(len(axioms))
            axioms.append(lits)
        if not terms:
            continue
        post = {fidx[f]: 0 for f in a.add if f in fidx}
        for f in a.delete:
            if f in fidx and fidx[f] not in post:
                post[fidx[f]] = 1
        name = " ".join([a.name, *a.args]) if a.args else a.name
        n_fl = len(problem.fluents)
        for t in terms:
            prevail = [(v, 0 if val else 1) for v, val in sorted(t.items()) if v not in post]
            prevail += [(n_fl + j, 1) for j in blocked.get(ai, [])]  # the derived "context j" is false
            effs = [(v, (0 if t[v] else 1) if v in t else -1, post[v]) for v in sorted(post)]
            lines = [f"begin_operator\n{name} {len(index)}\n{len(prevail)}"]
            lines += [f"{v} {x}" for v, x in prevail]
            lines.append(str(len(effs)))
            lines += [f"0 {v} {pre} {nv}" for v, pre, nv in effs]
            lines.append("1\nend_operator")
            ops.append("\n".join(lines))
            index.append(ai)
    n = len(problem.fluents)
    out = ["begin_version\n3\nend_version\nbegin_metric\n0\nend_metric", str(n + len(axioms))]
    for i, f in enumerate(problem.fluents):
        text = f"{f[0]}({', '.join(f[1:])})"
        out.append(f"begin_variable\nvar{i}\n-1\n2\nAtom {text}\nNegatedAtom {text}\nend_variable")
    for j in range(len(axioms)):  # derived, axiom layer 0, default value 1 (false)
        out.append(
            f"begin_variable\nctx{j}\n0\n2\nAtom learned-context-{j}()\nNegatedAtom learned-context-{j}()\nend_variable"
        )
    out.append("0")  # mutex groups (none given; the search does not need them)
    init_vals = ["0" if f in problem.init else "1" for f in problem.fluents] + ["1"] * len(axioms)
    out.append("begin_state\n" + "\n".join(init_vals) + "\nend_state")
    g = sorted(goal[0].items()) if goal else []
    if not goal:  # unsatisfiable goal: a goal on a variable no operator changes, opposite to the start
        return None
    out.append(f"begin_goal\n{len(g)}\n" + "".join(f"{v} {0 if val else 1}\n" for v, val in g) + "end_goal")
    out.append(str(len(ops)))
    out.extend(ops)
    out.append(str(len(axioms)))
    for j, lits in enumerate(axioms):
        body = "\n".join(f"{v} {0 if val else 1}" for v, val in lits)
        out.append(f"begin_rule\n{len(lits)}\n{body}\n{n + j} 1 0\nend_rule")
    return "\n".join(out) + "\n", index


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

    def __init__(self, problem: TaskProblem, max_horizon: int = 40, alias: str = DEFAULT_ALIAS):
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
    problem: TaskProblem, optimal: bool | None = False, max_horizon: int = 40, alias: str = DEFAULT_ALIAS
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
