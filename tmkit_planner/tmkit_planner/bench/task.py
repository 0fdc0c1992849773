"""Task-layer benchmark: seeded random 4-operator blocks-world problems, ours vs Fast Downward.

For each size (number of blocks) a few problems with random start and goal towers
are planned by our task layer and by Fast Downward (``up-fast-downward``, alias
``lama-first``) on the same PDDL files, in the same run.  Fast Downward runs as a
subprocess (its own driver): we report its wall time and the planner time it prints.

``planner``: ``"default"`` is what the task-motion loop uses without
``optimal`` (:func:`tmkit_planner.fd.make_task_planner`: Fast Downward on the
grounded problem with the learned constraints compiled in), ``"optimal"`` the
incremental SMT planner (shortest sequential plans).  Our time includes parsing
and grounding.  ``goal``: ``"full"`` (every ``on``/``ontable`` fact of the goal
towers: a complete goal state) or ``"on"`` (the ``on`` facts only).
"""

from __future__ import annotations

import itertools
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import resources

from ..fd import make_task_planner
from ..task.parsing import load_domain_file
from ..task.problems import parse_problem


def _towers(rng: random.Random, blocks: list[str]) -> list[list[str]]:
    order = blocks[:]
    rng.shuffle(order)
    towers: list[list[str]] = []
    for b in order:
        if towers and rng.random() < 0.6:
            rng.choice(towers).append(b)
        else:
            towers.append([b])
    return towers


def _facts(towers: list[list[str]], with_hand: bool) -> list[str]:
    out = []
    for t in towers:
        out.append(f"(ontable {t[0]})")
        out += [f"(on {a} {b})" for b, a in itertools.pairwise(t)]
        out.append(f"(clear {t[-1]})")
    if with_hand:
        out.append("(handempty)")
    return out


def random_problem(n: int, seed: int, goal: str = "on") -> str:
    """A random problem; ``goal``: ``"on"`` (the goal towers' ``on`` facts) or
    ``"full"`` (their ``on``, ``ontable`` and ``clear`` facts: a complete state)."""
    if goal not in ("on", "full"):
        raise ValueError(f"goal must be 'on' or 'full', got {goal!r}")
    rng = random.Random(seed * 1000 + n)
    blocks = [f"b{i}" for i in range(n)]
    init = _facts(_towers(rng, blocks), True)
    facts = _facts(_towers(rng, blocks), False)
    goal = [f for f in facts if f.startswith("(on ")] if goal == "on" else [*facts, "(handempty)"]
    goal_facts = goal
    if not goal_facts:
        goal_facts = ["(on b1 b0)"]
    return (
        f"(define (problem bw-{n}-{seed}) (:domain blocks)\n (:objects {' '.join(blocks)} - block)\n"
        f" (:init {' '.join(init)})\n (:goal (and {' '.join(goal_facts)})))\n"
    )


def _fast_downward(domain: str, problem: str, timeout: float) -> tuple[float, float | None, int | None]:
    """(wall s, planner s or None, plan length or None)."""
    import importlib.util

    # the driver script shipped inside the wheel (importing the package itself
    # would need unified_planning, which we do not use)
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("up-fast-downward is not installed")
    fd = os.path.join(next(iter(spec.submodule_search_locations)), "downward", "fast-downward.py")
    with tempfile.TemporaryDirectory() as d:
        plan = os.path.join(d, "plan")
        t0 = time.perf_counter()
        try:
            r = subprocess.run(
                [sys.executable, fd, "--plan-file", plan, "--alias", "lama-first", domain, problem],
                capture_output=True,
                text=True,
                timeout=timeout,
                cwd=d,
            )
        except subprocess.TimeoutExpired:
            return timeout, None, None
        wall = time.perf_counter() - t0
        m = re.search(r"Planner time: ([0-9.]+)s", r.stdout)
        length = None
        if os.path.exists(plan):
            with open(plan) as f:
                length = sum(1 for line in f if line.startswith("("))
        return wall, (float(m.group(1)) if m else None), length


def _ours(dom, problem_text: str, timeout: float, planner: str = "default") -> tuple[float, int | None]:
    t0 = time.perf_counter()
    prob = parse_problem(dom, problem_text)
    tp = make_task_planner(prob, optimal=(planner == "optimal"), max_horizon=200)
    try:
        plan = tp.next_plan(deadline=time.monotonic() + timeout)
    except TimeoutError:
        return timeout, None
    if plan is not None:  # the plan must be valid: every action applicable, goal reached
        state = prob.init
        for a in plan.actions:
            state = prob.apply(state, a)
        assert prob.holds(prob.goal, state)
    return time.perf_counter() - t0, (len(plan.actions) if plan else None)


def parse_sizes(text: str) -> tuple[int, ...]:
    """``"4-20"``, ``"4,6,8"`` or a mix (``"4-8,10,12"``) -> sizes."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if b < a:
                    raise ValueError
                out.extend(range(a, b + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise ValueError(f"bad size list {text!r}: expected numbers and ranges like 4-20,30") from None
    if not out or min(out) < 1:
        raise ValueError(f"bad size list {text!r}: sizes must be positive")
    return tuple(out)


def run(
    sizes=tuple(range(4, 21)),
    problems_per_size: int = 3,
    timeout: float = 60.0,
    seed: int = 0,
    planner: str = "default",
    goal: str = "full",
) -> dict:
    if planner not in ("default", "optimal"):
        raise ValueError(f"planner must be 'default' or 'optimal', got {planner!r}")
    domain_path = str(resources.files("tmkit_planner") / "domains" / "blocks.pddl")
    dom = load_domain_file(domain_path)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            ours_t, fd_t, fd_pt, ours_len, fd_len, solved = [], [], [], [], [], 0
            ours_len_all: list[int | None] = []
            fd_len_all: list[int | None] = []
            for k in range(problems_per_size):
                text = random_problem(n, seed + k, goal)
                path = os.path.join(d, f"p{n}_{k}.pddl")
                with open(path, "w") as f:
                    f.write(text)
                t, length = _ours(dom, text, timeout, planner)
                ours_t.append(t)
                if length is not None:
                    solved += 1
                w, pt, fl = _fast_downward(domain_path, path, timeout)
                ours_len_all.append(length)
                fd_len_all.append(fl)
                fd_t.append(w)
                if pt is not None:
                    fd_pt.append(pt)
                if length is not None and fl is not None:  # lengths compared where both solved
                    ours_len.append(length)
                    fd_len.append(fl)
            rows.append(
                {
                    "blocks": n,
                    "problems": problems_per_size,
                    "ours_solved": solved,
                    "ours_median_s": round(statistics.median(ours_t), 4),
                    "fd_median_wall_s": round(statistics.median(fd_t), 4),
                    "fd_median_planner_s": round(statistics.median(fd_pt), 4) if fd_pt else None,
                    "ours_mean_length": round(statistics.mean(ours_len), 2) if ours_len else None,
                    "fd_mean_length": round(statistics.mean(fd_len), 2) if fd_len else None,
                    "ours_lengths": ours_len_all,
                    "fd_lengths": fd_len_all,
                    "ratio_vs_fast_downward": round(statistics.median(ours_t) / statistics.median(fd_t), 3),
                }
            )
    return {
        "planner": planner,
        "goal": goal,
        "rows": rows,
        "ratio_vs_fast_downward": round(statistics.median(r["ratio_vs_fast_downward"] for r in rows), 3),
        "max_ratio_vs_fast_downward": max(r["ratio_vs_fast_downward"] for r in rows),
        "note": "ratio = our median time (a timeout counts as the time limit) / Fast Downward's median wall "
        "time (lama-first, subprocess); mean lengths over the problems both solved",
    }
