"""What a point cloud cannot tell: two objects with the same outer shape and different
hidden mass layouts give the same cloud, so every COM predictor gives them the same
answer, and its worse error of the two is at least half the distance between their true
centres of mass.

This pins the bound docs/plugins.md states against issue #16's 2 cm worst-error target:
the benchmark tissue box (tissues packed in one half) and its mirror twin are 6.9 cm apart.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from regrasp.analysis import observe
from regrasp.io import parse_scene
from regrasp.learning import LearnedComPredictor
from regrasp.perception import TableCompletionComPredictor, table_plane_from_spec, true_center_of_mass
from regrasp.scene import Scene

SCENE = Path(__file__).resolve().parents[1] / "benchmarks" / "scenes" / "random-tissue-box.json"


def _mirror_twin(doc: dict) -> dict:
    """The same box with its hidden contents moved to the other end (x -> -x inside it)."""
    twin = copy.deepcopy(doc)
    outer, *inner = twin["object"]["parts"]
    assert inner, "the tissue box hides a part inside its outer box"
    for part in inner:
        part["pose"]["xyz"][0] = -part["pose"]["xyz"][0]
    return twin


def _world_com(scene: Scene) -> np.ndarray:
    start = scene.object.start
    return start[:3, :3] @ true_center_of_mass(scene.object) + start[:3, 3]


@pytest.fixture(scope="module")
def twins():
    doc = json.loads(SCENE.read_text())
    scenes = [Scene.from_spec(parse_scene(d, base_dir=SCENE.parent)) for d in (doc, _mirror_twin(doc))]
    clouds = [observe(s, np.random.default_rng(7))[1] for s in scenes]
    return scenes, clouds


def test_mirror_twins_have_centres_of_mass_far_apart(twins):
    scenes, _ = twins
    gap = np.linalg.norm(_world_com(scenes[0]) - _world_com(scenes[1]))
    assert gap == pytest.approx(0.06875, abs=1e-4)  # 11 cm between the 0.5 kg halves, over 0.8 kg


def test_mirror_twins_give_the_same_cloud(twins):
    _, (a, b) = twins
    assert a.points.shape == b.points.shape and len(a.points) > 100
    # The same surface, ray-cast twice: equal to the ray caster's rounding (~1e-7 m).
    np.testing.assert_allclose(a.points, b.points, rtol=0, atol=1e-6)


@pytest.mark.parametrize("predictor", [TableCompletionComPredictor(), LearnedComPredictor()],
                         ids=["geometric", "learned"])
def test_every_predictor_misses_one_twin_by_half_the_gap(twins, predictor):
    scenes, clouds = twins
    plane = table_plane_from_spec(scenes[0].spec.table)
    answers = [predictor(cloud, plane) for cloud in clouds]
    np.testing.assert_allclose(answers[0], answers[1], rtol=0, atol=1e-4)
    errors = [np.linalg.norm(ans - _world_com(s)) for ans, s in zip(answers, scenes, strict=True)]
    half_gap = np.linalg.norm(_world_com(scenes[0]) - _world_com(scenes[1])) / 2
    assert max(errors) >= half_gap - 1e-4
    assert max(errors) > 0.02  # issue #16's worst-error target, out of reach on this pair
