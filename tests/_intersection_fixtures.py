"""The expensive set-up of the foliation and intersection tests, computed once per session.

For each sample scene: the real perception (a simulated head-camera image, antipodal
grasps, the oracle COM) and the placements, then `sample_intersections` with small
budgets. Grasps are predicted on the object's own cloud (the table plane still comes
from the scene cloud): they are object-frame grasps meant for every placement, and a
grasp blocked by clutter at the start may be the one that works after a slide; the
intersection sampling checks the real scene. (Predicted against the scene cloud, the
bar-box scene has no high-quality grasp at all: the tall box hides them at the start.)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from conftest import shared_path
from regrasp.foliation.intersections import IntersectionSettings, sample_intersections
from regrasp.foliation.records import IntersectionSet
from regrasp.grasps import holding_torques, is_high_quality
from regrasp.io import load_scene
from regrasp.perception import (AntipodalGraspPredictor, AntipodalSettings, Grasps, OracleComPredictor,
                                default_camera_pose, estimate_table_plane, simulate_depth_camera, true_center_of_mass,
                                world_to_object)
from regrasp.placements import PlacementSettings, footprint_from_cloud, sample_placements
from regrasp.scene import Scene
from regrasp.specs import SceneSpec

SCENES = ("direct-can", "direct-cereal", "rearrange-bar-box", "rearrange-hammer-far")
QUICK_SCENE = "direct-can"
"""The one scene the quick loop (`pytest -m "not slow"`) runs the per-scene tests on; the
others are marked slow: each costs a perception and an intersection sampling."""
SCENE_PARAMS = [pytest.param(name, marks=() if name == QUICK_SCENE else pytest.mark.slow) for name in SCENES]
"""`SCENES` as pytest params, every scene but `QUICK_SCENE` marked slow."""

SETTINGS = IntersectionSettings(max_grasps=16, time_limit_s=600.0)
"""Small enough for a quick test; the time limit is never what cuts the work."""

START_SETTINGS = IntersectionSettings(max_grasps=24, time_limit_s=600.0)
"""For the start facts: more grasps, at the start placement only."""


@dataclass(frozen=True, eq=False)
class Perceived:
    spec: SceneSpec
    scene: Scene
    grasps: Grasps
    torques: np.ndarray
    high_quality: np.ndarray
    placements: list[np.ndarray]


def scene_path(name: str) -> Path:
    return shared_path("scenes", f"{name}.json")


@lru_cache(maxsize=None)
def perceived(name: str) -> Perceived:
    """Perception of a sample scene as a planner sees it (oracle COM without noise)."""
    spec = load_scene(scene_path(name))
    scene = Scene.from_spec(spec)
    start = spec.object.start
    obs = simulate_depth_camera(spec, default_camera_pose(start[:3, 3]), np.random.default_rng(0))
    plane = estimate_table_plane(obs.scene_cloud, obs.object_cloud)
    predictor = AntipodalGraspPredictor(settings=AntipodalSettings(friction=spec.object.friction), table_plane=plane)
    grasps = predictor(obs.object_cloud, obs.object_cloud)
    com_world = start[:3, :3] @ true_center_of_mass(spec.object) + start[:3, 3]
    oracle = OracleComPredictor(com_world, 0.0, rng=np.random.default_rng(0))
    com = world_to_object(oracle(obs.object_cloud, plane), start)
    torques = holding_torques(grasps.poses, com, spec.object.mass)
    high = is_high_quality(torques, spec.gripper.max_holding_torque)
    placements = sample_placements(spec, footprint_from_cloud(obs.object_cloud, plane), np.random.default_rng(0),
                                   settings=PlacementSettings(n_placements=3), com_object=com)
    return Perceived(spec, scene, grasps, torques, high, placements)


@lru_cache(maxsize=None)
def intersections(name: str) -> IntersectionSet:
    """Intersections over the start, the goal and three sampled placements."""
    p = perceived(name)
    return sample_intersections(p.scene, p.grasps.poses, p.high_quality, p.torques, p.placements,
                                rng=np.random.default_rng(1), settings=SETTINGS)


@lru_cache(maxsize=None)
def start_intersections(name: str) -> IntersectionSet:
    """Intersections at the start placement alone, over more grasps."""
    p = perceived(name)
    return sample_intersections(p.scene, p.grasps.poses, p.high_quality, p.torques, p.placements[:1],
                                rng=np.random.default_rng(2), settings=START_SETTINGS)
