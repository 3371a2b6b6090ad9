"""The simulated depth camera: conventions, what it sees, noise and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from _perception_fixtures import SAMPLE_SCENES, load_sample_scene
from regrasp.errors import InvalidArgumentError
from regrasp.geometry import pose_from_xyz_rpy
from regrasp.meshes import shape_mesh
from regrasp.perception.camera import (DEFAULT_HEAD_EYE, DepthCamera, default_camera_pose, link_to_optical,
                             look_at, simulate_depth_camera)
from regrasp.specs import Box, GripperSpec, ObjectSpec, Obstacle, Part, RobotSpec, SceneSpec, TableSpec


def _box_scene(obstacles=()) -> SceneSpec:
    """A 0.2 x 0.1 x 0.1 box resting at (1, 0) on a table whose top is at 0.7 m."""
    part = Part(shape=Box(size=(0.2, 0.1, 0.1)), mass=1.0, pose=pose_from_xyz_rpy([0, 0, 0.05], [0, 0, 0]))
    return SceneSpec(
        name="box", robot=RobotSpec(name="fetch"),
        table=TableSpec(size=(1.0, 1.0, 0.7), pose=pose_from_xyz_rpy([1.0, 0, 0.35], [0, 0, 0])),
        obstacles=tuple(obstacles),
        object=ObjectSpec(name="box", parts=(part,), friction=0.6, start=pose_from_xyz_rpy([1.0, 0, 0.7], [0, 0, 0]),
                          goal=pose_from_xyz_rpy([1.0, 0.2, 0.7], [0, 0, 0])),
        gripper=GripperSpec(max_holding_torque=0.1))


def test_look_at_uses_the_optical_convention():
    pose = look_at([0.0, 0.0, 1.0], [1.0, 0.0, 1.0])
    assert np.allclose(pose[:3, 2], [1, 0, 0])   # z forward
    assert np.allclose(pose[:3, 0], [0, -1, 0])  # x to the image's right
    assert np.allclose(pose[:3, 1], [0, 0, -1])  # y down
    assert np.allclose(pose[:3, 3], [0, 0, 1])
    with pytest.raises(InvalidArgumentError, match="target"):
        look_at([0, 0, 1], [0, 0, 1])
    with pytest.raises(InvalidArgumentError, match="up"):
        look_at([0, 0, 1], [0, 0, 0])


def test_link_to_optical_and_default_camera_pose():
    link = pose_from_xyz_rpy([0.1, 0, 1.4], [0, 0, 0])  # ROS link: x forward, z up
    optical = link_to_optical(link)
    assert np.allclose(optical, look_at([0.1, 0, 1.4], [1.1, 0, 1.4]))
    assert np.allclose(default_camera_pose([0, 0, 0], link, frame="link"), optical)
    assert np.allclose(default_camera_pose([0, 0, 0], optical), optical)
    stand_in = default_camera_pose([0.8, 0.0, 0.75])
    assert np.allclose(stand_in[:3, 3], DEFAULT_HEAD_EYE)
    assert np.allclose(stand_in[:3, 2], np.array([0.7, 0.0, -0.65]) / math.hypot(0.7, 0.65))


def test_depth_camera_validates():
    with pytest.raises(InvalidArgumentError, match="width_px"):
        DepthCamera(width_px=0)
    with pytest.raises(InvalidArgumentError, match="hfov_rad"):
        DepthCamera(hfov_rad=4.0)
    with pytest.raises(InvalidArgumentError, match="depth_noise_m"):
        DepthCamera(depth_noise_m=-0.1)


def test_depth_of_a_known_surface():
    scene = _box_scene()
    camera = DepthCamera(width_px=64, height_px=48, depth_noise_m=0.0)
    pose = look_at([1.0, 0.0, 1.5], [1.0, 0.0, 0.0], up=(1.0, 0.0, 0.0))  # straight down
    obs = simulate_depth_camera(scene, pose, np.random.default_rng(0), camera=camera)
    # the centre pixels look at the box top, 1.5 - 0.8 = 0.7 m below the camera
    centre = obs.depth_m[23:25, 31:33]
    assert np.allclose(centre, 0.7, atol=1e-5)
    assert np.allclose(obs.object_cloud.points[:, 2].max(), 0.8, atol=1e-5)
    # a pixel's depth is its camera-frame z: an off-centre pixel on the table top
    f = camera.focal_px
    u, v = 2, 2
    ray = np.array([(u + 0.5 - 32) / f, (v + 0.5 - 24) / f, 1.0])
    assert obs.depth_m[v, u] == pytest.approx(0.8, abs=1e-5)  # table top at 0.7 m, 0.8 m below
    point = pose[:3, :3] @ (ray * 0.8) + pose[:3, 3]
    assert point[2] == pytest.approx(0.7, abs=1e-5)
    # normals of the top face point up, toward the camera
    top = obs.object_cloud.points[:, 2] > 0.8 - 1e-4
    assert np.allclose(obs.object_cloud.normals[top], [0, 0, 1], atol=1e-6)


def test_max_range_drops_far_returns():
    scene = _box_scene()
    pose = look_at([1.0, 0.0, 1.5], [1.0, 0.0, 0.0], up=(1.0, 0.0, 0.0))
    camera = DepthCamera(width_px=32, height_px=24, max_range_m=0.75, depth_noise_m=0.0)
    obs = simulate_depth_camera(scene, pose, np.random.default_rng(0), camera=camera)
    assert len(obs.scene_cloud) == len(obs.object_cloud) > 0  # only the box top is within range
    assert np.nanmax(obs.depth_m) <= 0.75


@pytest.fixture(scope="module")
def sample_observations():
    out = {}
    for name in SAMPLE_SCENES:
        scene = load_sample_scene(name)
        out[name] = (scene, simulate_depth_camera(scene, default_camera_pose(scene.object.start[:3, 3]),
                                                  np.random.default_rng(1)))
    return out


@pytest.mark.parametrize("name", SAMPLE_SCENES)
def test_the_head_camera_sees_each_sample_object(sample_observations, name):
    scene, obs = sample_observations[name]
    obj, full = obs.object_cloud, obs.scene_cloud
    assert len(obj) > 1000
    assert len(full) > 10 * len(obj)
    assert np.allclose(obj.object_pose, scene.object.start)
    assert obj.camera_pose is not None and full.object_pose is None
    # the segment is a subset of the scene cloud
    full_set = {tuple(p) for p in np.round(full.points, 9)}
    assert all(tuple(p) in full_set for p in np.round(obj.points[::50], 9))
    # its points lie on the true object, within the depth noise (1 mm, 5 sigma)
    mesh = trimesh.util.concatenate([shape_mesh(p.shape, scene.object.start @ p.pose, "p")
                                     for p in scene.object.parts])
    _, dist, _ = trimesh.proximity.closest_point(mesh, obj.points[::10])
    assert np.max(dist) < 0.005
    # normals face the camera
    view = obj.camera_pose[:3, 3] - obj.points
    assert (np.einsum("ij,ij->i", view, obj.normals) > 0).all()


def test_a_single_view_sees_only_part_of_the_object(sample_observations):
    scene, obs = sample_observations["direct-cereal"]
    start = scene.object.start
    local = (obs.object_cloud.points - start[:3, 3]) @ start[:3, :3]
    normals = obs.object_cloud.normals @ start[:3, :3]
    camera_local = (obs.object_cloud.camera_pose[:3, 3] - start[:3, 3]) @ start[:3, :3]
    # the camera is on the object's -x, +y side (object frame): the +x and -y faces are hidden
    assert camera_local[0] < -0.095 and camera_local[1] > 0.0325
    assert not np.any(normals[:, 0] > 0.9) and not np.any(normals[:, 1] < -0.9)
    assert np.any(normals[:, 0] < -0.9) and np.any(normals[:, 1] > 0.9)
    assert np.any(local[:, 2] > 0.27 - 0.003)  # the top is seen


def test_noise_is_seeded_and_gaussian():
    scene = _box_scene()
    pose = look_at([0.3, 0.0, 1.3], [1.0, 0.0, 0.75])
    camera = DepthCamera(width_px=160, height_px=120, depth_noise_m=0.002)
    a = simulate_depth_camera(scene, pose, np.random.default_rng(5), camera=camera)
    b = simulate_depth_camera(scene, pose, np.random.default_rng(5), camera=camera)
    c = simulate_depth_camera(scene, pose, np.random.default_rng(6), camera=camera)
    clean = simulate_depth_camera(scene, pose, np.random.default_rng(0),
                                  camera=DepthCamera(width_px=160, height_px=120, depth_noise_m=0.0))
    assert np.array_equal(a.scene_cloud.points, b.scene_cloud.points)
    assert not np.array_equal(a.scene_cloud.points, c.scene_cloud.points)
    err = (a.depth_m - clean.depth_m)[np.isfinite(clean.depth_m)]
    assert abs(err.mean()) < 2e-4
    assert err.std() == pytest.approx(0.002, rel=0.05)


def test_obstacles_occlude_and_are_labelled():
    wall = Obstacle(name="wall", shape=Box(size=(0.02, 0.6, 0.4)), pose=pose_from_xyz_rpy([0.8, 0, 0.9], [0, 0, 0]))
    scene = _box_scene([wall])
    pose = look_at([0.3, 0.0, 0.8], [1.0, 0.0, 0.75])  # low: the wall hides the box
    obs = simulate_depth_camera(scene, pose, np.random.default_rng(0), camera=DepthCamera(width_px=80, height_px=60))
    assert len(obs.object_cloud) == 0
    assert (obs.labels == 0).sum() > 0
    with pytest.raises(InvalidArgumentError, match="rng"):
        simulate_depth_camera(scene, pose, 0)  # type: ignore[arg-type]
