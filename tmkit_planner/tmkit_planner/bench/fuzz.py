"""Fuzzing the plan-file parser and the scene loader (ROS-free).

Each case is a mutation of a valid input (characters inserted, deleted or
replaced from a palette of troublemakers, lines duplicated or swapped, values
replaced by huge, non-finite or mistyped ones).  An outcome is ``ok`` (the input
parsed and passed the round-trip checks), ``rejected`` (a PlanFileError /
SceneError with a location) or ``defect`` (anything else: another exception, a
round trip that changed the plan, the bulk and exact paths disagreeing, an
error without location).  The test suite runs a bounded campaign with fixed
seeds; ``make fuzz`` (``python -m tmkit_planner.bench.fuzz``) runs a long one and
prints the counts by outcome.
"""

from __future__ import annotations

import argparse
import random
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from .. import planfile as pf
from .. import scene as sc

__all__ = ["Campaign", "fuzz_planfile", "fuzz_scene", "main"]

_PALETTE = [
    *list("amprp #\t \n\n\r-+.e0123456789x,\"'[]{}:"),
    "\r\n",
    "\x00",
    "\x01",
    "\x0b",
    "\x0c",
    "\x1c",
    "\x1f",
    "\x7f",
    "\x85",
    "\xa0",
    "\u2028",
    "\u3000",
    "\ufeff",
    "é",
    "🤖",
    "\ud800",  # lone surrogates: a str may hold them, UTF-8 text cannot
    "\udfff",
    "? [k]\n: ",  # a list, a mapping as a key
    "{k: 1}: ",
    "nan",
    "inf",
    "1e999",
    "-0",
    "01",
    "1.",
    ".5",
    "1e+5",
    "#",
    "a ",
    "m j ",
    "p ",
    "r x y ",
    "9" * 30,
]


@dataclass
class Campaign:
    """Counts by outcome and the first few defects (input, what happened)."""

    name: str
    counts: Counter = field(default_factory=Counter)
    defects: list[tuple[str, str]] = field(default_factory=list)

    def defect(self, text: str, what: str) -> None:
        self.counts["defect"] += 1
        if len(self.defects) < 10:
            self.defects.append((text, what))

    def line(self) -> str:
        total = sum(self.counts.values())
        parts = ", ".join(f"{k} {self.counts[k]}" for k in ("ok", "rejected", "defect"))
        return f"{self.name}: {total} cases: {parts}"


def _seed_plans(rng: random.Random) -> list[str]:
    npr = np.random.default_rng(rng.randrange(1 << 30))
    plans = [
        "# a TMKit plan\na PICK-UP block_a\nm j1 j2 j3\np 0 0 0\np 0.5 -1 2.\nr block_a hand\na STACK a b\n",
        "m j#1 j2\np 1 2\nr obj#1 parent # c\nr x y a GO\n",
        "  a x\r\n\tm q\r\n  p 1e3   # c\r\np -0\r\n",
    ]
    for k in (1, 3, 7):
        w = npr.uniform(-4, 4, size=(rng.randrange(8, 60), k)) * 10.0 ** npr.integers(-8, 8, size=(1, k))
        plans.append(pf.dumps(pf.Plan([pf.Action("GO"), pf.MotionPlan(tuple(f"j{i}" for i in range(k)), w)])))
    return plans


def _mutate(rng: random.Random, text: str, rounds: int) -> str:
    for _ in range(rounds):
        op = rng.randrange(6)
        i = rng.randrange(len(text) + 1)
        if op == 0:
            text = text[:i] + rng.choice(_PALETTE) + text[i:]
        elif op == 1 and text:
            text = text[:i] + text[i + rng.randrange(1, 4) :]
        elif op == 2 and text:
            text = text[:i] + rng.choice(_PALETTE) + text[i + 1 :]
        else:
            lines = text.split("\n")
            a, b = rng.randrange(len(lines)), rng.randrange(len(lines))
            if op == 3:
                lines.insert(b, lines[a])
            elif op == 4:
                lines[a], lines[b] = lines[b], lines[a]
            else:
                lines[a] = lines[a].replace(" ", rng.choice([" ", "  ", "\t", "\xa0", "\x0b", ",", ""]), 1)
            text = "\n".join(lines)
    return text


def _parse_outcome(text: str, bulk: bool):
    parser = pf.Parser("<fuzz>", kernel=None if bulk else False)  # the exact path: the line parser alone
    if not bulk:
        parser._bulk = lambda block, rows: False  # type: ignore[method-assign]
    try:
        plan = parser.parse(text)
    except pf.PlanFileError as e:
        return "error", [(x.line, x.column, x.message) for x in e.errors], None
    return (
        "ok",
        [(type(op).__name__, op.waypoints.tobytes() if isinstance(op, pf.MotionPlan) else repr(op)) for op in plan],
        plan,
    )


def check_planfile_case(text: str, camp: Campaign) -> None:
    try:
        fast = _parse_outcome(text, bulk=True)
        exact = _parse_outcome(text, bulk=False)
    except Exception:
        camp.defect(text, traceback.format_exc(limit=3))
        return
    if fast[:2] != exact[:2]:
        camp.defect(text, f"bulk path {fast[:2]!r} != exact path {exact[:2]!r}")
        return
    if fast[0] == "error":
        n_lines = text.count("\n") + 1
        if any(line < 1 or line > n_lines or col < 1 or not msg for line, col, msg in fast[1]):
            camp.defect(text, f"badly located error {fast[1][:3]!r}")
            return
        camp.counts["rejected"] += 1
        return
    plan = fast[2]
    written = pf.dumps(plan)
    back = pf.parse_string(written)
    if back != plan or pf.dumps(back) != written:
        camp.defect(text, "write then parse changed the plan")
        return
    for m in plan.motion_plans:
        toks = pf.dumps(pf.Plan([m])).split()
        if not all(pf.TMKIT_NUMBER.fullmatch(t) for t in toks if t not in ("m", "p") and t not in m.variables):
            camp.defect(text, "the writer wrote a number TMKit's lexer rejects")
            return
    camp.counts["ok"] += 1


def fuzz_planfile(seed: int = 0, cases: int = 1000, seconds: float | None = None) -> Campaign:
    rng = random.Random(seed)
    camp = Campaign("planfile")
    seeds = _seed_plans(rng)
    end = None if seconds is None else time.monotonic() + seconds
    i = 0
    while (end is None and i < cases) or (end is not None and time.monotonic() < end):
        if rng.randrange(8) == 0:
            text = "".join(rng.choice(_PALETTE) for _ in range(rng.randrange(1, 60)))
        else:
            text = _mutate(rng, rng.choice(seeds), rng.randrange(1, 6))
        check_planfile_case(text, camp)
        i += 1
    return camp


# ------------------------------------------------------------------ scenes

_SCENE_VALUES = [
    "1" + "0" * 5000,
    "1e999",
    "-1",
    "0",
    ".nan",
    ".inf",
    "null",
    "[]",
    "{}",
    "x",
    "'a b'",
    "[1, 2]",
    "true",
    "[" * 40 + "]" * 40,
    "*undefined",
    "&a [1]",
    "!!python/object:os.system 'ls'",
    "example-robot-data:nope",
    "/etc/passwd",
    "../../x.stl",
    "package://../../etc/passwd",
    '"\\0"',
    "1_000",
    "0x10",
    "1.5",
]


def _mutate_scene(rng: random.Random, text: str) -> str:
    lines = text.split("\n")
    for _ in range(rng.randrange(1, 4)):
        i = rng.randrange(len(lines))
        line = lines[i]
        op = rng.randrange(5)
        if op <= 1 and ":" in line:
            key = line.split(":", 1)[0]
            lines[i] = f"{key}: {rng.choice(_SCENE_VALUES)}"
        elif op == 2:
            lines.insert(i, lines[rng.randrange(len(lines))])  # duplicate keys, list items
        elif op == 3:
            lines[i] = _mutate(rng, line, 1)
        else:
            del lines[i]
    return "\n".join(lines)


def check_scene_case(text: str, camp: Campaign, build: bool = False, allow=None) -> None:
    try:
        spec = sc.parse_scene_text(text, filename="<fuzz scene>", allow=allow)
        if build:
            sc.SceneModel.from_spec(spec)
    except sc.SceneError as e:
        if not str(e).startswith("<fuzz scene>"):
            camp.defect(text, f"SceneError without the file name: {e}")
            return
        camp.counts["rejected"] += 1
        return
    except Exception:
        camp.defect(text, traceback.format_exc(limit=3))
        return
    camp.counts["ok"] += 1


def fuzz_scene(seed: int = 0, cases: int = 200, seconds: float | None = None, build_every: int = 0) -> Campaign:
    rng = random.Random(seed)
    camp = Campaign("scene")
    scenes_dir = resources.files("tmkit_planner") / "scenes"
    seeds = [p.read_text() for p in sorted(scenes_dir.iterdir()) if p.name.endswith(".yaml")]
    end = None if seconds is None else time.monotonic() + seconds
    i = 0
    while (end is None and i < cases) or (end is not None and time.monotonic() < end):
        text = _mutate_scene(rng, rng.choice(seeds))
        check_scene_case(text, camp, build=bool(build_every) and i % build_every == 0)
        i += 1
    return camp


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tmkit_planner.bench.fuzz", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=180.0, help="length of each campaign (default 180)")
    ap.add_argument("--seed", type=int, default=None, help="seed (default: from the clock, printed)")
    args = ap.parse_args(argv)
    seed = args.seed if args.seed is not None else int(time.time())
    print(f"fuzz seed {seed}, {args.seconds:g} s per campaign", flush=True)
    bad = 0
    for camp in (
        fuzz_planfile(seed, seconds=args.seconds),
        fuzz_scene(seed, seconds=args.seconds, build_every=25),
    ):
        print(camp.line(), flush=True)
        for text, what in camp.defects:
            print(f"  defect on {text[:200]!r}:\n    {what.strip()[-600:]}")
        bad += camp.counts["defect"]
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
