"""The perceived object model: built from a cloud only, it must contain the true object
(a conservative collision model), stay close to it, and give the fingers' opening."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from regrasp.analysis import head_camera_pose
from regrasp.errors import InvalidArgumentError
from regrasp.foliation.constraints import object_width_along
from regrasp.geometry import pose_from_xyz_rpy
from regrasp.perception.object_model import ObjectModelSettings, build_object_model, height_map_mesh
from regrasp.perception import CompletedShape, PointCloud, table_plane_from_spec
from regrasp.scene import Scene
from regrasp.meshes import shape_mesh
from regrasp.perception.camera import simulate_depth_camera
from regrasp.specs import TriangleMesh

from conftest import shared_path

SCENES = ["rearrange-hammer-far", "rearrange-bar-box", "direct-can", "direct-cereal"]


def _model(name: str, seed: int = 0):
    scene = Scene.load(shared_path("scenes", f"{name}.json"))
    obj = scene.object
    camera = head_camera_pose(scene, obj.start[:3, 3])
    view = simulate_depth_camera(scene.spec, camera, np.random.default_rng(seed))
    model = build_object_model(view.object_cloud, table_plane_from_spec(scene.table), obj.start, name=obj.name,
                               mass_kg=obj.mass, friction=obj.friction, goal=obj.goal)
    return scene, model


def _true_mesh(obj) -> trimesh.Trimesh:
    return trimesh.util.concatenate([shape_mesh(p.shape, p.pose, "part") for p in obj.parts])


@pytest.mark.parametrize("name", SCENES)
def test_model_contains_the_true_object_and_stays_close(name):
    scene, model = _model(name)
    true = _true_mesh(scene.object)
    surface = trimesh.sample.sample_surface(true, 4000, seed=1)[0]
    surface = surface[surface[:, 2] > 5e-4]  # the bottom face lies on the table plane itself
    assert model.contains(surface).all()
    # no more than the margin plus one grid cell (and the depth noise) beyond the truth
    slack = ObjectModelSettings().margin_m + 2 * ObjectModelSettings().cell_m
    lo, hi = true.bounds
    v = model.mesh.vertices
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-6)
    assert v[:, 2].max() <= hi[2] + slack
    centred = model.cloud.mean(axis=0)
    assert np.linalg.norm(centred[:2] - 0.5 * (lo[:2] + hi[:2])) < 0.5 * np.linalg.norm(hi[:2] - lo[:2])


def test_model_is_the_only_part_and_keeps_mass_friction_and_poses():
    scene, model = _model("direct-can")
    spec = model.spec
    assert len(spec.parts) == 1 and isinstance(spec.parts[0].shape, TriangleMesh)
    assert spec.mass == pytest.approx(scene.object.mass)
    assert spec.friction == scene.object.friction
    np.testing.assert_allclose(spec.start, scene.object.start)
    np.testing.assert_allclose(spec.goal, scene.object.goal)


def test_finger_opening_follows_the_part_between_the_pads():
    # the hammer held by its handle closes on the handle (2.5 cm), not on the head (9 cm)
    scene, model = _model("rearrange-hammer-far")
    parts = scene.object.parts
    handle = min(parts, key=lambda p: p.shape.size[1] if hasattr(p.shape, "size") else 1.0)
    across_handle = pose_from_xyz_rpy(handle.pose[:3, 3], [0.0, np.pi / 2, 0.0])
    true_width = object_width_along(parts, across_handle)
    width = object_width_along(model.spec.parts, across_handle)
    assert true_width <= width <= true_width + 2 * (ObjectModelSettings().margin_m + ObjectModelSettings().cell_m) + 0.002
    assert width < 0.06


def test_height_map_mesh_is_closed_and_has_the_columns_volume():
    heights = np.zeros((4, 3))
    heights[1:3, :] = 0.02
    heights[0, 1] = 0.01
    shape = CompletedShape(frame=np.eye(4), cell_m=(0.01, 0.01), heights_m=heights)
    mesh = height_map_mesh(shape)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    tm.merge_vertices()
    assert tm.volume == pytest.approx(shape.volume_m3, rel=1e-9)
    # every face points outward: the signed volume is positive and equals the solid's
    assert tm.volume > 0


def test_same_view_gives_the_same_model():
    _, a = _model("rearrange-bar-box", seed=3)
    _, b = _model("rearrange-bar-box", seed=3)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)


@pytest.mark.parametrize("kwargs, field", [({"cell_m": 0.0}, "cell_m"), ({"margin_m": -1e-3}, "margin_m"),
                                           ({"margin_m": float("nan")}, "margin_m"),
                                           ({"min_height_m": float("inf")}, "min_height_m")])
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(InvalidArgumentError, match=field):
        ObjectModelSettings(**kwargs)


def test_too_few_points_is_refused():
    scene = Scene.load(shared_path("scenes", "direct-can.json"))
    cloud = PointCloud(np.array([[0.8, 0.0, scene.table.top_height + 0.05]] * 5))
    with pytest.raises(InvalidArgumentError, match="object_cloud"):
        build_object_model(cloud, table_plane_from_spec(scene.table), scene.object.start, name="x", mass_kg=0.1,
                           friction=0.5)


def test_triangle_mesh_refuses_bad_arrays():
    good_v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    good_f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    TriangleMesh(vertices=good_v, faces=good_f)
    with pytest.raises(ValueError, match="vertices"):
        TriangleMesh(vertices=good_v[:, :2], faces=good_f)
    with pytest.raises(ValueError, match="faces"):
        TriangleMesh(vertices=good_v, faces=good_f + 10)
    with pytest.raises(ValueError, match="vertices"):
        TriangleMesh(vertices=np.where(good_v == 1, np.nan, good_v), faces=good_f)
