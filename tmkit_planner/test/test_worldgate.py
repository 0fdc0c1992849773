"""The world validator and the adoption rules (tmkit_planner.scene.worldgate)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldError, WorldState
from tmkit_planner.scene.worldgate import MAX_VERSION, WorldGate, check_values, validate_world


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture
def w0(scene):
    return WorldState.initial(scene)


def _pose(w: WorldState, frame: str, pose) -> WorldState:
    return dataclasses.replace(
        w, poses=tuple(tuple(pose) if f == frame else p for f, p in zip(w.frames, w.poses, strict=True))
    )


def _joint(w: WorldState, k: int, value: float) -> WorldState:
    pos = list(w.positions)
    pos[k] = value
    return dataclasses.replace(w, positions=tuple(pos))


def test_the_initial_world_is_valid(scene, w0):
    q, st = validate_world(w0, scene)
    assert list(q) == list(scene.start_q) and st.names == scene.initial_state.names


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda w: _joint(w, 2, math.nan), "joint panda_joint3 is not finite (nan)"),
        (lambda w: _joint(w, 0, math.inf), "joint panda_joint1 is not finite (inf)"),
        (lambda w: _joint(w, 0, 10.0), "joint panda_joint1 is outside its limits"),
        (lambda w: _pose(w, "block_a", (math.nan, 0, 0, 0, 0, 0, 1)), "the pose of frame block_a is not finite (x)"),
        (lambda w: _pose(w, "block_a", (0, 0, 0, 0, 0, math.inf, 1)), "the pose of frame block_a is not finite (qz)"),
        (lambda w: _pose(w, "block_a", (0, 0, 0, 0, 0, 0, 1.05)), "quaternion of frame block_a is not of unit length"),
        (lambda w: _pose(w, "block_a", (0, 0, 0, 0, 0, 0)), "the pose of frame block_a needs 7 numbers"),
        (lambda w: dataclasses.replace(w, version=2**64 - 1), "version must be within 1 .. 2^53 - 1"),
        (lambda w: dataclasses.replace(w, version=MAX_VERSION + 1), "version must be within 1 .. 2^53 - 1"),
        (lambda w: dataclasses.replace(w, version=0), "version must be within"),
        (lambda w: dataclasses.replace(w, scene="ur5_blocks"), "a world of scene 'ur5_blocks', not of 'panda_blocks'"),
        (
            lambda w: dataclasses.replace(w, joint_names=w.joint_names[1:], positions=w.positions[1:]),
            "joints of the robot missing: panda_joint1",
        ),
        (
            lambda w: dataclasses.replace(
                w, joint_names=(*w.joint_names, "panda_joint1"), positions=(*w.positions, 0.0)
            ),
            "joint panda_joint1 is given twice",
        ),
        (
            lambda w: dataclasses.replace(w, joint_names=("bogus", *w.joint_names[1:])),
            "joint bogus is not a joint of the robot",
        ),
        (
            lambda w: dataclasses.replace(
                w, frames=(*w.frames, "block_z"), parents=(*w.parents, "table"), poses=(*w.poses, (0,) * 6 + (1,))
            ),
            "frames not in scene panda_blocks: block_z",
        ),
        (
            lambda w: dataclasses.replace(w, frames=w.frames[:-1], parents=w.parents[:-1], poses=w.poses[:-1]),
            "frames missing from the world",
        ),
        (
            lambda w: dataclasses.replace(
                w, parents=tuple("nowhere" if f == "block_a" else p for f, p in zip(w.frames, w.parents, strict=True))
            ),
            "frame 'block_a' has unknown parent 'nowhere'",
        ),
        (
            lambda w: dataclasses.replace(w, held=(("block_a", "table"),)),
            "listed as held but does not hang from the robot",
        ),
    ],
)
def test_a_bad_world_is_refused_naming_the_problem(scene, w0, change, message):
    with pytest.raises(WorldError, match=None) as e:
        validate_world(change(w0), scene)
    assert message in str(e.value)
    assert "collision" not in str(e.value)


def test_misaligned_arrays_are_refused(w0):
    with pytest.raises(WorldError, match="must be aligned"):
        dataclasses.replace(w0, poses=w0.poses[:-1])
    with pytest.raises(WorldError, match="joint names but"):
        dataclasses.replace(w0, positions=w0.positions[:-1])


def test_versions_only_increase_from_one_sender_and_a_new_sender_starts_afresh(scene, w0):
    g = WorldGate(scene)
    assert g.offer(dataclasses.replace(w0, version=3), "exec").adopted
    again = g.offer(dataclasses.replace(w0, version=3, stamp_ns=5), "exec")  # a repeat (only the stamp differs)
    assert again.adopted and again.repeat
    other = g.offer(_joint(dataclasses.replace(w0, version=3), 0, 0.5), "exec")
    assert not other.adopted and "other content" in other.reason
    low = g.offer(dataclasses.replace(w0, version=2), "exec")
    assert not low.adopted and "below the last one" in low.reason
    assert g.offer(dataclasses.replace(w0, version=4), "exec").adopted
    assert g.last_version("exec") == 4
    # the executor restarted: a new publisher, from version 1 again
    assert g.offer(w0, "exec-restarted").adopted


def test_a_refusal_is_reported_once_per_reason(scene, w0):
    g = WorldGate(scene)
    nan = _joint(w0, 2, math.nan)
    first = [g.offer(dataclasses.replace(nan, version=v), "x") for v in range(1, 6)]
    assert [v.log for v in first] == [True, False, False, False, False]
    assert all(not v.adopted for v in first)
    # a new reason logs again, the old one does not
    assert g.offer(dataclasses.replace(w0, version=2**64 - 1), "x").log
    assert not g.offer(dataclasses.replace(nan, version=9), "x").log
    assert g.refuse("y", "not the executor").log and not g.refuse("y", "not the executor").log


def test_a_refused_world_does_not_move_the_last_version(scene, w0):
    g = WorldGate(scene)
    assert g.offer(dataclasses.replace(w0, version=2), "exec").adopted
    assert not g.offer(dataclasses.replace(_joint(w0, 0, math.nan), version=3), "exec").adopted
    assert g.last_version("exec") == 2
    assert g.offer(dataclasses.replace(w0, version=3), "exec").adopted  # the real 3 is not blocked


def test_a_requests_world_is_checked_for_finite_values_and_its_version(w0):
    check_values(dataclasses.replace(w0, joint_names=w0.joint_names[:2], positions=w0.positions[:2]))  # partial: ok
    with pytest.raises(WorldError, match="joint panda_joint3 is not finite"):
        check_values(_joint(w0, 2, math.nan))
    with pytest.raises(WorldError, match="pose of frame block_b is not finite"):
        check_values(_pose(w0, "block_b", (0, math.nan, 0, 0, 0, 0, 1)))
    with pytest.raises(WorldError, match="version must be within"):
        check_values(dataclasses.replace(w0, version=2**64 - 1))
