"""Scenes given as a camera's cloud (`object.observation`): reading PLY, .npy and inline
clouds, refusing bad ones at their JSON pointer, and one perception path for all scenes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from regrasp.analysis import AnalysisSettings, analyze, observe
from regrasp.perception.clouds import MIN_CLOUD_POINTS, as_cloud, read_cloud, write_ply
from regrasp.errors import InvalidArgumentError, SceneError
from regrasp.io import load_scene, parse_scene
from regrasp.scene import Scene

from conftest import shared_path

OBSERVED = ["rearrange-bar-box", "rearrange-hammer-far", "direct-can", "direct-cereal"]


def _observed_doc(name: str) -> tuple[dict, Path]:
    path = shared_path("scenes", "observed", f"{name}-observed.json")
    return json.loads(path.read_text()), path.parent


@pytest.mark.parametrize("name", OBSERVED)
def test_observed_scenes_load_without_parts(name):
    spec = load_scene(shared_path("scenes", "observed", f"{name}-observed.json"))
    obj = spec.object
    assert obj.parts == () and obj.observation is not None
    assert obj.mass > 0 and len(obj.observation.points) >= MIN_CLOUD_POINTS
    full = load_scene(shared_path("scenes", f"{name}.json"))
    assert obj.mass == pytest.approx(full.object.mass, rel=1e-4)


def test_ply_npy_and_inline_clouds_are_the_same_points(tmp_path):
    doc, base = _observed_doc("direct-can")
    from_ply = parse_scene(doc, base_dir=base).object.observation.points
    np.save(tmp_path / "view.npy", np.asarray(from_ply))
    as_npy = dict(doc, object=dict(doc["object"], observation=dict(doc["object"]["observation"], cloud="view.npy")))
    np.testing.assert_array_equal(parse_scene(as_npy, base_dir=tmp_path).object.observation.points, from_ply)
    inline = dict(doc, object=dict(doc["object"], observation=dict(doc["object"]["observation"],
                                                                    cloud=np.asarray(from_ply).tolist())))
    np.testing.assert_array_equal(parse_scene(inline).object.observation.points, from_ply)
    write_ply(from_ply, tmp_path / "again.ply")
    np.testing.assert_array_equal(read_cloud(tmp_path / "again.ply"), from_ply)


def _with_observation(doc: dict, **changes) -> dict:
    obs = dict(doc["object"]["observation"], **changes)
    return dict(doc, object=dict(doc["object"], observation=obs))


def _points(doc: dict, base: Path) -> list:
    return np.asarray(parse_scene(doc, base_dir=base).object.observation.points).tolist()


@pytest.mark.parametrize("case, pointer, words", [
    ("no_mass", "/object/mass", "missing"),
    ("few_points", "/object/observation/cloud", "points"),
    ("nan_point", "/object/observation/cloud", "finite"),
    ("below_table", "/object/observation/cloud", "below the table"),
    ("bad_suffix", "/object/observation/cloud", "unsupported"),
    ("missing_file", "/object/observation/cloud", "does not exist"),
    ("bad_camera", "/object/observation/camera", ""),
    ("no_camera", "/object/observation/camera", "missing"),
    ("wrong_type", "/object/observation/cloud", "wrong type"),
    ("flat_list", "/object/observation/cloud", ""),
])
def test_bad_observations_name_the_field(case, pointer, words, tmp_path):
    doc, base = _observed_doc("direct-can")
    points = _points(doc, base)
    if case == "no_mass":
        doc = dict(doc, object={k: v for k, v in doc["object"].items() if k != "mass"})
    elif case == "few_points":
        doc = _with_observation(doc, cloud=points[:10])
    elif case == "nan_point":
        doc = _with_observation(doc, cloud=points[:100] + [[0.8, 0.0, float("nan")]])
    elif case == "below_table":
        doc = _with_observation(doc, cloud=points[:100] + [[0.8, 0.0, 0.3]])
    elif case == "bad_suffix":
        (tmp_path / "view.txt").write_text("1 2 3\n")
        doc = _with_observation(doc, cloud=str(tmp_path / "view.txt"))
    elif case == "missing_file":
        doc = _with_observation(doc, cloud="nowhere.ply")
    elif case == "bad_camera":
        doc = _with_observation(doc, camera={"xyz": [0, 0, float("inf")], "rpy": [0, 0, 0]})
    elif case == "no_camera":
        obs = {k: v for k, v in doc["object"]["observation"].items() if k != "camera"}
        doc = dict(doc, object=dict(doc["object"], observation=obs))
    elif case == "wrong_type":
        doc = _with_observation(doc, cloud=3)
    elif case == "flat_list":
        doc = _with_observation(doc, cloud=[0.8, 0.0, 0.8] * 60)
    with pytest.raises(SceneError) as info:
        parse_scene(doc, base_dir=base)
    assert info.value.pointer.startswith(pointer)
    assert words in str(info.value)


def test_corrupt_cloud_files_are_refused(tmp_path):
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 5\nend_header\n1 2\n")
    with pytest.raises(InvalidArgumentError, match="cloud"):
        read_cloud(tmp_path / "bad.ply")
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object))
    with pytest.raises(InvalidArgumentError, match="cloud"):
        read_cloud(tmp_path / "obj.npy")
    with pytest.raises(InvalidArgumentError, match="real numbers"):
        as_cloud(np.ones((100, 3), dtype=complex))


def test_simulated_and_given_views_reach_the_planner_as_points_alone():
    # the same perception path for a scene with parts: render, then keep points only
    full = Scene.load(shared_path("scenes", "direct-can.json"))
    camera, cloud, _ = observe(full, np.random.default_rng(0))
    assert cloud.normals is None and len(cloud) > MIN_CLOUD_POINTS
    observed = Scene.load(shared_path("scenes", "observed", "direct-can-observed.json"))
    camera2, cloud2, _ = observe(observed, np.random.default_rng(0))
    assert cloud2.normals is None
    np.testing.assert_array_equal(cloud2.points, observed.object.observation.points)
    np.testing.assert_array_equal(camera2, observed.object.observation.camera)


def test_analysis_of_an_observed_scene_models_the_object_from_the_cloud():
    observed = Scene.load(shared_path("scenes", "observed", "direct-can-observed.json"))
    full = load_scene(shared_path("scenes", "direct-can.json"))
    analysis = analyze(observed, np.random.default_rng(0))
    model = analysis.object_model
    # the can is 6.6 cm wide and 12.2 cm tall: the model is a little larger, never smaller
    assert 0.122 <= model.extent_m[2] <= 0.13
    assert len(analysis.grasps.poses) > 0
    true_com = np.array([0.0, 0.0, 0.061])
    assert np.linalg.norm(analysis.com_object - true_com) < 0.01
    assert full.object.parts  # the truth exists, but the analysis never read it


def test_oracle_com_needs_the_parts():
    observed = Scene.load(shared_path("scenes", "observed", "direct-can-observed.json"))
    with pytest.raises(InvalidArgumentError, match="oracle"):
        analyze(observed, np.random.default_rng(0), settings=AnalysisSettings(com="oracle"))
