"""The paper's uni-modal baseline (`regrasp.baseline`): the predictor's best-scored reachable grasp."""

from __future__ import annotations

import numpy as np

from regrasp.analysis import observe
from regrasp.baseline import SingleGraspPredictor, _SameCloudsSameGrasps
from regrasp.io import load_scene
from regrasp.scene import Scene

from conftest import shared_path


def test_the_ranks_share_one_prediction_and_each_returns_the_next_reachable_grasp():
    spec = load_scene(shared_path("scenes", "direct-can.json"))
    _, object_cloud, scene_cloud = observe(Scene.from_spec(spec), np.random.default_rng(0))
    base = _SameCloudsSameGrasps(spec, seed=0)
    inner = base.predictor
    calls = []

    class Counting:
        gripper = inner.gripper

        def __call__(self, s, o):
            calls.append(1)
            return inner(s, o)

    base.predictor = Counting()
    first = SingleGraspPredictor(spec, 0, seed=0, base=base)
    a = first(scene_cloud, object_cloud)
    second = SingleGraspPredictor(spec, first.rank + 1, seed=0, base=base)
    b = second(scene_cloud, object_cloud)
    assert len(calls) == 1                       # the second rank reused the first prediction
    assert len(a) == len(b) == 1 and second.rank > first.rank
    everything = inner(scene_cloud, object_cloud)
    order = np.argsort(-everything.scores, kind="stable")
    assert np.allclose(a.poses[0], everything.poses[order[first.rank]])
