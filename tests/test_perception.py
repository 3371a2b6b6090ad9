"""Perception types, the true COM, table completion and the COM predictors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from _perception_fixtures import SAMPLE_SCENES, UNIFORM_SCENES, load_sample_scene
from regrasp.errors import InvalidArgumentError
from regrasp.geometry import pose_from_xyz_rpy
from regrasp.perception import (AntipodalGraspPredictor, ComPredictor, GraspPredictor, Grasps, GripperGeometry,
                                OracleComPredictor, Plane, PointCloud, TableCompletionComPredictor, complete_on_table,
                                grasps_from_contact_graspnet, table_plane_from_spec, true_center_of_mass,
                                world_to_object)
from regrasp.perception.camera import default_camera_pose, look_at, simulate_depth_camera
from regrasp.specs import Box, Cylinder, Mesh, ObjectSpec, Part, Sphere, TableSpec


def _obj(*parts: Part) -> ObjectSpec:
    return ObjectSpec(name="o", parts=parts, friction=0.6)


# ----------------------------------------------------------------------------- data types


def test_plane_normalises_and_measures_heights():
    plane = Plane(np.array([0.0, 0.0, 0.7]), np.array([0.0, 0.0, 2.0]))
    assert np.allclose(plane.normal, [0, 0, 1])
    assert np.allclose(plane.signed_distance(np.array([[1.0, 2.0, 0.75], [0, 0, 0.6]])), [0.05, -0.1])


def test_table_plane_from_spec():
    table = TableSpec(size=(0.8, 1.4, 0.72), pose=pose_from_xyz_rpy([0.95, 0, 0.36], [0, 0, 0]))
    plane = table_plane_from_spec(table)
    assert plane.point[2] == pytest.approx(0.72)
    assert np.allclose(plane.normal, [0, 0, 1])


@pytest.mark.parametrize("kwargs, name", [
    (dict(points=np.zeros((3, 2))), "points"),
    (dict(points=np.array([[0.0, np.nan, 0.0]])), "points"),
    (dict(points=np.zeros((3, 3)), normals=np.zeros((2, 3))), "normals"),
    (dict(points=np.zeros((3, 3)), camera_pose=np.zeros((4, 4))), "camera_pose"),
])
def test_point_cloud_rejects_bad_arrays_by_name(kwargs, name):
    with pytest.raises(InvalidArgumentError) as err:
        PointCloud(**kwargs)
    assert err.value.name == name


def test_plane_rejects_zero_normal():
    with pytest.raises(InvalidArgumentError, match="normal"):
        Plane(np.zeros(3), np.zeros(3))


def test_grasps_validate_and_convert_frames():
    object_pose = pose_from_xyz_rpy([0.8, -0.1, 0.72], [0, 0, 0.7])
    world = np.stack([pose_from_xyz_rpy([0.8, -0.1, 0.76], [0, math.pi / 2, 0]),
                      pose_from_xyz_rpy([0.85, -0.1, 0.74], [0.3, 0.2, 0.1])])
    grasps = Grasps.from_world(world, object_pose, np.array([0.03, 0.05]), np.array([0.9, 0.1]))
    assert len(grasps) == 2
    assert np.allclose(grasps.in_world(object_pose), world)
    # the first grasp sits 4 cm above the object origin, whatever the object's yaw
    assert np.allclose(grasps.poses[0, :3, 3], [0, 0, 0.04])
    assert np.allclose(grasps.take(np.array([1])).widths, [0.05])
    assert len(Grasps.empty()) == 0
    with pytest.raises(InvalidArgumentError, match="scores"):
        Grasps(world, np.array([0.03, 0.05]), np.array([0.9, 1.5]))
    bad = world.copy()
    bad[0, :3, :3] *= 2
    with pytest.raises(InvalidArgumentError, match="poses"):
        Grasps(bad, np.array([0.03, 0.05]), np.array([0.9, 0.1]))


def test_world_to_object():
    pose = pose_from_xyz_rpy([1.0, 0.0, 0.7], [0, 0, math.pi / 2])
    assert np.allclose(world_to_object(np.array([1.0, 0.1, 0.75]), pose), [0.1, 0.0, 0.05])


def test_gripper_geometry_boxes_in_the_grasp_frame():
    g = GripperGeometry()
    assert g.max_grasp_width_m == pytest.approx(0.095)
    centres, half = g.boxes()
    # fingers: inner faces at y = ±0.05 when fully open, tips at x = +0.031
    assert centres[0, 1] - half[0, 1] == pytest.approx(0.05)
    assert centres[1, 1] + half[1, 1] == pytest.approx(-0.05)
    assert centres[0, 0] + half[0, 0] == pytest.approx(0.031)
    # palm: front face at x = -0.032
    assert centres[2, 0] + half[2, 0] == pytest.approx(-0.032)
    closed = g.boxes(0.02)[0]
    assert closed[0, 1] - half[0, 1] == pytest.approx(0.01)
    with pytest.raises(InvalidArgumentError, match="opening_m"):
        g.boxes(0.2)
    with pytest.raises(InvalidArgumentError, match="finger_length_m"):
        GripperGeometry(finger_length_m=-1.0)


def test_contact_graspnet_grasps_become_fetch_grasps():
    # camera 1 m above an object, looking down; CGN approaches along the optical axis
    camera = look_at([0.8, 0.0, 1.72], [0.8, 0.0, 0.72], up=(1.0, 0.0, 0.0))
    object_pose = pose_from_xyz_rpy([0.8, 0.0, 0.72], [0, 0, 0])
    cgn = np.eye(4)
    cgn[:3, 3] = [0.0, 0.0, 0.8]  # hand base 0.8 m along the optical axis
    wide = cgn.copy()
    grasps = grasps_from_contact_graspnet(np.stack([cgn, wide]), np.array([0.7, 1.2]), np.array([0.04, 0.12]),
                                          camera, object_pose)
    assert len(grasps) == 1  # 12 cm is wider than the Fetch opens
    pose = grasps.poses[0]
    assert np.allclose(pose[:3, 0], [0, 0, -1])            # approach: the optical axis, down
    assert np.allclose(pose[:3, 1], camera[:3, 0])          # closing: CGN's x, the image's right
    assert np.allclose(pose[:3, 3], [0, 0, 1.0 - 0.8 - 0.1034])  # fingertips 0.1034 m past the hand base
    assert grasps.scores[0] == pytest.approx(0.7) and grasps.widths[0] == pytest.approx(0.04)


def test_defaults_satisfy_the_protocols():
    assert isinstance(AntipodalGraspPredictor(), GraspPredictor)
    assert isinstance(TableCompletionComPredictor(), ComPredictor)
    assert isinstance(OracleComPredictor(np.zeros(3), rng=np.random.default_rng(0)), ComPredictor)


# ----------------------------------------------------------------------------- true COM


def test_true_com_of_primitives_is_their_pose():
    box = Part(shape=Box(size=(0.1, 0.2, 0.3)), mass=1.0, pose=pose_from_xyz_rpy([0, 0, 0.15], [0.3, 0, 0]))
    assert np.allclose(true_center_of_mass(_obj(box)), [0, 0, 0.15])
    cyl = Part(shape=Cylinder(radius=0.03, length=0.1), mass=0.2, pose=pose_from_xyz_rpy([0.01, 0, 0.05], [0, 0, 0]))
    assert np.allclose(true_center_of_mass(_obj(cyl)), [0.01, 0, 0.05])


def test_true_com_of_a_two_part_composite():
    # 1 kg at (0, 0, 0.01) and 3 kg at (0.2, 0, 0.02): COM = (0.15, 0, 0.0175)
    a = Part(shape=Box(size=(0.2, 0.02, 0.02)), mass=1.0, pose=pose_from_xyz_rpy([0, 0, 0.01], [0, 0, 0]))
    b = Part(shape=Sphere(radius=0.02), mass=3.0, pose=pose_from_xyz_rpy([0.2, 0, 0.02], [0, 0, 0]))
    assert np.allclose(true_center_of_mass(_obj(a, b)), [0.15, 0.0, 0.0175])


def test_true_com_of_the_hammer():
    obj = load_sample_scene("rearrange-hammer-far").object
    m1, m2 = 0.175616, 0.988416
    expected = [(m2 * 0.156) / (m1 + m2), 0.0, (m1 * 0.016 + m2 * 0.018) / (m1 + m2)]
    assert np.allclose(true_center_of_mass(obj), expected)


def test_true_com_of_a_mesh_part(tmp_path):
    # a box mesh whose own centroid is at (0.01, 0.02, 0.03), placed 0.1 m along x
    mesh = trimesh.creation.box(extents=(0.04, 0.02, 0.06))
    mesh.apply_translation([0.01, 0.02, 0.03])
    path = tmp_path / "part.stl"
    mesh.export(path)
    part = Part(shape=Mesh(file=path), mass=0.5, pose=pose_from_xyz_rpy([0.1, 0, 0], [0, 0, 0]))
    assert np.allclose(true_center_of_mass(_obj(part)), [0.11, 0.02, 0.03], atol=1e-9)
    scaled = Part(shape=Mesh(file=path, scale=(2.0, 2.0, 2.0)), mass=0.5, pose=np.eye(4))
    assert np.allclose(true_center_of_mass(_obj(scaled)), [0.02, 0.04, 0.06], atol=1e-9)


def test_true_com_rejects_a_missing_mesh(tmp_path):
    part = Part(shape=Mesh(file=tmp_path / "nope.stl"), mass=0.5, pose=np.eye(4))
    with pytest.raises(InvalidArgumentError, match="file"):
        true_center_of_mass(_obj(part))


# ----------------------------------------------------------------------------- completion


def _top_face_cloud(size, yaw, centre_xy, table_z, spacing=0.002):
    """Only the top face of a box resting on a table: what extrusion must complete."""
    sx, sy, sz = size
    u, v = np.meshgrid(np.arange(-sx / 2, sx / 2 + 1e-9, spacing), np.arange(-sy / 2, sy / 2 + 1e-9, spacing))
    local = np.column_stack([u.ravel(), v.ravel(), np.full(u.size, sz)])
    pose = pose_from_xyz_rpy([*centre_xy, table_z], [0, 0, yaw])
    return PointCloud(local @ pose[:3, :3].T + pose[:3, 3], object_pose=pose), pose


def test_completion_of_a_top_face_recovers_the_box():
    cloud, pose = _top_face_cloud((0.19, 0.065, 0.27), 0.37, (0.78, -0.04), 0.73)
    plane = Plane(np.array([0, 0, 0.73]), np.array([0, 0, 1.0]))
    shape = complete_on_table(cloud, plane)
    assert shape.volume_m3 == pytest.approx(0.19 * 0.065 * 0.27, rel=0.02)
    assert np.allclose(shape.centroid_world(), pose[:3, :3] @ [0, 0, 0.135] + pose[:3, 3], atol=1e-3)
    inside = pose[:3, :3] @ np.array([[0.09, 0.03, 0.01], [-0.09, -0.03, 0.26]]).T + pose[:3, 3][:, None]
    outside = pose[:3, :3] @ np.array([[0.1, 0.0, 0.1], [0.0, 0.0, 0.28]]).T + pose[:3, 3][:, None]
    assert shape.contains(inside.T).all()
    assert not shape.contains(outside.T).any()
    points, normals = shape.surface()
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    # wall normals are horizontal and point away from the box axis
    walls = np.abs(normals[:, 2]) < 0.5
    radial = points[walls, :2] - pose[:2, 3]
    assert (np.einsum("ij,ij->i", radial, normals[walls, :2]) > 0).all()


def test_completion_needs_points_above_the_table():
    plane = Plane(np.zeros(3), np.array([0, 0, 1.0]))
    with pytest.raises(InvalidArgumentError, match="object_cloud"):
        complete_on_table(PointCloud(np.zeros((50, 3))), plane)


@pytest.fixture(scope="module")
def observations():
    out = {}
    for name in SAMPLE_SCENES:
        scene = load_sample_scene(name)
        camera = default_camera_pose(scene.object.start[:3, 3])
        out[name] = (scene, simulate_depth_camera(scene, camera, np.random.default_rng(7)))
    return out


@pytest.mark.parametrize("name", UNIFORM_SCENES)
def test_com_estimate_within_1cm_on_uniform_sample_scenes(observations, name):
    scene, obs = observations[name]
    com = TableCompletionComPredictor()(obs.object_cloud, table_plane_from_spec(scene.table))
    start = scene.object.start
    true = start[:3, :3] @ true_center_of_mass(scene.object) + start[:3, 3]
    assert np.linalg.norm(com - true) < 0.01
    # in the object frame too, which is what a plan records
    assert np.linalg.norm(world_to_object(com, start) - true_center_of_mass(scene.object)) < 0.01


def test_com_estimate_of_the_hammer_is_off_by_its_density(observations):
    scene, obs = observations["rearrange-hammer-far"]
    com = world_to_object(TableCompletionComPredictor()(obs.object_cloud, table_plane_from_spec(scene.table)),
                          scene.object.start)
    true = true_center_of_mass(scene.object)
    # uniform density puts the COM about 8 cm toward the handle (-x in the object frame)
    assert -0.09 < com[0] - true[0] < -0.07


def test_oracle_com_predictor_is_seeded():
    true = np.array([0.8, 0.0, 0.8])
    a = OracleComPredictor(true, 0.005, rng=np.random.default_rng(3))
    b = OracleComPredictor(true, 0.005, rng=np.random.default_rng(3))
    cloud = PointCloud(np.zeros((1, 3)))
    plane = Plane(np.zeros(3), np.array([0, 0, 1.0]))
    draws_a = np.array([a(cloud, plane) for _ in range(2000)])
    draws_b = np.array([b(cloud, plane) for _ in range(2000)])
    assert np.array_equal(draws_a, draws_b)
    assert np.allclose(draws_a.mean(axis=0), true, atol=0.0005)
    assert np.allclose(draws_a.std(axis=0), 0.005, rtol=0.1)
    exact = OracleComPredictor(true, 0.0, rng=np.random.default_rng(0))
    assert np.array_equal(exact(cloud, plane), true)
    with pytest.raises(InvalidArgumentError, match="sigma_m"):
        OracleComPredictor(true, -1.0, rng=np.random.default_rng(0))
    with pytest.raises(InvalidArgumentError, match="rng"):
        OracleComPredictor(true, 0.01, rng=None)  # type: ignore[arg-type]
