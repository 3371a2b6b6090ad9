"""Occlusion by known obstacles: a view an obstacle cut short is recognised, a clear
view is not, and the planner refuses to lift from a partial view."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from regrasp.analysis import observe
from regrasp.io import load_scene
from regrasp.perception.object_model import build_object_model
from regrasp.perception import table_plane_from_spec
from regrasp.planner import RegraspPlanner
from regrasp.planning.loop import PARTIAL_VIEW
from regrasp.scene import Scene
from regrasp.trajectory import PlanStatus
from regrasp.perception.visibility import occlusion

from conftest import shared_path

HIDDEN = shared_path("hidden", "board-mallet.json")


def _occlusion(scene: Scene):
    camera, cloud, _ = observe(scene, np.random.default_rng(0))
    obj = scene.object
    model = build_object_model(cloud, table_plane_from_spec(scene.table), obj.start, name=obj.name,
                               mass_kg=obj.mass, friction=obj.friction)
    return occlusion(scene.spec, model, camera)


def test_a_head_under_a_board_makes_the_view_partial():
    hidden = _occlusion(Scene.load(HIDDEN))
    assert hidden.partial and hidden.occluders == ("board",)
    # pulling toward the robot (-x) brings the head out from under the board
    assert hidden.direction_xy[0] < -0.9


@pytest.mark.parametrize("name", ["direct-can", "direct-cereal", "rearrange-bar-box", "rearrange-hammer-far"])
def test_clear_views_are_whole(name):
    assert not _occlusion(Scene.load(shared_path("scenes", f"{name}.json"))).partial


def test_plan_from_a_partial_view_is_infeasible_and_names_the_occluder():
    plan = RegraspPlanner(load_scene(HIDDEN)).plan(seed=0, time_limit_s=60.0)
    assert plan.status is PlanStatus.INFEASIBLE
    assert plan.reason.startswith(PARTIAL_VIEW) and "board" in plan.reason
    assert not plan.segments
    assert list(plan.stats["occlusion"]["occluders"]) == ["board"]
