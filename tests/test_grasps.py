"""Grasp quality (torque) with hand-computed numbers, and the antipodal grasp predictor."""

from __future__ import annotations

import math

import coal
import numpy as np
import pytest
import trimesh

from _perception_fixtures import SAMPLE_SCENES, load_sample_scene
from regrasp.errors import InvalidArgumentError
from regrasp.geometry import make_transform, pose_from_xyz_rpy
from regrasp.grasps import contact_torques, holding_torques, is_high_quality, pad_contact_points, rank_grasps
from regrasp.meshes import shape_mesh
from regrasp.perception import (AntipodalGraspPredictor, AntipodalSettings, Grasps, GripperGeometry, PointCloud,
                                TableCompletionComPredictor, default_camera_pose, estimate_table_plane, flipped,
                                simulate_depth_camera, table_plane_from_spec, true_center_of_mass, world_to_object)
from regrasp.specs import Box, Cylinder, ObjectSpec, Part

G = 9.81


def grasp(origin, x, y) -> np.ndarray:
    """A grasp frame (object frame) from its origin, approach x and closing axis y."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    x, y = x / np.linalg.norm(x), y / np.linalg.norm(y)
    return make_transform(origin, np.column_stack([x, y, np.cross(x, y)]))


TOP_DOWN = (0, 0, -1)


# ----------------------------------------------------------------------------- torque


def test_torque_on_a_box_with_a_horizontal_closing_axis():
    # box 0.2 x 0.06 x 0.1, 0.5 kg, COM at (0, 0, 0.05); a top-down grasp 3 cm off-centre
    com = np.array([0.0, 0.0, 0.05])
    poses = np.stack([grasp([0.03, 0, 0.08], TOP_DOWN, (0, 1, 0)),     # d = 0.03
                      grasp([-0.03, 0, 0.02], TOP_DOWN, (0, -1, 0)),   # d = 0.03, other side, other sign
                      grasp([0.0, 0.01, 0.09], TOP_DOWN, (0, 1, 0)),   # offset along the axis: d = 0
                      grasp([0.0, 0, 0.05], (1, 0, 0), (0, 0, 1))])    # vertical closing axis: τ = 0
    tau = holding_torques(poses, com, 0.5)
    assert tau == pytest.approx([0.5 * G * 0.03, 0.5 * G * 0.03, 0.0, 0.0], abs=1e-12)


def test_torque_with_a_tilted_closing_axis():
    # a = (1, 0, 1)/√2: a × ẑ = (0, -1/√2, 0); c - p = (0, 0.02, 0) → τ = m g 0.02/√2
    tau = holding_torques(grasp([0, -0.02, 0.05], (1, 0, -1), (1, 0, 1))[None], np.array([0, 0, 0.05]), 0.4)
    assert tau[0] == pytest.approx(0.4 * G * 0.02 / math.sqrt(2), abs=1e-12)


def test_torque_on_a_cylinder():
    # can: radius 0.033, COM on its axis at z = 0.061; every antipodal line crosses the axis
    com = np.array([0.0, 0.0, 0.061])
    angles = np.linspace(0, math.pi, 7)
    poses = np.stack([grasp([0, 0, z], (-math.sin(a), math.cos(a), 0), (math.cos(a), math.sin(a), 0))
                      for a in angles for z in (0.03, 0.1)])
    assert np.allclose(holding_torques(poses, com, 0.35), 0.0, atol=1e-15)
    # a chord 1 cm off the axis carries m g 0.01
    off = grasp([0, 0.01, 0.06], (0, 0, -1), (1, 0, 0))
    assert holding_torques(off[None], com, 0.35)[0] == pytest.approx(0.35 * G * 0.01)


def test_torque_on_a_two_part_composite():
    # 1 kg at (0, 0, 0.01), 3 kg at (0.2, 0, 0.02): COM (0.15, 0, 0.0175), 4 kg
    parts = (Part(shape=Box(size=(0.2, 0.02, 0.02)), mass=1.0, pose=pose_from_xyz_rpy([0, 0, 0.01], [0, 0, 0])),
             Part(shape=Box(size=(0.04, 0.08, 0.04)), mass=3.0, pose=pose_from_xyz_rpy([0.2, 0, 0.02], [0, 0, 0])))
    obj = ObjectSpec(name="t", parts=parts, friction=0.6)
    com = true_center_of_mass(obj)
    assert np.allclose(com, [0.15, 0, 0.0175])
    handle = grasp([0.1, 0, 0.015], TOP_DOWN, (0, 1, 0))   # 5 cm from the COM: 4 g 0.05
    head = grasp([0.2, 0, 0.03], TOP_DOWN, (1, 0, 0))      # closing along x: the COM is on its line
    tau = holding_torques(np.stack([handle, head]), com, obj.mass)
    assert tau == pytest.approx([4 * G * 0.05, 0.0], abs=1e-12)
    high = is_high_quality(tau, 1.0)
    assert high.tolist() == [False, True]


def test_torque_depends_on_the_resting_orientation_only():
    poses = np.stack([grasp([0.03, 0, 0.05], TOP_DOWN, (0, 1, 0))])
    com = np.array([0.0, 0.0, 0.05])
    base = holding_torques(poses, com, 1.0)
    for pose in (pose_from_xyz_rpy([0.7, -0.3, 0.72], [0, 0, 1.1]), pose_from_xyz_rpy([0, 0, 0], [0, 0, -2.5])):
        assert holding_torques(poses, com, 1.0, object_pose=pose) == pytest.approx(base)
    # lying on its side (roll 90°), the object-frame y axis is vertical: no torque
    side = pose_from_xyz_rpy([0, 0, 0], [math.pi / 2, 0, 0])
    assert holding_torques(poses, com, 1.0, object_pose=side) == pytest.approx([0.0], abs=1e-12)


def test_quality_threshold_is_inclusive_and_validated():
    assert is_high_quality(np.array([0.05, 0.0500001, 0.0]), 0.05).tolist() == [True, False, True]
    with pytest.raises(InvalidArgumentError, match="max_holding_torque"):
        is_high_quality(np.zeros(2), -1.0)
    with pytest.raises(InvalidArgumentError, match="mass_kg"):
        holding_torques(np.eye(4)[None], np.zeros(3), -1.0)
    with pytest.raises(InvalidArgumentError, match="com_object"):
        holding_torques(np.eye(4)[None], np.zeros(2), 1.0)
    assert holding_torques(np.zeros((0, 4, 4)), np.zeros(3), 1.0).shape == (0,)


def test_rank_puts_high_quality_first_then_torque_then_score():
    com = np.array([0.0, 0.0, 0.05])
    offsets = [0.05, 0.01, 0.01, 0.0, 0.03]
    scores = [0.9, 0.2, 0.8, 0.1, 1.0]
    poses = np.stack([grasp([d, 0, 0.05], TOP_DOWN, (0, 1, 0)) for d in offsets])
    ranked = rank_grasps(Grasps(poses, np.full(5, 0.06), np.array(scores)), com, 1.0, G * 0.02)
    # high quality (d ≤ 2 cm): #3 (τ 0), then #2 and #1 (equal τ, higher score first); then #4, #0
    assert ranked.order.tolist() == [3, 2, 1, 4, 0]
    assert ranked.high_quality.tolist() == [True, True, True, False, False]
    assert ranked.n_high_quality == 3
    assert ranked.torques_nm == pytest.approx([0, G * 0.01, G * 0.01, G * 0.03, G * 0.05])
    assert np.allclose(ranked.grasps.poses[0], poses[3])


def test_flipped_grasps_are_the_same_physical_grasp():
    poses = np.stack([grasp([0.03, 0.01, 0.05], (0, 0.6, -0.8), (1, 0, 0))])
    g = Grasps(poses, np.array([0.05]), np.array([0.5]))
    f = flipped(g)
    assert np.allclose(f.poses[0, :3, 0], poses[0, :3, 0])
    assert np.allclose(f.poses[0, :3, 1], -poses[0, :3, 1])
    assert np.linalg.det(f.poses[0, :3, :3]) == pytest.approx(1.0)
    com = np.array([0.0, 0.02, 0.04])
    assert holding_torques(f.poses, com, 1.0) == pytest.approx(holding_torques(g.poses, com, 1.0))


# ----------------------------------------------------------------------------- predictor


@pytest.fixture(scope="module")
def predicted():
    out = {}
    for name in SAMPLE_SCENES:
        scene = load_sample_scene(name)
        obs = simulate_depth_camera(scene, default_camera_pose(scene.object.start[:3, 3]), np.random.default_rng(2))
        predictor = AntipodalGraspPredictor(settings=AntipodalSettings(friction=scene.object.friction))
        out[name] = (scene, obs, predictor(obs.scene_cloud, obs.object_cloud))
    return out


def _object_mesh(obj: ObjectSpec) -> trimesh.Trimesh:
    return trimesh.util.concatenate([shape_mesh(p.shape, p.pose, "part") for p in obj.parts])


def truly_antipodal(grasps: Grasps, obj: ObjectSpec, depths, max_width: float) -> np.ndarray:
    """Whether, on the true object, some contact line of each grasp (origin + s·x along y,
    s one of the depth offsets) enters and leaves it within the friction cones."""
    mesh = _object_mesh(obj)
    caster = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    cos_cone = math.cos(math.atan(obj.friction))
    good = np.zeros(len(grasps), dtype=bool)
    y = grasps.poses[:, :3, 1]
    for s in depths:
        centre = grasps.poses[:, :3, 3] + s * grasps.poses[:, :3, 0]
        hits = []
        for sign in (1.0, -1.0):
            loc, ray, tri = caster.intersects_location(centre + sign * 0.2 * y, -sign * y, multiple_hits=False)
            p = np.full((len(centre), 3), np.nan)
            n = np.full((len(centre), 3), np.nan)
            p[ray], n[ray] = loc, mesh.face_normals[tri]
            hits.append((p, n))
        (p_pos, n_pos), (p_neg, n_neg) = hits
        width = np.linalg.norm(p_pos - p_neg, axis=1)
        with np.errstate(invalid="ignore"):
            ok = (width <= max_width + 1e-3) & (np.einsum("ij,ij->i", n_pos, y) >= cos_cone)
            ok &= np.einsum("ij,ij->i", n_neg, -y) >= cos_cone
        good |= ok
    return good


def distinct_count(grasps: Grasps, pos_m: float = 0.005, angle_rad: float = math.radians(10)) -> int:
    """Greedy count of grasps at least `pos_m` apart in origin or `angle_rad` in rotation
    (a 180° turn about the approach axis counts as the same grasp)."""
    kept: list[int] = []
    p, r = grasps.poses[:, :3, 3], grasps.poses[:, :3, :3]
    flip = np.diag([1.0, -1.0, -1.0])
    for i in range(len(grasps)):
        if kept:
            k = np.array(kept)
            near = np.linalg.norm(p[k] - p[i], axis=1) < pos_m
            rel = np.einsum("kji,jl->kil", r[k], r[i])
            ang = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
            ang_f = np.arccos(np.clip((np.trace(rel @ flip, axis1=1, axis2=2) - 1) / 2, -1, 1))
            if np.any(near & (np.minimum(ang, ang_f) < angle_rad)):
                continue
        kept.append(i)
    return len(kept)


@pytest.mark.parametrize("name", SAMPLE_SCENES)
def test_dense_truly_antipodal_grasps_in_every_sample_scene(predicted, name):
    scene, _, grasps = predicted[name]
    settings = AntipodalSettings()
    gripper = GripperGeometry()
    assert np.all(grasps.widths <= gripper.max_grasp_width_m) and np.all(grasps.widths > 0)
    assert np.all((grasps.scores >= 0) & (grasps.scores <= 1))
    good = truly_antipodal(grasps, scene.object, settings.depth_offsets_m, gripper.max_grasp_width_m)
    assert good.mean() > 0.98
    assert distinct_count(grasps.take(good)) >= 50


def _coal_geometry(shape):
    if isinstance(shape, Box):
        return coal.Box(*shape.size)
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius, shape.length)
    raise NotImplementedError(type(shape))


def _coal_distance(g1, t1, g2, t2) -> float:
    def tf(t):
        return coal.Transform3s(np.array(t[:3, :3]), np.array(t[:3, 3]))
    return coal.distance(g1, tf(t1), g2, tf(t2), coal.DistanceRequest(), coal.DistanceResult())


@pytest.mark.parametrize("name", SAMPLE_SCENES)
def test_predicted_grasps_clear_the_true_scene(predicted, name):
    """Fingers (open) and palm miss the table and the obstacles, also where the camera
    could not see them, and enter the true object by at most 2 mm (cloud sampling)."""
    scene, _, grasps = predicted[name]
    centres, half = GripperGeometry().boxes()
    env = [(coal.Box(*scene.table.size), scene.table.pose)]
    env += [(_coal_geometry(o.shape), o.pose) for o in scene.obstacles]
    obj = [(_coal_geometry(p.shape), scene.object.start @ p.pose) for p in scene.object.parts]
    world = grasps.in_world(scene.object.start)
    for t in world[:: max(1, len(world) // 150)]:
        for c, h in zip(centres, half, strict=True):
            box_pose = t.copy()
            box_pose[:3, 3] = t[:3, 3] + t[:3, :3] @ c
            box = coal.Box(*(2 * h))
            assert min(_coal_distance(box, box_pose, g, p) for g, p in env) > 0.0
            assert min(_coal_distance(box, box_pose, g, p) for g, p in obj) > -0.002


def test_high_quality_grasps_exist_in_direct_scenes(predicted):
    for name in ("direct-can", "direct-cereal"):
        scene, obs, grasps = predicted[name]
        com = world_to_object(TableCompletionComPredictor()(obs.object_cloud, table_plane_from_spec(scene.table)),
                              scene.object.start)
        ranked = rank_grasps(grasps, com, scene.object.mass, scene.gripper.max_holding_torque)
        assert ranked.n_high_quality >= 10
        assert np.all(np.diff(ranked.torques_nm[: ranked.n_high_quality]) >= 0)
    # the bar at its start: the tall box hides every grasp near the centre
    scene, _, grasps = predicted["rearrange-bar-box"]
    ranked = rank_grasps(grasps, true_center_of_mass(scene.object), scene.object.mass,
                         scene.gripper.max_holding_torque)
    assert ranked.n_high_quality == 0 and len(ranked) >= 50


def test_prediction_is_deterministic(predicted):
    scene, obs, grasps = predicted["direct-cereal"]
    again = AntipodalGraspPredictor(settings=AntipodalSettings(friction=scene.object.friction))(
        obs.scene_cloud, obs.object_cloud)
    assert np.array_equal(again.poses, grasps.poses) and np.array_equal(again.scores, grasps.scores)
    other = AntipodalGraspPredictor(seed=1)(obs.scene_cloud, obs.object_cloud)
    assert not (len(other) == len(grasps) and np.array_equal(other.poses, grasps.poses))


def test_prediction_needs_the_object_pose(predicted):
    _, obs, _ = predicted["direct-can"]
    cloud = PointCloud(obs.object_cloud.points, obs.object_cloud.normals, obs.object_cloud.camera_pose, None)
    with pytest.raises(InvalidArgumentError) as err:
        AntipodalGraspPredictor()(obs.scene_cloud, cloud)
    assert err.value.name == "object_cloud.object_pose"


def test_grasps_follow_the_object_frame(predicted):
    """Grasps are in the object frame: observing the same object elsewhere gives the same grasps."""
    scene, obs, grasps = predicted["direct-can"]
    shift = pose_from_xyz_rpy([0.05, -0.02, 0.0], [0, 0, 0.4])
    moved_pose = shift @ scene.object.start
    # move everything the camera saw rigidly (object, table, obstacles and the camera)
    def move(cloud, object_pose):
        return PointCloud(cloud.points @ shift[:3, :3].T + shift[:3, 3], cloud.normals @ shift[:3, :3].T,
                          shift @ cloud.camera_pose, object_pose)
    again = AntipodalGraspPredictor()(move(obs.scene_cloud, None), move(obs.object_cloud, moved_pose))
    assert len(again) >= 0.9 * len(grasps)
    # same set of closing lines: every new grasp origin is near an old one
    d = np.linalg.norm(again.poses[:, None, :3, 3] - grasps.poses[None, :, :3, 3], axis=2).min(axis=1)
    assert np.median(d) < 0.003


def test_table_plane_estimate(predicted):
    for name in SAMPLE_SCENES:
        scene, obs, _ = predicted[name]
        plane = estimate_table_plane(obs.scene_cloud, obs.object_cloud)
        assert plane.point[2] == pytest.approx(scene.table.top_height, abs=0.001)
        assert np.allclose(plane.normal, [0, 0, 1])


def test_complete_cloud_without_table_completion():
    """With a complete cloud (all faces sampled), pairs come from the cloud itself."""
    mesh = trimesh.creation.box(extents=(0.2, 0.05, 0.08))
    pose = pose_from_xyz_rpy([0.8, 0.0, 0.76], [0, 0, 0.3])
    points, faces = trimesh.sample.sample_surface_even(mesh, 6000, seed=0)
    normals = mesh.face_normals[faces]
    world = points @ pose[:3, :3].T + pose[:3, 3]
    obj_pose = pose.copy()
    obj_pose[2, 3] = 0.72
    cloud = PointCloud(world, normals @ pose[:3, :3].T, None, obj_pose)
    table = np.column_stack([np.random.default_rng(0).uniform(0.4, 1.2, (4000, 2)), np.full(4000, 0.72)])
    scene = PointCloud(np.concatenate([table, world]),
                       np.concatenate([np.tile([0, 0, 1.0], (4000, 1)), normals @ pose[:3, :3].T]))
    predictor = AntipodalGraspPredictor(settings=AntipodalSettings(complete_with_table=False))
    grasps = predictor(scene, cloud)
    assert len(grasps) >= 50
    # every closing axis runs across the 5 cm side (object y), width about 5 cm
    assert np.all(np.abs(grasps.poses[:, 1, 1]) > math.cos(math.atan(0.6)))
    assert np.all(np.abs(grasps.widths - 0.05) < 0.01)


# ----------------------------------------------------------------------------- where the pads press


def _box_surface(size, spacing=0.002) -> np.ndarray:
    """Points on the faces of a box resting on z = 0, centred in x and y."""
    sx, sy, sz = size
    g = lambda lo, hi: np.arange(lo, hi + 1e-9, spacing)  # noqa: E731
    pts = []
    for x in (-sx / 2, sx / 2):
        Y, Z = np.meshgrid(g(-sy / 2, sy / 2), g(0, sz))
        pts.append(np.column_stack([np.full(Y.size, x), Y.ravel(), Z.ravel()]))
    for y in (-sy / 2, sy / 2):
        X, Z = np.meshgrid(g(-sx / 2, sx / 2), g(0, sz))
        pts.append(np.column_stack([X.ravel(), np.full(X.size, y), Z.ravel()]))
    for z in (0.0, sz):
        X, Y = np.meshgrid(g(-sx / 2, sx / 2), g(-sy / 2, sy / 2))
        pts.append(np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)]))
    return np.concatenate(pts)


def test_pads_press_down_the_fingers_on_a_thin_bar():
    """Fingers 45° down, origin above a 2.2 cm bar: the pads press where the bar is, toward the tips."""
    surface = _box_surface((0.20, 0.06, 0.022))
    c = math.sqrt(0.5)
    g = grasp([0.0, 0.0, 0.011 + 0.02 * c], (c, 0, -c), (0, 1, 0))
    p = pad_contact_points(g[None], surface)[0]
    local = np.linalg.inv(g) @ np.append(p, 1.0)
    assert abs(local[1]) < 1e-9 and abs(local[2]) < 0.004
    assert 0.012 < local[0] < 0.031  # down the fingers, within the pads
    assert 0.0 <= p[2] <= 0.022  # on the bar's side face
    com = np.array([0.0, 0.0, 0.011])
    tau_origin = holding_torques(g[None], com, 0.16)[0]
    tau_pads = contact_torques(g[None], p[None], com, 0.16)[0]
    assert tau_origin < 1e-9 < 0.16 * G * 0.008 < tau_pads  # the lever is to the pads, ~1.4 cm away


def test_pads_press_on_the_head_not_the_handle():
    """A wide head next to a thin handle inside one pad: only the head is pressed."""
    head = _box_surface((0.03, 0.09, 0.03)) + [0.015, 0.0, 0.0]
    handle = _box_surface((0.10, 0.02, 0.02)) + [-0.05, 0.0, 0.005]
    g = grasp([0.0, 0.0, 0.03], (1, 0, 0), (0, 1, 0))  # side-on: the pad's 6 cm run along x over head and handle
    p = pad_contact_points(g[None], np.concatenate([head, handle]))[0]
    assert p[0] > 0.0  # on the head's side of the grasp origin (the head spans x in [0, 0.03])


def test_a_grasp_whose_pads_miss_the_object_gets_nan_and_infinite_torque():
    surface = _box_surface((0.05, 0.05, 0.02))
    g = grasp([0.0, 0.0, 0.2], TOP_DOWN, (0, 1, 0))  # 20 cm above
    p = pad_contact_points(g[None], surface)
    assert np.isnan(p).all()
    assert np.isinf(contact_torques(g[None], p, np.zeros(3), 0.1)).all()
    with pytest.raises(InvalidArgumentError, match="contact_points_object"):
        contact_torques(np.stack([g, g]), p, np.zeros(3), 0.1)
