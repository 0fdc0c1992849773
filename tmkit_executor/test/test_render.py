"""Storyboards, animations and joint plots of plans (tmkit_executor.render, tmkit render/plot).

Every picture is decoded again with Pillow and looked at: size, not blank,
the scene's block colors present, one panel per action plus the start.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from tmkit_cli.render_cmd import plot, render
from tmkit_executor import render as rnd
from tmkit_executor.render.meshes import _decimate, _sphere_triangles
from tmkit_planner import planfile
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene import load_scene
from tmkit_planner.tamp import TampOptions, plan_tamp

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"
EXAMPLE = Path(__file__).resolve().parents[1] / "tmkit_executor" / "examples" / "sussman_panda.tmp"


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def sussman(panda) -> Plan:
    """A real six-action plan with reparents, made by ``tmkit plan`` and kept as a file so
    that the pictures (camera, occlusions) do not depend on the planner's timing."""
    plan = planfile.parse_file(Path(__file__).parent / "data" / "sussman_planned.tmp")
    assert len(plan.actions) == 6 and len(plan.reparents) == 6
    return plan


@pytest.fixture(scope="module")
def sussman_file(sussman, tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("plans") / "sussman.tmp"
    planfile.write_file(sussman, p)
    return p


def _rgb(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def _count_color(rgb: np.ndarray, target: tuple[int, int, int], tol: int = 60) -> int:
    """Pixels within ``tol`` (max channel difference) of ``target``, ignoring dark shading
    by comparing chromaticity too."""
    d = np.abs(rgb - np.array(target)).max(axis=-1)
    return int((d <= tol).sum())


def _dominant(rgb: np.ndarray, channel: int, margin: int = 60) -> np.ndarray:
    """Mask of pixels where ``channel`` exceeds both others by ``margin`` (saturated hue)."""
    others = [c for c in range(3) if c != channel]
    return (rgb[..., channel] - rgb[..., others[0]] > margin) & (rgb[..., channel] - rgb[..., others[1]] > margin)


# --------------------------------------------------------------------------- plan walking


def test_steps_follow_actions_motions_and_reparents(panda, sussman):
    steps = rnd.plan_steps(panda, sussman)
    assert len(steps) == len(sussman.actions) + 1 == 7
    assert steps[0].caption == "start" and steps[1].caption.startswith("1. UNSTACK block_c block_a")
    # UNSTACK grasps block_c, PUT-DOWN puts it on the table, the last STACK puts block_a on block_b
    assert steps[1].moved == ("block_c",) and steps[1].state.parent("block_c") == panda.end_effector
    assert steps[2].state.parent("block_c") == "table"
    assert steps[-1].state.parent("block_a") == "block_b" and steps[-1].state.parent("block_b") == "block_c"
    # each step ends where its last motion ends
    last = [op for op in sussman.ops if isinstance(op, MotionPlan)][-1]
    np.testing.assert_allclose(steps[-1].q[panda.variable_indices(last.variables)], last.waypoints[-1])


def test_held_object_moves_with_the_hand(panda, sussman):
    steps = rnd.plan_steps(panda, sussman)
    d = rnd.SceneDrawing(panda)
    names = {p.frame: i for i, p in enumerate(d.parts) if p.frame}
    before = d.poses(steps[1].q_before, steps[1].state_before)[names["block_c"]]
    held = d.poses(steps[1].q, steps[1].state)[names["block_c"]]
    hand = d.end_effector_positions(steps[1].q[None])[0]
    # at the grasp the block is at the hand; it has not jumped
    assert np.linalg.norm(held.translation - hand) < 0.06
    np.testing.assert_allclose(held.translation, before.translation, atol=0.03)
    # after PUT-DOWN it is somewhere else, resting on the table top (z = 0.2 + 0.025)
    placed = d.poses(steps[2].q, steps[2].state)[names["block_c"]].translation
    assert np.linalg.norm(placed[:2] - before.translation[:2]) > 0.05
    assert placed[2] == pytest.approx(0.225, abs=0.005)


def test_timeline_is_continuous_and_within_velocity_limits(panda, sussman):
    tl = rnd.plan_timeline(panda, sussman)
    assert tl.duration > 0 and len(tl.step_times) == 7
    assert all(a <= b for a, b in itertools.pairwise(tl.step_times))
    ts = np.linspace(0, tl.duration, 400)
    qs = np.array([tl.sample(float(t))[0] for t in ts])
    qds = np.array([tl.sample(float(t))[1] for t in ts])
    vmax = np.array(panda.model.velocityLimit)
    assert (np.abs(qds) <= vmax + 1e-6).all()
    # no jumps between samples beyond what the velocity limit allows
    dt = ts[1] - ts[0]
    assert (np.abs(np.diff(qs, axis=0)) <= vmax * dt * 1.05 + 1e-9).all()
    # the state switches at reparents: block_c hangs from the hand during PUT-DOWN
    _, _, st, step = tl.sample((tl.step_times[2] + tl.step_times[3]) / 2)
    assert step == 2 and st.parent("block_c") == panda.end_effector


def test_unknown_variables_and_bad_reparents_are_render_errors(panda):
    bad_var = Plan([Action("MOVE"), MotionPlan(["elbow_joint"], np.zeros((2, 1)))])
    with pytest.raises(rnd.RenderError, match=r"op 1 \(motion\): variables not in robot .*elbow_joint"):
        rnd.plan_steps(panda, bad_var)
    bad_rep = Plan([Action("GRAB"), Reparent("table", "panda_hand")])
    with pytest.raises(rnd.RenderError, match=r"op 1 \(reparent\)"):
        rnd.plan_steps(panda, bad_rep)


def test_animation_times():
    t = rnd.animation_times(2.05, 10, 100)
    assert len(t) == 22 and t[0] == 0 and t[-1] == pytest.approx(2.05) and t[1] == pytest.approx(0.1)
    t = rnd.animation_times(30.0, 10, 50)
    assert len(t) == 50 and t[-1] == pytest.approx(30.0)
    with pytest.raises(rnd.RenderError):
        rnd.animation_times(1.0, 0, 10)


def test_decimation_reduces_faces_and_keeps_extent():
    # a finely tessellated unit sphere
    tris = _sphere_triangles(0.5, 40, 80)
    v, inv = np.unique(tris.reshape(-1, 3).round(9), axis=0, return_inverse=True)
    f = inv.reshape(-1, 3)
    v2, f2 = _decimate(v, f, 300)
    assert 50 < len(f2) <= 300 < len(f)
    np.testing.assert_allclose(v2.max(axis=0) - v2.min(axis=0), v.max(axis=0) - v.min(axis=0), atol=0.1)


# --------------------------------------------------------------------------- storyboard


def test_storyboard_png(panda, sussman, tmp_path):
    out = tmp_path / "plan.png"
    lay = rnd.render_storyboard(panda, sussman, out, title="sussman", dpi=60)
    assert lay.seconds < 20
    assert len(lay.panels) == len(sussman.actions) + 1 == 7
    assert (lay.rows, lay.columns) == (2, 4)
    assert [p.caption for p in lay.panels][:2] == ["start", "1. UNSTACK block_c block_a"]
    rgb = _rgb(out)
    assert rgb.shape == (lay.height, lay.width, 3)
    assert lay.width == round(4 * 4.0 * 60)
    assert rgb.std() > 20  # not blank
    # the three block colors (red, green, blue) and the gray robot are drawn
    red, green, blue = _dominant(rgb, 0), _dominant(rgb, 1, 40), _dominant(rgb, 2)
    assert red.sum() > 50 and green.sum() > 50 and blue.sum() > 50
    # every panel shows all three blocks (the hand may hide part of one, never all of it)
    for p in lay.panels:
        left, t, r, b = p.box
        for mask in (red, green, blue):
            assert mask[t:b, left:r].sum() > 3, p.caption
    # empty grid slot (8th) is blank background
    left, t, r, b = (3 * 240, lay.panels[4].box[1], 4 * 240, lay.height)
    assert rgb[t + 10 : b - 10, left + 10 : r - 10].std() < 1.0


@pytest.mark.slow
def test_storyboard_svg_and_pdf(panda, tmp_path):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    lay = rnd.render_storyboard(panda, plan, tmp_path / "p.svg", dpi=50)
    assert len(lay.panels) == 2
    text = (tmp_path / "p.svg").read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    rnd.render_storyboard(panda, plan, tmp_path / "p.pdf", dpi=50)
    assert (tmp_path / "p.pdf").read_bytes()[:5] == b"%PDF-"
    with pytest.raises(rnd.RenderError, match=r"unknown storyboard format '\.jpg'"):
        rnd.render_storyboard(panda, plan, tmp_path / "p.jpg")


@pytest.mark.slow
def test_storyboard_of_ur5(tmp_path):
    ur5 = load_scene("ur5_blocks")
    res = plan_tamp(ur5, goal="(holding block_b)", options=TampOptions(timeout=30.0, seed=0, deterministic=True))
    assert res.ok and res.plan is not None, res.message
    out = tmp_path / "ur5.png"
    lay = rnd.render_storyboard(ur5, res.plan, out, dpi=50)
    assert len(lay.panels) == len(res.plan.actions) + 1
    rgb = _rgb(out)
    assert _dominant(rgb, 0).sum() > 20 and _dominant(rgb, 2).sum() > 20


# --------------------------------------------------------------------------- animation and plot


@pytest.mark.slow
def test_gif_frames_and_content(panda, sussman, tmp_path):
    out = tmp_path / "plan.gif"
    info = rnd.render_animation(panda, sussman, out, fps=4, max_frames=12, size=(320, 240))
    assert info.frames == 12 and len(info.times) == 12 and info.times[-1] == pytest.approx(info.duration)
    with Image.open(out) as im:
        assert im.format == "GIF" and im.size == (320, 240)
        assert im.n_frames == 12
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=np.int16))
    assert all(f.std() > 15 for f in frames)
    # red and blue blocks are visible (in some frames: the arm may hide one of them at times)
    assert sum(_dominant(f, 0).sum() > 5 for f in frames) >= 6
    assert sum(_dominant(f, 2).sum() > 5 for f in frames) >= 6
    # the robot moves: consecutive frames differ
    assert sum(np.abs(a - b).mean() > 0.5 for a, b in itertools.pairwise(frames)) >= 8
    # at the natural rate every 1/fps s gets a frame (plus the end)
    short = Plan([op for op in sussman.ops[:3]])  # UNSTACK: its motion and the grasp
    info2 = rnd.render_animation(panda, short, tmp_path / "s.gif", fps=5, max_frames=500, size=(160, 120))
    assert info2.frames == int(np.floor(info2.duration * 5 + 1e-9)) + 1 + (1 if info2.duration * 5 % 1 > 1e-9 else 0)


def test_animation_needs_motions(panda, tmp_path):
    with pytest.raises(rnd.RenderError, match="no motions"):
        rnd.render_animation(panda, Plan([Action("WAIT")]), tmp_path / "x.gif")


def test_plot_png(panda, sussman, tmp_path):
    out = tmp_path / "joints.png"
    info = rnd.plot_joints(panda, sussman, out, dpi=60)
    assert info.joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert info.samples > 100 and len(info.step_times) == 7
    rgb = _rgb(out)
    assert rgb.shape == (info.height, info.width, 3) == (round(6.5 * 60), (11 * 60), 3)
    assert rgb.std() > 10
    # tab10 blue and orange lines are drawn
    assert _count_color(rgb, (31, 119, 180), 25) > 100 and _count_color(rgb, (255, 127, 14), 25) > 100


# --------------------------------------------------------------------------- CLI


@pytest.mark.slow
def test_cli_render_png_gif_and_plot(sussman_file, tmp_path):
    r = CliRunner().invoke(
        render, [str(sussman_file), "--scene", "panda_blocks", "-o", str(tmp_path / "a.png"), "--dpi", "50"]
    )
    assert r.exit_code == 0, r.output
    assert "7 panels (2x4)" in r.output
    with Image.open(tmp_path / "a.png") as im:
        assert im.size == (800, 387)
    r = CliRunner().invoke(
        render,
        [str(sussman_file), "-o", str(tmp_path / "a.gif"), "--fps", "2", "--max-frames", "6", "--size", "200x150"],
    )
    assert r.exit_code == 0, r.output
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 6 and im.size == (200, 150)
    r = CliRunner().invoke(plot, [str(sussman_file), "-o", str(tmp_path / "j.png")])
    assert r.exit_code == 0, r.output
    assert "7 joints" in r.output and (tmp_path / "j.png").stat().st_size > 10_000


def test_cli_bad_plan_file_reports_file_line_col(tmp_path):
    bad = tmp_path / "bad.tmp"
    bad.write_text("a PICK-UP block_a\nm panda_joint1\np 0.1 0.2\n")
    for cmd in (render, plot):
        r = CliRunner().invoke(cmd, [str(bad), "-o", str(tmp_path / "x.png")])
        assert r.exit_code == 1
        assert f"{bad}:3:" in r.stderr and "error:" in r.stderr
        assert not (tmp_path / "x.png").exists()


def test_cli_unknown_scene_exits_2(sussman_file, tmp_path):
    for cmd in (render, plot):
        r = CliRunner().invoke(cmd, [str(sussman_file), "--scene", "no_such_scene", "-o", str(tmp_path / "x.png")])
        assert r.exit_code == 2
        assert "no_such_scene" in r.stderr


def test_cli_variables_not_in_robot_exit_1(sussman_file, tmp_path):
    r = CliRunner().invoke(render, [str(sussman_file), "--scene", "ur5_blocks", "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 1
    assert "variables not in robot" in r.stderr and "panda_joint1" in r.stderr


def test_cli_unknown_format_is_a_usage_error(sussman_file, tmp_path):
    r = CliRunner().invoke(render, [str(sussman_file), "-o", str(tmp_path / "x.bmp")])
    assert r.exit_code == 2 and "unknown format '.bmp'" in r.stderr
    r = CliRunner().invoke(plot, [str(sussman_file), "-o", str(tmp_path / "x.gif")])
    assert r.exit_code == 2


def test_pictures_show_the_trajectory_the_executor_streams(panda):
    from tmkit_executor.stream import build_schedule

    ready = panda.group_values(panda.start_q)
    w = np.repeat(ready[None, :], 201, axis=0)
    w[:, 0] += np.linspace(0.0, 1.0, 201)
    plan = Plan([Action("SWEEP"), MotionPlan(panda.group, w)])
    tl = rnd.plan_timeline(panda, plan)
    sch = build_schedule(panda, plan, rate=250.0)
    assert tl.duration == pytest.approx(sch.duration)
    for k in range(0, len(sch), 3):
        q, qd, _, _ = tl.sample(sch.time(k))
        assert np.allclose(q, sch.positions[k], atol=1e-12) and np.allclose(qd, sch.velocities[k], atol=1e-12)
    # one smooth velocity profile: up, then down, never back to rest in between
    (seg,) = tl.segments
    ts = np.linspace(seg.t0, seg.t1, 2000)
    v = np.array([tl.sample(float(t))[1][0] for t in ts])
    assert np.all(v[1:-1] > 0)
    peak = int(np.argmax(v))
    assert np.all(np.diff(v[: peak + 1]) >= -1e-9) and np.all(np.diff(v[peak:]) <= 1e-9)


# --------------------------------------------------------------------------- start headers


def _headed_plan(panda, tmp_path):
    """A plan that starts away from the scene's start, with its start header in front, and
    one-waypoint start files: at the header, and at the scene's start."""
    from tmkit_planner.planfile.start import with_start_header

    a = panda.group_values(panda.start_q).copy()
    a[0] += 0.8
    b = a.copy()
    b[1] += 0.3
    at_a = panda.q_from_dict(dict(zip(panda.group, a, strict=True)))
    body = Plan([Action("MOVE"), MotionPlan(panda.group, np.stack([a, b]))])
    headed = tmp_path / "headed.tmp"
    planfile.write_file(with_start_header(body, panda.joint_names, at_a), headed)
    there, scene_start = tmp_path / "there.tmp", tmp_path / "scene_start.tmp"
    planfile.write_file(Plan([MotionPlan(panda.joint_names, at_a[None, :])]), there)
    planfile.write_file(Plan([MotionPlan(panda.joint_names, panda.start_q[None, :])]), scene_start)
    return headed, there, scene_start


def test_a_start_header_is_the_start_not_a_step_of_its_own(panda, sussman):
    """What ``tmkit plan`` writes (a start header, then the actions) has one panel and one
    timeline step per action after the start, as the same plan without its header does;
    other ops before the first action still form a step."""
    from tmkit_planner.planfile.start import with_start_header

    headed = with_start_header(sussman, panda.joint_names, panda.start_q)
    steps = rnd.plan_steps(panda, headed)
    assert [s.caption for s in steps] == [s.caption for s in rnd.plan_steps(panda, sussman)]
    assert len(steps) == 7 and "(before the first action)" not in [s.caption for s in steps]
    tl = rnd.plan_timeline(panda, headed)
    assert len(tl.step_times) == 7 and tl.captions == rnd.plan_timeline(panda, sussman).captions
    q = panda.group_values(panda.start_q)
    loose = Plan([MotionPlan(panda.group, np.stack([q, q])), *headed.ops])
    assert rnd.plan_steps(panda, loose)[1].caption == "(before the first action)"


@pytest.mark.slow
def test_cli_render_and_plot_start_from_the_plans_start_header(panda, tmp_path):
    headed, there, scene_start = _headed_plan(panda, tmp_path)
    pictures = {}
    for name, extra in [("header", []), ("there", ["--start", str(there)]), ("scene", ["--start", str(scene_start)])]:
        out = tmp_path / f"{name}.png"
        r = CliRunner().invoke(render, [str(headed), "-o", str(out), "--dpi", "40", "--title", "t", *extra])
        assert r.exit_code == 0, r.output
        pictures[name] = _rgb(out)
    # without --start the start panel shows the header's configuration, as with --start at it
    assert np.array_equal(pictures["header"], pictures["there"])
    assert not np.array_equal(pictures["header"], pictures["scene"])
    outs = {}
    for name, extra in [("header", []), ("there", ["--start", str(there)])]:
        out = tmp_path / f"j_{name}.png"
        r = CliRunner().invoke(plot, [str(headed), "-o", str(out), "--dpi", "40", "--title", "t", *extra])
        assert r.exit_code == 0, r.output
        outs[name] = _rgb(out)
    assert np.array_equal(outs["header"], outs["there"])


def test_cli_bad_start_header_is_named(tmp_path):
    bad = tmp_path / "bad_header.tmp"
    bad.write_text("m no_such_joint\np 0.5\na MOVE\n")
    for cmd in (render, plot):
        r = CliRunner().invoke(cmd, [str(bad), "-o", str(tmp_path / "x.png")])
        assert r.exit_code == 1
        assert f"{bad}: start header: error:" in r.stderr and "no_such_joint" in r.stderr
        assert not (tmp_path / "x.png").exists()
