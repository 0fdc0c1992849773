"""Task-layer benchmark: seeded random problems of several families, our task layer vs
Fast Downward (``lama-first``) on the same PDDL files, in the same run.

Families (``FAMILIES``): random blocks-world problems on the bundled ``blocks`` domain
with ``full`` goal states, the goal towers' ``on`` facts only, a ``partial`` goal (a
random half of the goal state's ``on``/``ontable`` facts) and one ``tower`` of every
block; ``tm-blocks`` (the bundled domain of blocks on named locations, random towers on
random locations); ``centers`` (the ``examples/tmkit_port`` domain: objects placed on the
centres of surfaces or on each other).  Sizes are numbers of blocks.

For each problem both planners run one after the other, the order alternating:
ours in this process (parsing, grounding, :func:`tmkit_planner.task.fd.make_task_planner`
and its first plan, every plan checked against the grounded problem; the one-time
imports are timed apart as ``first_call_s``), Fast Downward
as a process of its own (its driver: translator and search).  Each row reports the
worst problem of its size (the largest time ratio ours / Fast Downward), never a
median, and the worst length difference (ours - Fast Downward; <= 0 is no longer).
``cpu_ratio`` compares CPU time (ours: this process and the search processes it ran; Fast
Downward: its driver and the processes it ran): on a shared, loaded machine the wall
times of both swing by several times, their CPU times much less.
The seeds are fixed: the same problems every run.

:func:`run_process` (``tmkit bench task --process``) times both as processes instead:
``tmkit plan --domain D --problem P`` (start-up, imports and all) against Fast Downward's
driver, the way a user runs either.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import random
import resource
import signal
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

from ..task.fd import driver_path, make_task_planner, run_driver
from ..task.parsing import load_domain_file
from ..task.problems import parse_problem

#: problem families, in the order they are reported
FAMILIES = ("full", "on", "partial", "tower", "tm-blocks", "centers")
#: the goals of random blocks-world problems (:func:`random_problem`)
BLOCKS_GOALS = ("full", "on", "partial", "tower")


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
    """A random problem of the bundled ``blocks`` domain with ``n`` blocks in random towers.

    ``goal``: ``"on"`` (random goal towers' ``on`` facts), ``"full"`` (their ``on``,
    ``ontable`` and ``clear`` facts and ``handempty``: a complete state), ``"partial"``
    (a random half of their ``on`` and ``ontable`` facts) or ``"tower"`` (one tower of
    every block, in random order, as a complete state)."""
    if goal not in BLOCKS_GOALS:
        raise ValueError(f"goal must be one of {', '.join(BLOCKS_GOALS)}, got {goal!r}")
    rng = random.Random(seed * 1000 + n)
    blocks = [f"b{i}" for i in range(n)]
    init = _facts(_towers(rng, blocks), True)
    if goal == "tower":
        order = blocks[:]
        rng.shuffle(order)
        goal_towers = [order]
    else:
        goal_towers = _towers(rng, blocks)
    facts = _facts(goal_towers, False)
    if goal == "on":
        goal_facts = [f for f in facts if f.startswith("(on ")]
    elif goal == "partial":
        cand = [f for f in facts if not f.startswith("(clear ")]
        goal_facts = sorted(rng.sample(cand, max(1, len(cand) // 2)))
    else:
        goal_facts = [*facts, "(handempty)"]
    if not goal_facts:
        goal_facts = ["(on b1 b0)"]
    return (
        f"(define (problem bw-{n}-{seed}) (:domain blocks)\n (:objects {' '.join(blocks)} - block)\n"
        f" (:init {' '.join(init)})\n (:goal (and {' '.join(goal_facts)})))\n"
    )


def tm_blocks_problem(n: int, seed: int) -> str:
    """A random problem of the bundled ``tm-blocks`` domain: ``n`` blocks in random towers
    on ``n // 2 + 3`` locations; the goal: random towers, each on a given location."""
    rng = random.Random(seed * 1000 + n + 7)
    blocks = [f"b{i}" for i in range(n)]
    locs = [f"l{i}" for i in range(n // 2 + 3)]

    def place(towers: list[list[str]]) -> list[str]:
        where = rng.sample(locs, len(towers))
        out = []
        for t, loc in zip(towers, where, strict=True):
            out.append(f"(ontable {t[0]} {loc})")
            out += [f"(on {a} {b})" for b, a in itertools.pairwise(t)]
        return out, where

    def towers() -> list[list[str]]:
        while True:  # no more towers than locations
            t = _towers(rng, blocks)
            if len(t) <= len(locs):
                return t

    start = towers()
    init, used = place(start)
    init += [f"(clear {t[-1]})" for t in start] + [f"(clear {x})" for x in locs if x not in used] + ["(handempty)"]
    goal, _ = place(towers())
    return (
        f"(define (problem tmb-{n}-{seed}) (:domain tm-blocks)\n"
        f" (:objects {' '.join(blocks)} - block {' '.join(locs)} - location)\n"
        f" (:init {' '.join(init)})\n (:goal (and {' '.join(goal)})))\n"
    )


def centers_problem(n: int, seed: int) -> str:
    """A random problem of the ``centers`` example domain: ``n`` objects in random towers,
    each tower on the centre of a surface, as many free surfaces as objects; the goal:
    random towers (``on`` facts between objects)."""
    rng = random.Random(seed * 1000 + n + 13)
    blocks = [f"o{i}" for i in range(n)]
    start = _towers(rng, blocks)
    surfaces = [f"s{i}" for i in range(len(start) + n)]
    init = ["(handempty)"] + [f"(moveable {b})" for b in blocks] + [f"(surface {s})" for s in surfaces]
    for t, s in zip(start, surfaces, strict=False):
        init.append(f"(on {t[0]} {s})")
        init += [f"(on {a} {b})" for b, a in itertools.pairwise(t)]
        init.append(f"(clear {t[-1]})")
    init += [f"(centre-free {s})" for s in surfaces[len(start) :]]
    goal = [f"(on {a} {b})" for t in _towers(rng, blocks) for b, a in itertools.pairwise(t)]
    if not goal:
        goal = [f"(on {blocks[1]} {blocks[0]})"]
    return (
        f"(define (problem centers-{n}-{seed}) (:domain centers)\n"
        f" (:objects {' '.join(blocks + surfaces)} - thing)\n"
        f" (:init {' '.join(init)})\n (:goal (and {' '.join(goal)})))\n"
    )


def _examples_dir() -> Path | None:
    """The source tree's ``examples/`` (the bench runs from a checkout), or None."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "examples" / "tmkit_port" / "centers.pddl").is_file():
            return parent / "examples"
    return None


def family_domain(family: str) -> str:
    """Path of the PDDL domain of a family."""
    if family in BLOCKS_GOALS:
        return str(resources.files("tmkit_planner") / "domains" / "blocks.pddl")
    if family == "tm-blocks":
        return str(resources.files("tmkit_planner") / "domains" / "tm-blocks.pddl")
    if family == "centers":
        ex = _examples_dir()
        if ex is None:
            raise ValueError("the centers family needs the source tree's examples/tmkit_port/centers.pddl")
        return str(ex / "tmkit_port" / "centers.pddl")
    raise ValueError(f"unknown family {family!r} (families: {', '.join(FAMILIES)})")


def family_problem(family: str, n: int, seed: int) -> str:
    """The problem text of a family, size and seed."""
    if family in BLOCKS_GOALS:
        return random_problem(n, seed, family)
    if family == "tm-blocks":
        return tm_blocks_problem(n, seed)
    if family == "centers":
        return centers_problem(n, seed)
    raise ValueError(f"unknown family {family!r} (families: {', '.join(FAMILIES)})")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _fast_downward(domain: str, problem: str, timeout: float) -> tuple[float, int | None, float]:
    """Fast Downward's driver (``lama-first``) as a process: (wall s, plan length or None,
    CPU s of the driver and the processes it ran)."""
    with tempfile.TemporaryDirectory() as d:
        plan = os.path.join(d, "plan")
        c0 = _children_cpu()
        t0 = time.perf_counter()
        try:  # in a process group of its own: on a timeout its search process goes too
            run_driver(
                [sys.executable, driver_path(), "--plan-file", plan, "--alias", "lama-first", domain, problem],
                d,
                timeout,
            )
        except subprocess.TimeoutExpired:
            return timeout, None, _children_cpu() - c0
        wall = time.perf_counter() - t0
        cpu = _children_cpu() - c0
        if not os.path.exists(plan):
            return wall, None, cpu
        with open(plan) as f:
            return wall, sum(1 for line in f if line.startswith("(")), cpu


def _ours(dom, problem_text: str, timeout: float, planner: str = "default") -> tuple[float, int | None, str, float]:
    """Our task layer in this process: (s, plan length or None, route, CPU s of this
    process and of the search processes it ran)."""
    c0 = time.process_time() + _children_cpu()
    t0 = time.perf_counter()
    prob = parse_problem(dom, problem_text)
    tp = make_task_planner(prob, optimal=True if planner == "optimal" else None, max_horizon=200)
    try:
        plan = tp.next_plan(deadline=time.monotonic() + timeout)
    except TimeoutError:
        return timeout, None, getattr(tp, "route", "smt"), time.process_time() + _children_cpu() - c0
    t = time.perf_counter() - t0
    cpu = time.process_time() + _children_cpu() - c0
    if plan is not None:  # the plan must be valid: every action applicable, goal reached
        state = prob.init
        for a in plan.actions:
            state = prob.apply(state, a)
        if not prob.holds(prob.goal, state):
            raise AssertionError(f"the task layer's plan does not reach the goal of {problem_text[:60]!r}")
    return t, (len(plan.actions) if plan else None), getattr(tp, "route", "smt"), cpu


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


def parse_families(text: str) -> tuple[str, ...]:
    """``"all"`` or a comma-separated list of :data:`FAMILIES`."""
    if str(text).strip() in ("", "all"):
        return FAMILIES
    out = tuple(dict.fromkeys(x.strip() for x in str(text).split(",") if x.strip()))
    bad = [x for x in out if x not in FAMILIES]
    if bad or not out:
        raise ValueError(f"unknown families {', '.join(bad) or text!r}: choose from {', '.join(FAMILIES)} or all")
    return out


def run(
    sizes=tuple(range(4, 31)),
    problems_per_size: int = 2,
    timeout: float = 60.0,
    seed: int = 0,
    planner: str = "default",
    goal: str | None = None,
    families: tuple[str, ...] | None = None,
    progress=None,
) -> dict:
    """The benchmark; ``goal`` (a blocks-world goal kind) is the one-family form of ``families``;
    ``progress``: called with a line of text after each size."""
    if planner not in ("default", "optimal"):
        raise ValueError(f"planner must be 'default' or 'optimal', got {planner!r}")
    if families is None:
        families = (goal,) if goal is not None else FAMILIES
    for f in families:
        family_domain(f)  # fails early on an unknown or missing family
    load0 = os.getloadavg()
    result: dict = {"planner": planner, "families": list(families), "sizes": list(sizes)}
    # once per process: imports (Fast Downward's translator, the PDDL parser's grammar);
    # timed apart, the rows are the steady state of a long-lived planner
    t0 = time.perf_counter()
    _ours(load_domain_file(family_domain(families[0])), family_problem(families[0], 3, 999), timeout, planner)
    result["first_call_s"] = round(time.perf_counter() - t0, 3)
    worst: dict | None = None
    worst_len: dict | None = None
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        turn = 0
        for family in families:
            domain_path = family_domain(family)
            dom = load_domain_file(domain_path)
            rows = []
            for n in sizes:
                cases = []
                for k in range(problems_per_size):
                    text = family_problem(family, n, seed + k)
                    path = os.path.join(d, f"{family}_{n}_{k}.pddl")
                    with open(path, "w") as f:
                        f.write(text)
                    turn += 1
                    if turn % 2:
                        ours = _ours(dom, text, timeout, planner)
                        theirs = _fast_downward(domain_path, path, timeout)
                    else:
                        theirs = _fast_downward(domain_path, path, timeout)
                        ours = _ours(dom, text, timeout, planner)
                    cases.append({"seed": seed + k, "ours": ours, "fd": theirs})
                both = [c for c in cases if c["ours"][1] is not None and c["fd"][1] is not None]
                diffs = [c["ours"][1] - c["fd"][1] for c in both]
                w = max(cases, key=lambda c: c["ours"][0] / max(c["fd"][0], 1e-9))
                row = {
                    "blocks": n,
                    "tmkit_s": round(w["ours"][0], 3),
                    "fd_s": round(w["fd"][0], 3),
                    "ratio": round(w["ours"][0] / max(w["fd"][0], 1e-9), 2),
                    # where both finished (a killed search's CPU time is not counted)
                    "cpu_ratio": max((round(c["ours"][3] / max(c["fd"][2], 1e-9), 2) for c in both), default=None),
                    "tmkit_len": "/".join(str(c["ours"][1]) for c in cases),
                    "fd_len": "/".join(str(c["fd"][1]) for c in cases),
                    "len_diff": max(diffs) if diffs else None,
                    "solved": f"{sum(c['ours'][1] is not None for c in cases)}/{len(cases)}",
                    "route": "/".join(sorted({c["ours"][2] for c in cases})),
                    "worst_seed": w["seed"],
                }
                rows.append(row)
                if progress is not None:
                    progress(
                        f"{family} {n}: tmkit {row['tmkit_s']} s, Fast Downward {row['fd_s']} s, "
                        f"ratio {row['ratio']}, lengths {row['tmkit_len']} vs {row['fd_len']}"
                    )
                if worst is None or row["ratio"] > worst["ratio"]:
                    worst = {"family": family, **row}
                if diffs and (worst_len is None or max(diffs) > worst_len["len_diff"]):
                    worst_len = {"family": family, **row}
            result[family] = rows
    load1 = os.getloadavg()
    assert worst is not None
    result["worst_ratio"] = worst["ratio"]
    result["worst_case"] = (
        f"{worst['family']}, {worst['blocks']} blocks, seed {worst['worst_seed']}: "
        f"tmkit {worst['tmkit_s']} s, Fast Downward {worst['fd_s']} s, ratio {worst['ratio']}"
    )
    result["worst_cpu_ratio"] = max(
        (r["cpu_ratio"] for f in families for r in result[f] if r["cpu_ratio"] is not None), default=None
    )
    result["worst_len_diff"] = worst_len["len_diff"] if worst_len else None
    result["worst_len_case"] = (
        f"{worst_len['family']}, {worst_len['blocks']} blocks: tmkit {worst_len['tmkit_len']}, "
        f"Fast Downward {worst_len['fd_len']}"
        if worst_len
        else None
    )
    result["load_average"] = f"{load0[0]:.1f} at the start, {load1[0]:.1f} at the end ({os.cpu_count()} cpus)"
    result["wall_s"] = round(time.perf_counter() - started, 1)
    result["note"] = (
        "per size the worst problem: ratio = tmkit time / Fast Downward wall time on the same problem "
        "(tmkit in this process: parse, ground, plan; Fast Downward lama-first as a process: translate, search); "
        "cpu_ratio = the largest CPU-time ratio (tmkit: this process and its search processes; Fast Downward: "
        "its driver and the processes it ran), which a loaded machine distorts less; "
        "len_diff = the largest tmkit length - Fast Downward length (<= 0: never longer)"
    )
    return result


# --------------------------------------------------------------------------- both as processes


def tmkit_command() -> list[str]:
    """How the benchmark starts tmkit: the ``tmkit`` command on ``PATH`` (what a user runs),
    else ``python -m tmkit_cli``."""
    import shutil

    found = shutil.which("tmkit")
    return [found] if found else [sys.executable, "-m", "tmkit_cli"]


def _process_env() -> dict[str, str]:
    """The environment of tmkit's process: this one's, with Python's bytecode cache on
    (``PYTHONDONTWRITEBYTECODE`` unset), as in an installed package, whose modules pip compiles
    at install (Fast Downward's wheel comes compiled): with it set, every module of a symlinked
    build is compiled from source in every process."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _median_pair(pairs: list[tuple[tuple, tuple]]) -> tuple[tuple, tuple]:
    """The medians of several runs of tmkit's process and of Fast Downward's: each field's
    median over the runs (a plan length that is None in any run stays None, a failure)."""
    import statistics

    def med(runs: list[tuple]) -> tuple:
        out = []
        for i in range(len(runs[0])):
            vals = [r[i] for r in runs]
            if any(v is None for v in vals):
                out.append(None)
            elif all(isinstance(v, int) for v in vals):
                out.append(max(vals))  # a plan length: the longest
            else:
                out.append(statistics.median(vals))
        return tuple(out)

    return med([o for o, _ in pairs]), med([t for _, t in pairs])


def _tmkit_process(domain: str, problem: str, timeout: float) -> tuple[float, float | None, int | None, float]:
    """``tmkit plan --domain D --problem P`` as a process, the plan on its stdout: (wall s from
    the start to its exit, s from the start to its first byte of output or None, plan length
    or None, CPU s of it and the processes it ran)."""
    cmd = [*tmkit_command(), "plan", "--domain", domain, "--problem", problem, "--timeout", str(timeout)]
    c0 = _children_cpu()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, process_group=0, env=_process_env())
    assert proc.stdout is not None
    try:
        first = proc.stdout.read(1)
        t_first = time.perf_counter() - t0 if first else None
        rest = proc.stdout.read()
        proc.wait(timeout=timeout + 30)
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise
    wall = time.perf_counter() - t0
    cpu = _children_cpu() - c0
    if proc.returncode != 0:
        return wall, t_first, None, cpu
    text = (first + rest).decode()
    return wall, t_first, sum(1 for line in text.splitlines() if line.startswith("a ")), cpu


def run_process(
    sizes=(8, 12, 16, 20, 25, 30),
    problems_per_size: int = 2,
    timeout: float = 60.0,
    seed: int = 0,
    families: tuple[str, ...] | None = None,
    startup_runs: int = 5,
    progress=None,
    repeat: int = 1,
) -> dict:
    """``tmkit plan --domain D --problem P`` and Fast Downward's driver (``lama-first``), each
    as a process of its own, on the same problem files, one after the other (the order
    alternating), in the same run.  Per family and size the worst problem (largest wall-time
    ratio tmkit / Fast Downward) and the worst length difference; ``startup``: tmkit's start
    to its first output (the first byte of the plan) on a 3-block problem, ``startup_runs``
    times, the largest and the median.  With ``repeat`` > 1 each problem's pair runs that many
    times and the problem's figures are the medians over its pairs (its ratio the median of
    the pairs' ratios, each pair's two runs a few seconds apart)."""
    import statistics

    if families is None:
        families = FAMILIES
    for f in families:
        family_domain(f)
    load0 = os.getloadavg()
    result: dict = {"mode": "process", "tmkit_command": " ".join(tmkit_command()), "families": list(families)}
    result["sizes"] = list(sizes)
    started = time.perf_counter()
    worst: dict | None = None
    worst_len: dict | None = None
    with tempfile.TemporaryDirectory() as d:
        small = os.path.join(d, "startup.pddl")
        with open(small, "w") as f:
            f.write(random_problem(3, 999, "on"))
        firsts = []
        for _ in range(max(1, startup_runs)):
            _wall, t_first, _n, _cpu = _tmkit_process(family_domain("on"), small, timeout)
            firsts.append(t_first if t_first is not None else float("inf"))
        firsts.sort()
        result["startup_first_output_s"] = round(firsts[-1], 3)
        result["startup_first_output_median_s"] = round(firsts[len(firsts) // 2], 3)
        turn = 0
        for family in families:
            domain_path = family_domain(family)
            rows = []
            for n in sizes:
                cases = []
                for k in range(problems_per_size):
                    path = os.path.join(d, f"{family}_{n}_{k}.pddl")
                    with open(path, "w") as f:
                        f.write(family_problem(family, n, seed + k))
                    pairs = []
                    for _ in range(repeat):
                        turn += 1
                        if turn % 2:
                            ours = _tmkit_process(domain_path, path, timeout)
                            theirs = _fast_downward(domain_path, path, timeout)
                        else:
                            theirs = _fast_downward(domain_path, path, timeout)
                            ours = _tmkit_process(domain_path, path, timeout)
                        pairs.append((ours, theirs))
                    ours, theirs = _median_pair(pairs)
                    cases.append(
                        {
                            "seed": seed + k,
                            "ours": ours,
                            "fd": theirs,
                            "ratio": statistics.median(o[0] / max(t[0], 1e-9) for o, t in pairs),
                            "cpu_ratio": statistics.median(o[3] / max(t[2], 1e-9) for o, t in pairs),
                        }
                    )
                both = [c for c in cases if c["ours"][2] is not None and c["fd"][1] is not None]
                diffs = [c["ours"][2] - c["fd"][1] for c in both]
                w = max(cases, key=lambda c: c["ratio"])
                row = {
                    "blocks": n,
                    "tmkit_s": round(w["ours"][0], 3),
                    "fd_s": round(w["fd"][0], 3),
                    "ratio": round(w["ratio"], 2),
                    "cpu_ratio": max((round(c["cpu_ratio"], 2) for c in both), default=None),
                    "tmkit_first_output_s": None if w["ours"][1] is None else round(w["ours"][1], 3),
                    "tmkit_len": "/".join(str(c["ours"][2]) for c in cases),
                    "fd_len": "/".join(str(c["fd"][1]) for c in cases),
                    "len_diff": max(diffs) if diffs else None,
                    "solved": f"{sum(c['ours'][2] is not None for c in cases)}/{len(cases)}",
                    "worst_seed": w["seed"],
                }
                rows.append(row)
                if progress is not None:
                    progress(
                        f"{family} {n}: tmkit {row['tmkit_s']} s, Fast Downward {row['fd_s']} s, "
                        f"ratio {row['ratio']}, lengths {row['tmkit_len']} vs {row['fd_len']}"
                    )
                if worst is None or row["ratio"] > worst["ratio"]:
                    worst = {"family": family, **row}
                if diffs and (worst_len is None or max(diffs) > worst_len["len_diff"]):
                    worst_len = {"family": family, **row}
            result[family] = rows
    assert worst is not None
    load1 = os.getloadavg()
    result["worst_ratio"] = worst["ratio"]
    result["worst_case"] = (
        f"{worst['family']}, {worst['blocks']} blocks, seed {worst['worst_seed']}: "
        f"tmkit {worst['tmkit_s']} s, Fast Downward {worst['fd_s']} s, ratio {worst['ratio']}"
    )
    result["worst_cpu_ratio"] = max(
        (r["cpu_ratio"] for f in families for r in result[f] if r["cpu_ratio"] is not None), default=None
    )
    result["worst_len_diff"] = worst_len["len_diff"] if worst_len else None
    result["load_average"] = f"{load0[0]:.1f} at the start, {load1[0]:.1f} at the end ({os.cpu_count()} cpus)"
    result["wall_s"] = round(time.perf_counter() - started, 1)
    result["repeat"] = repeat
    result["note"] = (
        f"each problem's pair run {repeat} time(s), its figures the medians; "
        "both as processes (tmkit with Python's bytecode cache on, as Fast Downward's wheel has it), "
        "same problem files, same run: ratio = tmkit plan's wall time (start to exit) / "
        "Fast Downward's driver's (lama-first: translate, search), per size the worst problem; "
        "len_diff = the largest tmkit length - Fast Downward length (<= 0: never longer); "
        "startup_first_output_s: tmkit's start to the first byte of its plan on a 3-block problem (worst of the runs)"
    )
    return result
