"""The incremental SMT planner (TMKit's task layer) over a grounded problem."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from .. import defaults
from .formula import AND, EQ, IMPLY, NOT, OR, Formula
from .formula import text as formula_text
from .grounded import Atom, GroundAction, Record, TaskError, TaskProblem
from .mutex import mutex_pairs

if TYPE_CHECKING:
    from typing import ClassVar


class _DeferredZ3:
    """``z3`` until its first use: Fast Downward plans most problems, and a planning process
    that never builds an SMT planner need not import Z3 (0.03-0.06 s of its start).  The first
    attribute asked for imports it and puts the module itself in this module's ``z3``."""

    def __getattr__(self, name: str):
        import z3 as real

        globals()["z3"] = real
        return getattr(real, name)


z3 = _DeferredZ3()


class PartialState(Record):
    """A learned constraint's context that fixes only some fluents (``true`` ones and
    ``false`` ones); ``PartialState()`` matches every state."""

    __slots__ = ("false", "true")
    _fields = ("true", "false")
    _defaults: ClassVar[dict] = {"true": frozenset(), "false": frozenset()}
    _frozen = True

    true: frozenset[Atom]
    false: frozenset[Atom]

    def __bool__(self) -> bool:
        return bool(self.true or self.false)


class TaskPlan(Record):
    _fields = ("actions", "states", "horizon")

    actions: list[GroundAction]
    states: list[frozenset[Atom]]  # states[0] = init, states[i+1] after actions[i]
    horizon: int


class SmtStats(Record):
    _fields = (
        "horizon",
        "solver_calls",
        "solve_time",
        "encode_time",
        "constraints_learned",
        "invariants",
        "invariant_time",
    )
    _defaults = dict.fromkeys(_fields, 0) | {"solve_time": 0.0, "encode_time": 0.0, "invariant_time": 0.0}

    horizon: int
    solver_calls: int
    solve_time: float
    encode_time: float
    constraints_learned: int
    invariants: int  # h^2 mutex pairs asserted (0 until the horizon reaches invariants_from)
    invariant_time: float  # computing and asserting them (already part of encode_time)


class SmtPlanner:
    """Incremental SMT planner over a grounded :class:`TaskProblem` (TMKit's task layer).

    ``logic`` selects the Z3 solver (``"QF_FD"``, its SAT core, by default);
    From horizon ``invariants_from`` on (None: never) the h^2 mutexes of
    :func:`mutex_pairs` are asserted at every step.
    ``next_plan()`` returns the shortest plan not excluded by learned constraints,
    deepening the horizon as needed; ``forbid(state, action)`` excludes an action
    in a state at every step, in the same solver.
    """

    def __init__(
        self,
        problem: TaskProblem,
        max_horizon: int = defaults.MAX_HORIZON,
        logic: str = "QF_FD",
        invariants_from: int | None = 10,
    ):
        self.problem = problem
        self.max_horizon = max_horizon
        self.invariants_from = invariants_from
        self.mutexes: list[tuple[Atom, Atom]] = []
        self._mutex_tpl: z3.BoolRef | None = None
        # QF_FD: Z3's incremental SAT core (Boolean + pseudo-Boolean constraints), several
        # times faster than the general SMT core on these encodings; "" = the default solver
        self.solver = z3.SolverFor(logic) if logic else z3.Solver()
        self.stats = SmtStats()
        self._fidx = {f: i for i, f in enumerate(problem.fluents)}
        self._F: list[list[z3.BoolRef]] = []
        self._A: list[list[z3.BoolRef]] = []
        self._goal_lits: dict[int, z3.BoolRef] = {}
        self._learned: list[tuple[frozenset[Atom], int]] = []
        self._adders: dict[Atom, list[int]] = {f: [] for f in problem.fluents}
        self._deleters: dict[Atom, list[int]] = {f: [] for f in problem.fluents}
        for i, a in enumerate(problem.actions):
            for f in a.add:
                self._adders[f].append(i)
            for f in a.delete:
                self._deleters[f].append(i)
        t0 = time.perf_counter()
        self._add_state_vars()
        for f, v in zip(problem.fluents, self._F[0], strict=True):
            self.solver.add(v if f in problem.init else z3.Not(v))
        self.horizon = 0
        self.stats.encode_time += time.perf_counter() - t0

    # -- encoding
    def _add_state_vars(self) -> None:
        t = len(self._F)
        self._F.append([z3.Bool(f"f{t}_{'_'.join(f)}") for f in self.problem.fluents])

    def _formula(self, f: Formula, t: int) -> z3.BoolRef:
        tag = f[0]
        if type(tag) is str:
            if f in self._fidx:
                return self._F[t][self._fidx[f]]
            return z3.BoolVal(f in self.problem.static_true)
        if tag == EQ:
            return z3.BoolVal(f[1] == f[2])
        if tag == NOT:
            return z3.Not(self._formula(f[1], t))
        if tag == AND:
            return z3.And([self._formula(x, t) for x in f[1:]]) if len(f) > 1 else z3.BoolVal(True)
        if tag == OR:
            return z3.Or([self._formula(x, t) for x in f[1:]]) if len(f) > 1 else z3.BoolVal(False)
        if tag == IMPLY:
            return z3.Implies(self._formula(f[1], t), self._formula(f[2], t))
        raise TaskError(f"unsupported construct ({formula_text(f)})")

    def _state_is(self, state: frozenset[Atom] | PartialState, t: int) -> z3.BoolRef:
        if isinstance(state, PartialState):
            lits = [self._F[t][self._fidx[f]] for f in state.true if f in self._fidx]
            lits += [z3.Not(self._F[t][self._fidx[f]]) for f in state.false if f in self._fidx]
            return z3.And(lits) if lits else z3.BoolVal(True)
        return z3.And([v if f in state else z3.Not(v) for f, v in zip(self.problem.fluents, self._F[t], strict=True)])

    def _transition_template(self) -> z3.BoolRef:
        """The transition constraints over placeholder variables, built once.

        Each new step is a ``z3.substitute`` of this template (one call into Z3),
        which is much faster than building the step's terms from Python again.
        """
        if self._template is not None:
            return self._template
        k = len(self.problem.fluents)
        F0 = [z3.Bool(f"__f0_{i}") for i in range(k)]
        F1 = [z3.Bool(f"__f1_{i}") for i in range(k)]
        acts = [z3.Bool(f"__a_{j}") for j in range(len(self.problem.actions))]
        self._tpl_vars = (F0, F1, acts)
        saved = self._F
        self._F = [F0]  # _formula() reads state variables of step 0 from here
        parts: list[z3.BoolRef] = []
        if acts:
            parts.append(z3.PbEq([(a, 1) for a in acts], 1))
        else:
            parts.append(z3.BoolVal(False))
        for a, v in zip(self.problem.actions, acts, strict=True):
            parts.append(z3.Implies(v, self._formula(a.pre, 0)))
            for f in a.add:
                parts.append(z3.Or(z3.Not(v), F1[self._fidx[f]]))
            for f in a.delete:
                parts.append(z3.Or(z3.Not(v), z3.Not(F1[self._fidx[f]])))
        for f, i in self._fidx.items():
            adders = [acts[j] for j in self._adders[f]]
            deleters = [acts[j] for j in self._deleters[f]]
            parts.append(z3.Or(F0[i], z3.Not(F1[i]), *adders))
            parts.append(z3.Or(z3.Not(F0[i]), F1[i], *deleters))

        self._F = saved
        self._template = z3.And(parts)
        return self._template

    _template: z3.BoolRef | None = None

    def _add_step(self) -> None:
        """Add the transition from step t = horizon to t + 1."""
        t = self.horizon
        self._add_state_vars()
        acts = [z3.Bool(f"a{t}_{a.name}_{'_'.join(a.args)}") for a in self.problem.actions]
        self._A.append(acts)
        tpl = self._transition_template()
        F0, F1, A = self._tpl_vars
        pairs = (
            list(zip(F0, self._F[t], strict=True))
            + list(zip(F1, self._F[t + 1], strict=True))
            + list(zip(A, acts, strict=True))
        )
        self.solver.add(z3.substitute(tpl, *pairs) if pairs else tpl)
        if self._mutex_tpl is not None:
            self._add_invariants(t + 1)
        for state, ai in self._learned:
            self.solver.add(z3.Not(z3.And(self._state_is(state, t), acts[ai])))
        self.horizon = t + 1

    def _enable_invariants(self) -> None:
        """Compute the h^2 mutexes and assert them at every step, present and future.

        Done once the search gets past ``invariants_from`` steps: short problems do not
        pay for it, long ones prove too-short horizons unsatisfiable much faster."""
        t0 = time.perf_counter()
        self.mutexes = mutex_pairs(self.problem)
        self._transition_template()  # defines the placeholder variables
        F1 = self._tpl_vars[1]
        idx = self._fidx
        clauses = [z3.Or(z3.Not(F1[idx[p]]), z3.Not(F1[idx[q]])) for p, q in self.mutexes]
        self._mutex_tpl = z3.And(clauses) if clauses else z3.BoolVal(True)
        for t in range(1, self.horizon + 1):
            self._add_invariants(t)
        self.stats.invariants = len(self.mutexes)
        # part of encode_time: the caller (next_plan) times the whole set-up step
        self.stats.invariant_time += time.perf_counter() - t0

    def _add_invariants(self, t: int) -> None:
        assert self._mutex_tpl is not None
        F1 = self._tpl_vars[1]
        self.solver.add(z3.substitute(self._mutex_tpl, *zip(F1, self._F[t], strict=True)) if F1 else self._mutex_tpl)

    def _goal_lit(self, h: int) -> z3.BoolRef:
        if h not in self._goal_lits:
            g = z3.Bool(f"goal_at_{h}")
            self.solver.add(z3.Implies(g, self._formula(self.problem.goal, h)))
            self._goal_lits[h] = g
        return self._goal_lits[h]

    # -- search
    def forbid(self, state: frozenset[Atom] | PartialState, action: GroundAction) -> None:
        """Exclude ``action`` in symbolic ``state`` at every step (a learned constraint).

        ``state`` is a full state, or a :class:`PartialState` naming only the
        fluents the failure depends on."""
        ai = self.problem.actions.index(action)
        if not isinstance(state, PartialState):
            state = frozenset(f for f in state if f in self._fidx)
        self._learned.append((state, ai))
        self.stats.constraints_learned += 1
        for t in range(self.horizon):
            self.solver.add(z3.Not(z3.And(self._state_is(state, t), self._A[t][ai])))

    # a learned constraint's state is matched on the fluents it names only: an
    # empty state forbids the action everywhere

    def next_plan(
        self,
        deadline: float | None = None,
        on_horizon: Callable[[int], None] | None = None,
    ) -> TaskPlan | None:
        """The shortest plan consistent with everything learned, or None when none
        exists up to ``max_horizon``.  Raises TimeoutError past ``deadline``
        (a ``time.monotonic()`` value)."""
        h = self._first_open_horizon()
        while h <= self.max_horizon:
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"task planning timed out at horizon {h}")
            t0 = time.perf_counter()
            if self._mutex_tpl is None and self.invariants_from is not None and h >= self.invariants_from:
                self._enable_invariants()
            while self.horizon < h:
                self._add_step()
            g = self._goal_lit(h)
            self.stats.encode_time += time.perf_counter() - t0
            if on_horizon:
                on_horizon(h)
            # set on every check: a limit from an earlier call must not carry over
            self._set_timeout(None if deadline is None else max(1, int((deadline - time.monotonic()) * 1000)))
            t0 = time.perf_counter()
            res = self.solver.check(g)
            self.stats.solve_time += time.perf_counter() - t0
            self.stats.solver_calls += 1
            self.stats.horizon = h
            if res == z3.sat:
                self._open_horizon = h
                return self._extract(self.solver.model(), h)
            if res == z3.unknown:
                raise TimeoutError(f"task planning timed out at horizon {h} ({self.solver.reason_unknown()})")
            h += 1
            self._open_horizon = h
        return None

    _open_horizon = 0

    #: Z3's "no time limit" value of the ``timeout`` parameter (ms).
    NO_TIMEOUT_MS = 4294967295

    def _set_timeout(self, ms: int | None) -> None:
        """Limit the next solver check to ``ms`` milliseconds (None: no limit)."""
        self.solver_timeout_ms = self.NO_TIMEOUT_MS if ms is None else int(ms)
        self.solver.set("timeout", self.solver_timeout_ms)

    solver_timeout_ms: int = NO_TIMEOUT_MS

    def _first_open_horizon(self) -> int:
        return self._open_horizon

    def _extract(self, model: z3.ModelRef, h: int) -> TaskPlan:
        actions: list[GroundAction] = []
        for t in range(h):
            chosen = [
                a
                for a, v in zip(self.problem.actions, self._A[t], strict=True)
                if z3.is_true(model.eval(v, model_completion=True))
            ]
            actions.append(chosen[0])
        states = [self.problem.init]
        for a in actions:
            states.append(self.problem.apply(states[-1], a))
        if not self.problem.holds(self.problem.goal, states[-1]):  # pragma: no cover - encoding bug guard
            raise AssertionError("SMT plan does not reach the goal")
        return TaskPlan(actions=actions, states=states, horizon=h)
