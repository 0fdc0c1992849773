"""``tmkit tmsmt`` (TMKit's command line) and ``tmkit plan`` with PDDL problems over scenes."""

from __future__ import annotations

import re
import shutil
import signal
import subprocess
import threading
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

from tmkit_cli.tmsmt_args import parse_args
from tmkit_planner import planfile, task
from tmkit_planner.planfile.start import start_header

pytestmark = pytest.mark.system  # every test here runs the tmkit command as a process

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data" / "tmsmt"
BAXTER = "package://baxter_description/urdf/baxter.urdf"


def _argv(args) -> list[str]:
    """The tmkit command line of ``args``; a planning command (``tmsmt`` with inputs, ``plan``
    over a scene) plans with ``--deterministic``, so that its plan is the same on any load."""
    argv = [shutil.which("tmkit"), *map(str, args)]
    if (args[0] == "tmsmt" and len(args) > 1) or (args[0] == "plan" and "--scene" in argv):
        argv.append("--deterministic")
    return argv


def run(*args, cwd=DATA):
    return subprocess.run(_argv(args), capture_output=True, text=True, cwd=cwd)


def test_arguments_dispatch_on_extension_in_any_order():
    a = parse_args(
        [
            "blocks.pddl",
            "-q",
            "q0.tmp",
            BAXTER,
            "start.robray",
            "tm_script.py",
            "hands.robray",
            "-g",
            "goal.robray",
            "-o",
            "out.tmp",
            "--write-facts=f.pddl",
            "-v",
            "-t",
            "facts.pddl",
            "-l",
            "more.py",
            "--steps",
            "9",
            "-m",
            "1.5",
            "-r",
            "0.2",
        ]
    )
    assert a.scenes == [BAXTER, "start.robray", "hands.robray"]
    assert a.pddl == ["blocks.pddl", "facts.pddl"] and a.scripts == ["tm_script.py", "more.py"]
    assert (a.start, a.goals, a.output, a.write_facts, a.verbose) == (
        "q0.tmp",
        ["goal.robray"],
        "out.tmp",
        "f.pddl",
        True,
    )
    assert (a.steps, a.motion_timeout, a.resolution) == (9, 1.5, 0.2)
    assert not a.deterministic and parse_args(["blocks.pddl", "--deterministic"]).deterministic


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--load-plan"], "--load-plan needs a file"),
        (["-i"], "option -i needs a value"),
        (["--render-4k"], "--render-4k is not supported"),
        (["--camera-tf=0,0,0"], "--camera-tf is not supported"),
        (["--python-shell"], "--python-shell is not supported"),
        (["-x"], "unrecognized option '-x'"),
        (["script.lisp"], "Lisp domain scripts need TMKit's Lisp runtime"),
        (["plan.tmp"], "add --gui (or give it with -i PLAN.tmp) to open the browser view"),
        (["scene.dae"], "unknown input type 'scene.dae'"),
        (["-q"], "option -q needs a value"),
        (["--steps", "zero"], "option --steps needs a number"),
        (["--write-facts"], "--write-facts needs a file"),
    ],
)
def test_bad_arguments_are_named(argv, needle):
    import click

    with pytest.raises(click.UsageError) as ei:
        parse_args(argv)
    assert needle in ei.value.message


def test_command_md_options_d_and_i():
    """TMKit's command.md: ``-d DOMAIN.pddl`` is the task domain, ``-i PLAN.tmp`` loads a plan to show."""
    a = parse_args([BAXTER, "start.robray", "-d", "blocks.pddl", "-g", "goal.robray"])
    assert a.pddl == ["blocks.pddl"] and not a.gui and a.load_plan is None
    a = parse_args([BAXTER, "start.robray", "-i", "plan.tmp"])
    assert a.load_plan == "plan.tmp" and a.gui  # shown, not planned
    a = parse_args([BAXTER, "start.robray", "plan.tmp", "--gui", "--gui-port", "0"])
    assert a.load_plan == "plan.tmp" and a.gui and a.gui_port == 0
    assert parse_args([BAXTER, "--load-plan=p.tmp", "--gui"]).load_plan == "p.tmp"


def test_a_plan_to_show_without_gui_is_refused_with_what_to_do():
    r = run("tmsmt", BAXTER, "start.robray", "q0.tmp")
    assert r.returncode == 2 and "add --gui (or give it with -i PLAN.tmp)" in r.stderr and "tmkit check" in r.stderr
    r = run("tmsmt", BAXTER, "--gui-port", "70000")
    assert r.returncode == 2 and "port in 0..65535" in r.stderr
    r = run("tmsmt", "blocks.pddl", "--gui")
    assert r.returncode == 2 and "--gui shows the plan over its scene" in r.stderr


class _Served:
    """A ``tmkit tmsmt ... --gui`` process: its view's URL (the ``view at`` line on stderr)."""

    def __init__(self, *args, cwd=DATA):
        self.p = subprocess.Popen(_argv(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd)
        self.lines: list[str] = []
        self.url: str | None = None
        got = threading.Event()

        def read() -> None:
            for line in self.p.stderr:
                self.lines.append(line)
                m = re.search(r"view at (http://\S+)", line)
                if m and self.url is None:
                    self.url = m.group(1)
                    got.set()
            got.set()  # ended without one

        self.reader = threading.Thread(target=read, daemon=True)
        self.reader.start()
        got.wait(300)

    def page(self) -> str:
        with urllib.request.urlopen(self.url, timeout=30) as r:
            assert r.status == 200
            return r.read().decode("utf-8", "replace")

    def stop(self) -> int:
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        try:
            return self.p.wait(timeout=60)
        finally:
            if self.p.poll() is None:
                self.p.kill()
            self.reader.join(5)


def _check_served(served: _Served) -> None:
    try:
        assert served.url is not None, "".join(served.lines)
        u = urllib.parse.urlsplit(served.url)
        assert u.hostname == "127.0.0.1" and u.port  # loopback only, a real port
        assert "<html" in served.page().lower()
    finally:
        code = served.stop()
    assert code == 0, "".join(served.lines)


def test_i_shows_a_plan_in_the_browser_view(tmp_path):
    plan = tmp_path / "show.tmp"
    plan.write_text(
        "m right_s0 right_s1 right_e0 right_e1 right_w0 right_w1 right_w2 left_s0 left_s1 left_e1\n"
        "p 0.2 -0.8 0.0 0.8 0.0 1.5 0.0 1.7 -1.5 2.3\n"
        "a WAVE\n"
        "m right_s0 right_s1\n"
        "p 0.2 -0.8\n"
        "p 0.4 -0.6\n"
    )
    _check_served(_Served("tmsmt", BAXTER, "start.robray", "hands.robray", "-i", plan, "--gui-port", 0))


def test_gui_serves_the_plan_after_planning(tmp_path):
    """TMKit's demo scripts pass --gui: the plan is written, then shown in the browser view."""
    out = tmp_path / "plan.tmp"
    served = _Served(
        "tmsmt",
        BAXTER,
        "start.robray",
        "hands.robray",
        "-d",
        "blocks.pddl",
        "tm_script.py",
        "-q",
        "q0.tmp",
        "-g",
        "goal.robray",
        "-o",
        out,
        "--gui",
        "--gui-port",
        0,
    )
    assert out.is_file() or served.url is None  # written before the view starts
    _check_served(served)
    assert [a.text.split()[0] for a in planfile.parse_file(out).actions][-1] == "STACK"
    said = "".join(served.lines)
    assert said.index("tmsmt: 18 ops: 6 actions, 6 motions") < said.index("view at")


def test_tmkit_demo_command_shape_writes_a_checked_six_action_plan(tmp_path):
    out, facts = tmp_path / "plan.tmp", tmp_path / "facts.pddl"
    r = run(
        "tmsmt",
        BAXTER,
        "start.robray",
        "hands.robray",
        "blocks.pddl",
        "tm_script.py",
        "-q",
        "q0.tmp",
        "-g",
        "goal.robray",
        "-o",
        out,
        f"--write-facts={facts}",
    )
    assert r.returncode == 0, r.stderr
    # the TMKit script is named, and what stands in for it is said
    assert "tm_script.py:4: imports tmsmtpy" in r.stderr
    assert "built-in blocks semantics stands in" in r.stderr
    # left_s0 = 2.1 is outside Baxter's limits and not in the planning group: clamped, named
    assert "left_s0 2.1 -> 1.70168" in r.stderr
    plan = planfile.parse_file(out)
    assert [a.text.split()[0] for a in plan.actions] == ["UNSTACK", "PUT-DOWN", "PICK-UP", "STACK", "PICK-UP", "STACK"]
    assert plan.actions[-1].text == "STACK cube_a cube_b" and plan.actions[-3].text == "STACK cube_b cube_c"
    # the plan begins with its start configuration, TMKit's way
    head = start_header(plan)
    assert head is not None and head["left_s0"] == pytest.approx(1.70167993878) and head["right_s1"] == -0.8
    assert {r_.frame for r_ in plan.reparents} == {"cube_a", "cube_b", "cube_c"}
    # tmkit check accepts it against the same scene arguments, starting from the header
    c = run("check", out, "--scene", BAXTER, "--scene", "start.robray", "--scene", "hands.robray")
    assert c.returncode == 0, c.stdout + c.stderr
    assert "plan valid" in c.stdout
    # the facts file is a PDDL problem of the domain: the scene's objects and state, the goal
    dom = task.load_domain_file(str(DATA / "blocks.pddl"))
    prob = task.parse_problem(dom, facts.read_text(), str(facts))
    assert ("on", "cube_c", "cube_a") in prob.init and ("handempty",) in prob.init
    assert str(prob.goal) == "(and (on cube_a cube_b) (on cube_b cube_c))"


def test_start_outside_limits_in_the_planning_group_is_an_error(tmp_path):
    q0 = tmp_path / "q0.tmp"
    q0.write_text("m right_s0 right_s1\np 2.5 -0.8\n")
    r = run("tmsmt", BAXTER, "start.robray", "blocks.pddl", "-q", q0, "-g", "goal.robray", "-o", tmp_path / "o.tmp")
    assert r.returncode == 2
    assert "start value 2.5 of joint 'right_s0' is outside its URDF limits" in r.stderr


def test_tmkit_script_for_another_domain_is_refused_with_what_to_do(tmp_path):
    dom = tmp_path / "move.pddl"
    dom.write_text(
        "(define (domain mover) (:requirements :typing) (:types block) (:predicates (at ?b - block))"
        " (:action transfer :parameters (?b - block) :precondition (at ?b) :effect (not (at ?b))))"
    )
    r = run("tmsmt", BAXTER, "start.robray", dom, "tm_script.py", "-g", "goal.robray")
    assert r.returncode == 2
    assert "tm_script.py:4: imports tmsmtpy" in r.stderr and "is not TMKit's blocks world" in r.stderr
    assert "Coming from TMKit" in r.stderr


def test_pure_task_plan_from_domain_and_facts(tmp_path):
    facts = tmp_path / "facts.pddl"
    facts.write_text(
        "(define (problem p) (:domain cubes) (:objects a b - block l m - location)"
        " (:init (ontable a l) (ontable b m) (clear a) (clear b) (handempty)) (:goal (on a b)))"
    )
    out = tmp_path / "p.tmp"
    r = run("tmsmt", "blocks.pddl", facts, "-o", out)
    assert r.returncode == 0, r.stderr
    assert [a.text for a in planfile.parse_file(out).actions] == ["PICK-UP a l", "STACK a b"]


# --------------------------------------------------------------------------- tmkit plan: problems over scenes


def test_plan_with_the_shipped_panda_problem(tmp_path):
    out = tmp_path / "s.tmp"
    r = run(
        "plan",
        "--scene",
        "panda_blocks",
        "--problem",
        ROOT / "examples" / "panda_blocks_sussman.pddl",
        "-o",
        out,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert [a.text for a in planfile.parse_file(out).actions][-1] == "STACK block_a block_b"


def test_problem_objects_not_in_the_scene_are_refused_with_the_fitting_example(tmp_path):
    r = run("plan", "--scene", "panda_blocks", "--problem", ROOT / "examples" / "sussman.pddl", cwd=tmp_path)
    assert r.returncode == 2
    assert ":objects names 'a', 'b', 'c', not in the scene" in r.stderr
    assert "examples/panda_blocks_sussman.pddl" in r.stderr


def test_problem_init_disagreeing_with_the_scene_is_refused_not_dropped(tmp_path):
    p = tmp_path / "p.pddl"
    p.write_text(
        "(define (problem p) (:domain tm-blocks) (:init (on block_a block_b) (handempty)) (:goal (on block_c block_b)))"
    )
    r = run("plan", "--scene", "panda_blocks", "--problem", p, cwd=tmp_path)
    assert r.returncode == 2
    assert "the problem's :init is not the scene's initial state" in r.stderr
    assert "true in :init but not in the scene: (on block_a block_b)" in r.stderr
    assert "(on block_c block_a)" in r.stderr  # true in the scene, missing from :init


def test_bundled_baxter_blocks_scene_plans_sussman(tmp_path):
    out = tmp_path / "b.tmp"
    r = run(
        "plan",
        "--scene",
        "baxter_blocks",
        "--goal",
        "(and (on block_a block_b) (on block_b block_c))",
        "-o",
        out,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    plan = planfile.parse_file(out)
    assert len(plan.actions) == 6
    # the start header (every joint) first, then the planned motions of the right arm
    header = start_header(plan)
    assert header is not None and len(header) == len(plan.motion_plans[0].variables) > 7
    assert set(plan.motion_plans[1].variables) == {f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")}
    assert run("check", out, "--scene", "baxter_blocks", cwd=tmp_path).returncode == 0


def test_plan_with_a_partial_robray_goal_scene(tmp_path):
    goal = tmp_path / "goal.robray"
    goal.write_text(
        "# only block_b moves: onto block_c\n"
        "frame block_b { parent block_c; translation [0, 0, .05];\n"
        "  geometry { shape box; dimension [.05, .05, .05]; isa moveable; isa stackable; } }\n"
    )
    out = tmp_path / "g.tmp"
    r = run("plan", "--scene", "panda_blocks", "--goal-scene", goal, "-o", out, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    actions = [a.text for a in planfile.parse_file(out).actions]
    # block_a and block_c are not named: they may stay; the goal is only (on block_b block_c)
    assert [a.split()[:2] for a in actions] == [["PICK-UP", "block_b"], ["STACK", "block_b"]]
    assert actions[-1] == "STACK block_b block_c"


def test_the_readme_port_of_a_tmkit_script_plans_and_checks(tmp_path):
    port = ROOT / "examples" / "tmkit_port"
    out = tmp_path / "c.tmp"
    r = run(
        "plan",
        "--scene",
        "panda_blocks",
        "--domain",
        port / "centers.pddl",
        "--semantics",
        port / "centers_semantics.py",
        "--goal",
        "(on block_c table)",
        "-o",
        out,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    plan = planfile.parse_file(out)
    assert [a.text for a in plan.actions] == ["PICK block_c block_a", "PLACE block_c table"]
    assert [(x.frame, x.new_parent) for x in plan.reparents] == [("block_c", "panda_hand_tcp"), ("block_c", "table")]
    assert run("check", out, "--scene", "panda_blocks", cwd=tmp_path).returncode == 0
    # its TMKit original is named, and refused: the domain is not the blocks world
    t = run(
        "plan",
        "--scene",
        "panda_blocks",
        "--domain",
        port / "centers.pddl",
        "--semantics",
        port / "centers_tmkit.py",
        "--goal",
        "(on block_c table)",
        cwd=tmp_path,
    )
    assert t.returncode == 2
    assert "centers_tmkit.py:3: imports aminopy: TMKit's Python 2 runtime" in t.stderr
    assert "ModuleNotFoundError" not in t.stderr


def test_goal_scene_and_goal_file_together_with_symbolic_actions(tmp_path):
    out = tmp_path / "lit.tmp"
    r = run(
        "tmsmt",
        BAXTER,
        "start.robray",
        "hands.robray",
        "lit_blocks.pddl",
        "lamp_off.pddl",
        "tm_script.py",
        "-q",
        "q0.tmp",
        "-g",
        "goal.robray",
        "-o",
        out,
    )
    assert r.returncode == 0, r.stderr
    assert "lamp-off, lamp-on: no motion in the blocks semantics" in r.stderr
    plan = planfile.parse_file(out)
    texts = [a.text for a in plan.actions]
    assert texts[0] == "LAMP-ON" and texts[-1] == "LAMP-OFF" and len(texts) == 8
    assert "STACK cube_a cube_b" in texts and len(plan.motion_plans) == 1 + 6  # the header and one per block action


def test_tmkit_plan_takes_the_same_files_as_tmsmt(tmp_path):
    out = tmp_path / "p.tmp"
    r = run(
        "plan",
        "--scene",
        f"{BAXTER},start.robray,hands.robray",
        "--start",
        "q0.tmp",
        "--goal-scene",
        "goal.robray",
        "-o",
        out,
    )
    assert r.returncode == 0, r.stderr
    assert "left_s0 2.1 -> 1.70168" in r.stderr
    assert len(planfile.parse_file(out).actions) == 6
