"""The task-motion loop on real scenes: Pinocchio/coal checking, OMPL, Z3, learned constraints."""

from pathlib import Path

import pytest

from tmkit_planner import planfile, task
from tmkit_planner.checker import check_plan
from tmkit_planner.planfile import Action, MotionPlan, Reparent
from tmkit_planner.scene import load_scene
from tmkit_planner.semantics.blocks import BlocksSemantics
from tmkit_planner.semantics.loader import load_semantics
from tmkit_planner.tamp import TampOptions, plan_tamp

DATA = Path(__file__).parent / "data"
SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"
#: every plan here is bounded by work, not wall time: the same plan on any machine load
DETERMINISTIC = TampOptions(deterministic=True)


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


def test_sussman_anomaly_six_actions_and_passes_the_checker(panda):
    res = plan_tamp(panda, goal=SUSSMAN, options=TampOptions(timeout=60, seed=1, deterministic=True))
    assert res.ok, res.message
    assert [t.split()[0] for t in res.task_plan] == ["UNSTACK", "PUT-DOWN", "PICK-UP", "STACK", "PICK-UP", "STACK"]
    ops = res.plan.ops
    # TMKit's layout, with the gripper's own motion before each reparent: a, the arm's
    # motion, the fingers' motion (closing on a grasp, opening on a release), the reparent
    fingers = ("panda_finger_joint1",)
    for i in range(0, len(ops), 4):
        assert isinstance(ops[i], Action) and isinstance(ops[i + 1], MotionPlan)
        assert isinstance(ops[i + 2], MotionPlan) and isinstance(ops[i + 3], Reparent)
        assert ops[i + 1].variables == panda.group and ops[i + 2].variables == fingers
        w = ops[i + 2].waypoints[:, 0]
        if ops[i + 3].new_parent == "panda_hand_tcp":  # closes on the 5 cm block, 0.1 mm short of it
            assert w[0] == 0.04 and 0.025 < w[-1] < 0.0265
        else:  # opens to the start value before the block is let go
            assert w[-1] == 0.04
    assert ops[3] == Reparent("block_c", "panda_hand_tcp")
    assert ops[7].frame == "block_c" and ops[7].new_parent == "table"
    assert ops[-1] == Reparent("block_a", "block_b")
    # the written plan file passes the checker against the start scene
    text = planfile.dumps(res.plan)
    report = check_plan(panda, planfile.parse_string(text))
    assert report.ok, report.violations
    # one timed trajectory per motion, starting and ending at the waypoints
    assert sorted(res.trajectories) == [i for i, op in enumerate(ops) if isinstance(op, MotionPlan)]
    for i, tr in res.trajectories.items():
        assert tr is ops[i] and tr.timed  # the plan's own motions carry the timing
        assert tr.times[0] == 0 and tr.duration > 0
    # the plan file holds the same waypoints (geometry only)
    assert planfile.parse_string(text) == res.plan.geometry()


@pytest.mark.slow
@pytest.mark.parametrize("optimal", [True, False], ids=["smt", "fast-downward"])
def test_blocked_task_plan_is_learned_around(optimal):
    scene = load_scene(DATA / "panda_boxed_in.yaml")
    sem = BlocksSemantics(scene, cell=0.06)  # 1 cm gaps: no finger fits between neighbours
    res = plan_tamp(
        scene,
        goal="(on block_a block_c)",
        semantics=sem,
        options=TampOptions(timeout=90, optimal=optimal, deterministic=True),
    )
    assert res.ok, res.message
    assert res.stats.constraints >= 1
    assert res.learned[0].startswith("not (pick-up block_a ")  # boxed in by block_b and block_d
    # the plan first moves a neighbour out of the way, then stacks
    first = res.task_plan[0].split()
    assert first[0] == "PICK-UP" and first[1] in ("block_b", "block_d")
    assert res.task_plan[-1] == "STACK block_a block_c"
    assert check_plan(scene, res.plan).ok


def test_goal_place_out_of_reach_says_so():
    scene = load_scene(DATA / "panda_far_table.yaml")
    res = plan_tamp(scene, goal="(ontable block_a far_table_1_1)", options=DETERMINISTIC)
    assert not res.ok and res.status == "unreachable"
    assert "far_table_1_1" in res.message and "out of the robot's reach" in res.message


@pytest.mark.slow
def test_object_out_of_reach_is_proven_infeasible():
    scene = load_scene(DATA / "panda_far_table.yaml")
    res = plan_tamp(
        scene, goal="(on block_d block_a)", options=TampOptions(timeout=60, max_horizon=12, deterministic=True)
    )
    assert not res.ok and res.status == "infeasible"
    assert "unreachable_pose" in res.message and "block_d" in res.message


def test_bad_goals_are_clear_errors(panda):
    with pytest.raises(task.TaskError, match="unknown object 'block_z'"):
        plan_tamp(panda, goal="(on block_a block_z)")
    with pytest.raises(task.TaskError, match="cannot parse the goal formula"):
        plan_tamp(panda, goal="(and (on block_a block_b)")
    with pytest.raises(task.TaskError, match="exactly one of"):
        plan_tamp(panda)


@pytest.mark.slow
def test_goal_from_a_pddl_problem_and_from_a_goal_scene(panda, tmp_path):
    problem = "(define (problem p) (:domain tm-blocks) (:objects) (:init) (:goal (on block_b block_a)))"
    res = plan_tamp(panda, problem_text=problem, options=TampOptions(timeout=60, deterministic=True))
    assert res.ok, res.message
    assert res.task_plan[-1] == "STACK block_b block_a"
    # a goal scene: block_c moved onto block_b
    src = (Path(__file__).parents[1] / "tmkit_planner" / "scenes" / "panda_blocks.yaml").read_text()
    goal_yaml = src.replace(
        "    parent: block_a\n    pose: {translation: [0.0, 0.0, 0.05]}",
        "    parent: block_b\n    pose: {translation: [0.0, 0.0, 0.05]}",
    )
    assert goal_yaml != src
    g = tmp_path / "goal.yaml"
    g.write_text(goal_yaml)
    res = plan_tamp(panda, goal_scene=load_scene(g), options=TampOptions(timeout=60, deterministic=True))
    assert res.ok, res.message
    assert res.task_plan == ["UNSTACK block_c block_a", "STACK block_c block_b"]


def test_user_semantics_plugin_file(panda, tmp_path):
    plugin = tmp_path / "coarse.py"
    plugin.write_text(
        "from tmkit_planner.semantics.blocks import BlocksSemantics\n"
        "class Coarse(BlocksSemantics):\n"
        "    name = 'coarse-blocks'\n"
        "def make_semantics(scene):\n"
        "    return Coarse(scene, cell=0.2)\n"
    )
    sem = load_semantics(str(plugin), panda)
    assert sem.name == "coarse-blocks" and len(sem.locations) < 12
    res = plan_tamp(panda, goal="(on block_c block_b)", semantics=sem, options=DETERMINISTIC)
    assert res.ok and res.task_plan == ["UNSTACK block_c block_a", "STACK block_c block_b"]
    bad = tmp_path / "bad.py"
    bad.write_text("x = 1\n")
    with pytest.raises(ValueError, match="defines neither make_semantics"):
        load_semantics(str(bad), panda)


@pytest.mark.slow
def test_ur5_scene_plans_too():
    scene = load_scene("ur5_blocks")
    blocks = [f for f in scene.frames if "moveable" in scene.frames[f].types]
    assert len(blocks) >= 2
    res = plan_tamp(scene, goal=f"(holding {blocks[0]})", options=TampOptions(timeout=60, deterministic=True))
    assert res.ok, res.message
    assert check_plan(scene, res.plan).ok


@pytest.mark.slow
def test_tower_of_eight_on_the_room_scene_with_fast_downward():
    from tmkit_planner.bench.tamp import room_scene, tower_goal

    scene = room_scene(8)
    res = plan_tamp(scene, goal=tower_goal(8), options=TampOptions(timeout=120, seed=0, deterministic=True))
    assert res.ok, res.message
    stacks = [t for t in res.task_plan if t.startswith("STACK")]
    assert {f"STACK b{i + 1} b{i}" for i in range(7)} <= set(stacks)
    assert check_plan(scene, res.plan).ok
