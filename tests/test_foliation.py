"""The foliation model: the plan file's vocabulary, each foliation's constraint and
situation, and sampled intersections that lie on the manifolds they join."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from _intersection_fixtures import SCENE_PARAMS, intersections, perceived
from regrasp.collision import Situation
from regrasp.foliation import ActionKind, ConstraintKind, Foliation, Manifold, ManifoldConstraint
from regrasp.io import plan_to_dict
from regrasp.task import StateKind, build_mdp
from regrasp.trajectory import Plan, PlanStatus, Segment

# FORMATS.md, "Plan": each action's mode and `holding`, written out here as the oracle
FORMATS_ACTIONS = {
    "transit": ("regrasp", False), "approach": ("regrasp", False), "release": ("regrasp", False),
    "slide": ("slide", True), "lift": ("transfer", True), "transfer": ("transfer", True), "place": ("transfer", True),
}


@pytest.fixture(scope="module", params=SCENE_PARAMS)
def built(request):
    return perceived(request.param), intersections(request.param)


def _on(foliation: Foliation, res, g: int) -> ManifoldConstraint:
    """The constraint of M_foliation(g): reference height and up axis of the start placement."""
    rest = np.asarray(res.placements[res.start_placement], dtype=float)
    up = tuple(float(v) for v in rest[:3, :3].T @ np.array([0.0, 0.0, 1.0]))
    return ManifoldConstraint(kind=foliation.constraint_kind, grasp=np.asarray(res.grasps[g], dtype=float),
                              z0=float(rest[2, 3]), up_in_object=up)


def test_the_vocabulary_is_the_plan_files():
    assert [f.value for f in Foliation] == ["regrasp", "slide", "transfer"]
    assert {k.value: (k.mode.value, k.holding) for k in ActionKind} == FORMATS_ACTIONS
    assert [k for k in ActionKind if k.inside] == [ActionKind.TRANSIT, ActionKind.SLIDE, ActionKind.TRANSFER]
    assert [k.value for k in ActionKind if k.off_table] == ["lift", "transfer", "place"]
    assert (Foliation.REGRASP.constraint_kind, Foliation.REGRASP.situation) == (ConstraintKind.NONE, Situation.FREE)
    assert (Foliation.SLIDE.constraint_kind, Foliation.SLIDE.situation) == (ConstraintKind.SLIDE,
                                                                          Situation.HOLDING_ON_TABLE)
    assert (Foliation.TRANSFER.constraint_kind, Foliation.TRANSFER.situation) == (ConstraintKind.UPRIGHT,
                                                                                Situation.HOLDING_LIFTED)


def test_a_segment_keeps_the_members_and_writes_the_strings():
    seg = Segment(mode="slide", action="slide", holding=True, path=np.zeros((2, 8)), grasp=np.eye(4))
    assert seg.mode is Foliation.SLIDE and seg.action is ActionKind.SLIDE
    assert seg == Segment(mode=Foliation.SLIDE, action=ActionKind.SLIDE, holding=True, path=np.zeros((2, 8)),
                          grasp=np.eye(4))
    plan = Plan(scene="s", status=PlanStatus.SOLVED, joint_names=tuple(f"j{i}" for i in range(8)), segments=(seg,),
                stats={}, reason=None)
    doc = json.loads(json.dumps(plan_to_dict(plan)))
    assert (doc["segments"][0]["mode"], doc["segments"][0]["action"]) == ("slide", "slide")


def test_manifolds_are_values():
    a, b = Manifold(Foliation.SLIDE, 3), Manifold(Foliation.SLIDE, 3)
    assert a == b and hash(a) == hash(b) and str(a) == "M_slide(3)"
    assert a != Manifold(Foliation.TRANSFER, 3)
    assert sorted([Manifold(Foliation.TRANSFER, 0), Manifold(Foliation.REGRASP, 2), Manifold(Foliation.REGRASP, 1)]) \
        == [Manifold(Foliation.REGRASP, 1), Manifold(Foliation.REGRASP, 2), Manifold(Foliation.TRANSFER, 0)]


def test_grasp_states_lie_on_a_regrasp_and_a_slide_manifold(built):
    p, res = built
    mdp = build_mdp(res, p.scene.q_init)
    grasps = [s for s in mdp.states if s.kind is StateKind.GRASP]
    assert grasps
    for s in grasps:
        assert Manifold(Foliation.REGRASP, s.placement_id) in s.manifolds
        assert Manifold(Foliation.SLIDE, s.grasp_id) in s.manifolds
        assert (Manifold(Foliation.TRANSFER, s.grasp_id) in s.manifolds) == bool(res.high_quality[s.grasp_id])


def test_intersections_lie_on_the_manifolds_they_join(built):
    p, res = built
    robot, data = p.scene.robot, p.scene.make_data()
    assert res.items
    for item in res.items:
        slide = _on(Foliation.SLIDE, res, item.grasp_id)
        height, tilt = slide.deviation(robot, data, item.q_grasp)
        assert height <= 1e-3 and tilt <= 1e-2  # IK tolerance at the grasp, over the object's size
        if item.liftable:
            transfer = _on(Foliation.TRANSFER, res, item.grasp_id)
            for q in item.lift:
                assert transfer.deviation(robot, data, q)[1] <= math.radians(1.0)
            # the lifted object leaves the slide manifold by the lift height
            assert slide.deviation(robot, data, item.q_lifted)[0] == pytest.approx(0.08, abs=2e-3)


def test_only_high_quality_grasps_are_lifted(built):
    _, res = built
    for item in res.items:
        if item.liftable:
            assert res.high_quality[item.grasp_id]


def test_transfer_manifolds_are_entered_from_the_slide_manifold(built):
    p, res = built
    robot, data = p.scene.robot, p.scene.make_data()
    lifted = [i for i in res.items if i.liftable]
    for item in lifted[:5]:
        transfer = ManifoldConstraint.at(Foliation.TRANSFER.constraint_kind, robot, data, item.lift[0],
                                         res.grasps[item.grasp_id])
        assert transfer.deviation(robot, data, item.q_lifted)[1] <= math.radians(1.0)

