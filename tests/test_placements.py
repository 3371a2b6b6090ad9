"""Placements on the table top: footprints, the separating-axis test, seeded sampling."""

from __future__ import annotations

import math

import coal
import numpy as np
import pytest
import trimesh

from _perception_fixtures import SAMPLE_SCENES, load_sample_scene
from regrasp.errors import InvalidArgumentError
from regrasp.geometry import pose_from_xyz_rpy
from regrasp.perception import table_plane_from_spec
from regrasp.placements import (Footprint, PlacementSettings, footprint_from_cloud, footprint_from_object,
                                obstacle_footprints, placement_pose, placements_clear, sample_placements,
                                SUPPORT_MARGIN_M)
from regrasp.perception.camera import default_camera_pose, simulate_depth_camera
from regrasp.specs import (Box, Cylinder, GripperSpec, Mesh, ObjectSpec, Obstacle, Part, RobotSpec, SceneSpec,
                           Sphere, TableSpec)

TABLE = TableSpec(size=(0.8, 1.4, 0.72), pose=pose_from_xyz_rpy([0.95, 0, 0.36], [0, 0, 0]))
TOP = 0.72


def _scene(obstacles, footprint_size=(0.1, 0.06, 0.1), table=TABLE) -> SceneSpec:
    part = Part(shape=Box(size=footprint_size), mass=0.3,
                pose=pose_from_xyz_rpy([0, 0, footprint_size[2] / 2], [0, 0, 0]))
    top = table.top_height
    return SceneSpec(name="t", robot=RobotSpec(name="fetch"), table=table, obstacles=tuple(obstacles),
                     object=ObjectSpec(name="o", parts=(part,), friction=0.6,
                                       start=pose_from_xyz_rpy([0.7, 0.0, top], [0, 0, 0.3]),
                                       goal=pose_from_xyz_rpy([0.7, 0.3, top], [0, 0, 0])),
                     gripper=GripperSpec(max_holding_torque=0.05))


def test_footprint_validates_and_has_ccw_corners():
    fp = Footprint(min_xy=(-0.1, -0.03), max_xy=(0.12, 0.03), height_m=0.05)
    assert np.allclose(fp.centre_xy, [0.01, 0.0])
    c = fp.corners_xy()
    area = 0.5 * np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    assert area == pytest.approx(0.22 * 0.06)
    with pytest.raises(InvalidArgumentError, match="max_xy"):
        Footprint(min_xy=(0.1, 0), max_xy=(0.0, 0.1), height_m=0.1)
    with pytest.raises(InvalidArgumentError, match="height_m"):
        Footprint(min_xy=(0, 0), max_xy=(0.1, 0.1), height_m=0.0)


def test_footprint_of_the_true_hammer():
    fp = footprint_from_object(load_sample_scene("rearrange-hammer-far").object)
    assert fp.min_xy == pytest.approx((-0.14, -0.055))
    assert fp.max_xy == pytest.approx((0.172, 0.055))
    assert fp.height_m == pytest.approx(0.036)


@pytest.mark.parametrize("name", SAMPLE_SCENES)
def test_footprint_from_a_partial_cloud_bounds_the_object(name):
    scene = load_sample_scene(name)
    obs = simulate_depth_camera(scene, default_camera_pose(scene.object.start[:3, 3]), np.random.default_rng(4))
    seen = footprint_from_cloud(obs.object_cloud, table_plane_from_spec(scene.table))
    true = footprint_from_object(scene.object)
    # contains the true footprint (1 mm for noise) and is at most 1 cm larger on each side
    assert np.all(np.asarray(seen.min_xy) <= np.asarray(true.min_xy) + 0.001)
    assert np.all(np.asarray(seen.max_xy) >= np.asarray(true.max_xy) - 0.001)
    assert np.all(np.asarray(true.min_xy) - np.asarray(seen.min_xy) < 0.01)
    assert np.all(np.asarray(seen.max_xy) - np.asarray(true.max_xy) < 0.01)
    assert abs(seen.height_m - true.height_m) < 0.005


def test_obstacle_footprints_contain_the_shapes(tmp_path):
    mesh = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    mesh.apply_translation([0, 0, 0.05])
    mesh.export(tmp_path / "m.stl")
    obstacles = [
        Obstacle(name="box", shape=Box(size=(0.2, 0.1, 0.3)),
                 pose=pose_from_xyz_rpy([1, 0, 0.87], [0, 0, math.pi / 2])),
        Obstacle(name="cyl", shape=Cylinder(radius=0.04, length=0.1),
                 pose=pose_from_xyz_rpy([0.8, 0.3, 0.77], [0, 0, 0])),
        Obstacle(name="ball", shape=Sphere(radius=0.05), pose=pose_from_xyz_rpy([0.8, -0.3, 0.77], [0, 0, 0])),
        Obstacle(name="mesh", shape=Mesh(file=tmp_path / "m.stl", scale=(2.0, 1.0, 1.0)),
                 pose=pose_from_xyz_rpy([1.1, 0.4, TOP], [0, 0, 0])),
    ]
    box, cyl, ball, mesh_fp = obstacle_footprints(obstacles)
    assert np.allclose(np.sort(np.ptp(box.polygon, axis=0)), [0.1, 0.2])  # turned 90°
    assert (box.z_min, box.z_max) == pytest.approx((0.72, 1.02))
    r = np.linalg.norm(cyl.polygon - [0.8, 0.3], axis=1)
    assert r.min() >= 0.04 - 1e-12 and r.max() < 0.0405 * 1.01
    assert (ball.z_min, ball.z_max) == pytest.approx((0.72, 0.82))
    assert np.allclose(np.ptp(mesh_fp.polygon, axis=0), [0.2, 0.1])
    assert (mesh_fp.z_min, mesh_fp.z_max) == pytest.approx((0.72, 0.82))


def test_placements_clear_by_hand():
    """A 0.1 x 0.06 footprint next to a 0.1 x 0.1 box obstacle centred at (1, 0)."""
    fp = Footprint(min_xy=(-0.05, -0.03), max_xy=(0.05, 0.03), height_m=0.1)
    obstacle = obstacle_footprints([Obstacle(name="b", shape=Box(size=(0.1, 0.1, 0.1)),
                                             pose=pose_from_xyz_rpy([1.0, 0.0, 0.77], [0, 0, 0]))])
    gap = 0.01
    # the object's +x face at x = 0.95 - gap - eps / + eps
    poses = np.stack([placement_pose(0.9 - gap - 1e-4, 0.0, 0.0, TABLE),  # just clear
                      placement_pose(0.9 - gap + 1e-4, 0.0, 0.0, TABLE),  # just too close
                      placement_pose(1.0, 0.0, 0.0, TABLE),               # on top of it
                      placement_pose(1.0, 0.0, 0.0, TABLE)])
    poses[3, 2, 3] = 0.9  # the same, lifted above the obstacle: heights do not meet
    ok = placements_clear(poses, fp, TABLE, obstacle, clearance_m=gap, edge_margin_m=0.02)
    assert ok.tolist() == [True, False, False, True]
    # turned 90° about z the object is 3 cm (not 5) in x: it now clears at x = 0.92 - gap
    turned = placement_pose(0.92 - gap - 1e-4, 0.0, math.pi / 2, TABLE)
    assert placements_clear(turned[None], fp, TABLE, obstacle, clearance_m=gap)[0]
    # near a table edge (x = 1.35): the footprint must stay 2 cm inside it
    edge = np.stack([placement_pose(1.35 - 0.05 - 0.02 - 1e-4, 0.5, 0.0, TABLE),
                     placement_pose(1.35 - 0.05 - 0.02 + 1e-4, 0.5, 0.0, TABLE)])
    assert placements_clear(edge, fp, TABLE, (), edge_margin_m=0.02, com_margin_m=0.0).tolist() == [True, False]
    # the COM must be over the table even when overhangs are allowed (negative margin)
    overhang = placement_pose(1.34, 0.5, 0.0, TABLE)[None]
    assert placements_clear(overhang, fp, TABLE, (), edge_margin_m=-0.1, com_margin_m=0.0)[0]
    assert not placements_clear(overhang, fp, TABLE, (), edge_margin_m=-0.1, com_margin_m=0.0,
                                com_object=np.array([0.02, 0, 0.05]))[0]
    # by default the COM keeps a slide's support margin from the edges
    assert not placements_clear(overhang, fp, TABLE, (), edge_margin_m=-0.1)[0]
    inside = placement_pose(1.35 - SUPPORT_MARGIN_M - 1e-4, 0.5, 0.0, TABLE)[None]
    assert placements_clear(inside, fp, TABLE, (), edge_margin_m=-0.1)[0]
    outside = placement_pose(1.35 - SUPPORT_MARGIN_M + 1e-4, 0.5, 0.0, TABLE)[None]
    assert not placements_clear(outside, fp, TABLE, (), edge_margin_m=-0.1)[0]


def _random_scene(rng: np.random.Generator) -> SceneSpec:
    obstacles = []
    for i in range(int(rng.integers(3, 8))):
        x, y = rng.uniform([0.6, -0.6], [1.3, 0.6])
        yaw = rng.uniform(-math.pi, math.pi)
        if rng.random() < 0.6:
            size = tuple(rng.uniform([0.03, 0.03, 0.03], [0.25, 0.25, 0.3]))
            obstacles.append(Obstacle(name=f"b{i}", shape=Box(size=size),
                                      pose=pose_from_xyz_rpy([x, y, TOP + size[2] / 2], [0, 0, yaw])))
        else:
            r, h = rng.uniform(0.02, 0.08), rng.uniform(0.05, 0.25)
            obstacles.append(Obstacle(name=f"c{i}", shape=Cylinder(radius=r, length=h),
                                      pose=pose_from_xyz_rpy([x, y, TOP + h / 2], [0, 0, 0])))
    size = tuple(rng.uniform([0.04, 0.03, 0.03], [0.3, 0.09, 0.25]))
    return _scene(obstacles, size)


def _coal(shape):
    return coal.Box(*shape.size) if isinstance(shape, Box) else coal.Cylinder(shape.radius, shape.length)


def _distance(g1, t1, g2, t2) -> float:
    def tf(t):
        return coal.Transform3s(np.array(t[:3, :3]), np.array(t[:3, 3]))
    return coal.distance(g1, tf(t1), g2, tf(t2), coal.DistanceRequest(), coal.DistanceResult())


@pytest.mark.parametrize("seed", range(8))
def test_sampled_placements_never_touch_obstacles(seed):
    rng = np.random.default_rng(100 + seed)
    scene = _random_scene(rng)
    fp = footprint_from_object(scene.object)
    settings = PlacementSettings(n_placements=40, clearance_m=0.01, edge_margin_m=0.02)
    poses = sample_placements(scene, fp, np.random.default_rng(seed), settings=settings)
    assert np.allclose(poses[0], scene.object.start) and np.allclose(poses[1], scene.object.goal)
    sampled = poses[2:]
    assert len(sampled) > 0
    (x0, y0), (x1, y1) = fp.min_xy, fp.max_xy
    prism = coal.Box(x1 - x0, y1 - y0, fp.height_m)
    offset = pose_from_xyz_rpy([(x0 + x1) / 2, (y0 + y1) / 2, fp.height_m / 2], [0, 0, 0])
    half_table = np.array(TABLE.size[:2]) / 2
    for pose in sampled:
        assert pose[2, 3] == pytest.approx(TOP)
        assert np.allclose(pose[:3, 2], [0, 0, 1])                 # rpy = [0, 0, yaw]
        corners = np.column_stack([fp.corners_xy(), np.zeros(4), np.ones(4)]) @ pose.T
        assert np.all(np.abs(corners[:, :2] - TABLE.pose[:2, 3]) <= half_table - 0.02 + 1e-9)
        for ob in scene.obstacles:
            assert _distance(prism, pose @ offset, _coal(ob.shape), ob.pose) >= 0.01 - 1e-6


def test_sampling_is_seeded():
    scene = _random_scene(np.random.default_rng(3))
    fp = footprint_from_object(scene.object)
    a = sample_placements(scene, fp, np.random.default_rng(11))
    b = sample_placements(scene, fp, np.random.default_rng(11))
    c = sample_placements(scene, fp, np.random.default_rng(12))
    assert len(a) == len(b) and all(np.array_equal(p, q) for p, q in zip(a, b, strict=True))
    assert not all(np.array_equal(p, q) for p, q in zip(a[2:], c[2:], strict=False))
    with pytest.raises(InvalidArgumentError, match="rng"):
        sample_placements(scene, fp, 11)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="n_yaws"):
        PlacementSettings(n_yaws=0)


def test_yaws_are_evenly_spaced_from_the_start_heading():
    scene = _scene([])
    fp = footprint_from_object(scene.object)
    poses = sample_placements(scene, fp, np.random.default_rng(0), settings=PlacementSettings(n_yaws=4))
    yaws = np.array([math.atan2(p[1, 0], p[0, 0]) for p in poses[2:]])
    steps = (yaws - 0.3) / (math.pi / 2)
    assert np.allclose(steps, np.round(steps), atol=1e-9)
    assert len(poses) == 2 + 64


@pytest.mark.parametrize("name", SAMPLE_SCENES)
def test_sample_scenes_have_placements(name):
    scene = load_sample_scene(name)
    obs = simulate_depth_camera(scene, default_camera_pose(scene.object.start[:3, 3]), np.random.default_rng(4))
    fp = footprint_from_cloud(obs.object_cloud, table_plane_from_spec(scene.table))
    poses = sample_placements(scene, fp, np.random.default_rng(0))
    assert len(poses) == 2 + PlacementSettings().n_placements
    assert placements_clear(np.stack(poses[2:]), fp, scene.table, obstacle_footprints(scene.obstacles)).all()
