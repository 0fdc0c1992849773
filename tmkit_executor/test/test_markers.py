"""Scene markers and robot_description built from a scene (no DDS)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from tmkit_executor.ros import markers
from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


def test_objects_are_shapes_with_their_size_and_world_pose(scene):
    chk = Checker(scene)
    shapes = markers.scene_shapes(chk, scene.start_q, scene.initial_state)
    by_name = {s.name: s for s in shapes}
    assert {"table", "block_a", "block_b", "block_c"} <= set(by_name)
    assert all(not s.robot for s in shapes)
    c = by_name["block_c"]
    assert c.kind == "box" and c.scale == pytest.approx((0.05, 0.05, 0.05))
    pose = chk.frame_pose("block_c", scene.start_q, scene.initial_state)
    assert np.allclose(c.pose[:3], pose.translation)
    assert np.isclose(np.linalg.norm(c.pose[3:]), 1.0)


def test_a_held_object_moves_with_the_hand(scene):
    chk = Checker(scene)
    q = scene.start_q.copy()
    held = chk.reparent(scene.initial_state, q, "block_c", scene.end_effector)
    q2 = q.copy()
    q2[0] += 0.5
    before = {s.name: s for s in markers.scene_shapes(chk, q, held)}
    after = {s.name: s for s in markers.scene_shapes(chk, q2, held)}
    assert not np.allclose(before["block_c"].pose[:3], after["block_c"].pose[:3], atol=1e-3)
    assert np.allclose(before["table"].pose, after["table"].pose)


def test_the_robot_geometries_are_added_on_request(scene):
    chk = Checker(scene)
    objects = markers.scene_shapes(chk, scene.start_q, scene.initial_state)
    everything = markers.scene_shapes(chk, scene.start_q, scene.initial_state, include_robot=True)
    robot = [s for s in everything if s.robot]
    assert robot and len(everything) == len(objects) + len(robot)
    meshes = [s for s in robot if s.kind == "mesh"]
    assert meshes and all(s.mesh and os.path.isfile(s.mesh) for s in meshes)


def test_marker_array_ids_namespaces_and_delete_all(scene):
    chk = Checker(scene)
    shapes = markers.scene_shapes(chk, scene.start_q, scene.initial_state, include_robot=True)
    stamp = Time(sec=3, nanosec=4)
    arr = markers.to_marker_array(shapes, stamp, "base", delete_first=True)
    first, rest = arr.markers[0], arr.markers[1:]
    assert first.action == Marker.DELETEALL and first.header.frame_id == "base"
    assert len(rest) == len(shapes)
    assert all(m.header.frame_id == "base" and m.header.stamp == stamp and m.action == Marker.ADD for m in rest)
    for ns in (markers.OBJECTS_NS, markers.ROBOT_NS):
        ids = [m.id for m in rest if m.ns == ns]
        assert ids == list(range(len(ids))) and ids
    block = next(m for m in rest if m.text == "block_c")
    assert block.type == Marker.CUBE and block.ns == markers.OBJECTS_NS
    assert (block.scale.x, block.scale.y, block.scale.z) == pytest.approx((0.05, 0.05, 0.05))
    mesh = next(m for m in rest if m.type == Marker.MESH_RESOURCE)
    assert mesh.mesh_resource.startswith("file:///") and mesh.ns == markers.ROBOT_NS
    again = markers.to_marker_array(shapes, stamp)
    assert [m.id for m in again.markers] == [m.id for m in rest], "ids are stable"


def test_robot_description_has_absolute_mesh_uris(scene):
    urdf = markers.robot_description(scene)
    uris = [u.split('"')[0] for u in urdf.split('filename="')[1:]]
    assert uris and all(u.startswith("file://") and os.path.isfile(u[len("file://") :]) for u in uris)
    assert "package://" not in urdf
