"""regrasp.trajectory: result types validate on construction, are immutable, compare by content."""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest

from io_samples import FETCH_JOINTS, TUCK, sample_path, sample_plan
from regrasp.errors import InvalidArgumentError
from regrasp.geometry import pose_from_xyz_rpy
from regrasp.trajectory import ACTIONS, MODES, POSE_ATOL, PathResult, PathStatus, Plan, PlanStatus, Segment

POSE = pose_from_xyz_rpy([0.86, 0.05, 0.72], [0, 0, 2.9])


def _segment(**kw: Any) -> Segment:
    fields: dict[str, Any] = dict(mode="regrasp", action="transit", holding=False, path=[TUCK, TUCK],
                                  object_pose=POSE)
    fields.update(kw)
    return Segment(**fields)


def test_statuses_are_strings() -> None:
    assert PlanStatus("solved") is PlanStatus.SOLVED and PlanStatus.TIMEOUT == "timeout"
    assert str(PathStatus.INVALID_GOAL) == "invalid_goal"
    assert [s.value for s in PathStatus] == ["solved", "timeout", "invalid_start", "invalid_goal"]
    assert MODES == ("regrasp", "slide", "transfer")
    assert ACTIONS == ("transit", "approach", "release", "slide", "lift", "transfer", "place")


@pytest.mark.parametrize(("fields", "name"), [
    ({"mode": "fly"}, "mode"),
    ({"action": "grasp"}, "action"),
    ({"holding": 1}, "holding"),
    ({"path": TUCK}, "path"),                        # 1-D
    ({"path": np.empty((0, 8))}, "path"),            # no waypoint
    ({"path": [[0.0, np.nan]]}, "path"),
    ({"path": [["0.1", "0.2"]]}, "path"),            # strings are not numbers
    ({"path": [[True, False]]}, "path"),
    ({"object_pose": None}, "object_pose"),          # required while not holding
    ({"holding": True, "grasp": None}, "grasp"),     # required while holding
    ({"object_pose": np.eye(3)}, "object_pose"),
    ({"extra": {"path": []}}, "extra"),              # would shadow a field
    ({"extra": {"x": float("inf")}}, "extra.x"),
])
def test_segment_rejects(fields: dict[str, Any], name: str) -> None:
    with pytest.raises(InvalidArgumentError) as info:
        _segment(**fields)
    assert info.value.name == name


def test_segment_is_frozen_and_read_only() -> None:
    seg = _segment(extra={"tags": [1, 2], "meta": {"b": 1, "a": [0.5]}})
    assert seg.path.dtype == np.float64 and seg.path.shape == (2, 8)
    with pytest.raises(ValueError):
        seg.path[0, 0] = 1.0
    with pytest.raises(ValueError):
        seg.object_pose[0, 3] = 1.0
    with pytest.raises(AttributeError):
        seg.mode = "slide"  # type: ignore[misc]
    assert seg.extra["tags"] == (1, 2) and list(seg.extra["meta"]) == ["a", "b"]
    with pytest.raises(TypeError):
        seg.extra["tags"] = ()  # type: ignore[index]


def test_segment_copies_its_inputs() -> None:
    path = np.array([TUCK, TUCK])
    seg = _segment(path=path)
    path[0, 0] = 99.0
    assert seg.path[0, 0] == TUCK[0]


def test_poses_compare_to_tolerance_paths_exactly() -> None:
    nudged = POSE.copy()
    nudged[0, 3] += POSE_ATOL / 2
    assert _segment(object_pose=nudged) == _segment()
    nudged[0, 3] += 10 * POSE_ATOL
    assert _segment(object_pose=nudged) != _segment()
    path = np.array([TUCK, TUCK])
    path[1, 2] = np.nextafter(path[1, 2], 10.0)
    assert _segment(path=path) != _segment()


@pytest.mark.parametrize(("fields", "name"), [
    ({"status": "done"}, "status"),
    ({"joint_names": ()}, "joint_names"),
    ({"joint_names": ("a", "a")}, "joint_names"),
    ({"joint_names": "abc"}, "joint_names"),
    ({"scene": ""}, "scene"),
    ({"segments": ()}, "segments"),                   # solved needs a segment
    ({"segments": ("transit",)}, "segments[0]"),
    ({"joint_names": ("a", "b")}, "segments[0].path"),  # 8 columns, 2 names
    ({"status": "infeasible", "segments": ()}, "reason"),
    ({"stats": {"t": np.nan}}, "stats.t"),
    ({"stats": {1: 2}}, "stats"),
    ({"stats": {"f": object()}}, "stats.f"),
    ({"reason": 3}, "reason"),
])
def test_plan_rejects(fields: dict[str, Any], name: str) -> None:
    base: dict[str, Any] = dict(scene="s", status="solved", joint_names=tuple(FETCH_JOINTS), segments=(_segment(),))
    base.update(fields)
    with pytest.raises(InvalidArgumentError) as info:
        Plan(**base)
    assert info.value.name == name


def test_plan_normalises_its_fields() -> None:
    plan = Plan(scene="s", status="timeout", joint_names=list(FETCH_JOINTS), segments=[_segment()],
                stats={"com_estimate": np.array([0.1, 0.0, 0.02]), "n": np.int64(3), "ok": np.bool_(True)})
    assert plan.status is PlanStatus.TIMEOUT and plan.joint_names == tuple(FETCH_JOINTS)
    assert isinstance(plan.segments, tuple)
    assert plan.stats == {"com_estimate": (0.1, 0.0, 0.02), "n": 3, "ok": True}
    assert type(plan.stats["n"]) is int and type(plan.stats["ok"]) is bool


def test_results_pickle() -> None:
    for value in (sample_plan(), sample_path()):
        assert pickle.loads(pickle.dumps(value)) == value


@pytest.mark.parametrize(("fields", "name"), [
    ({"status": "solved", "path": []}, "path"),
    ({"path": [[0.0, 1.0, 2.0]]}, "path"),
    ({"status": "invalid_start"}, "reason"),
    ({"status": "invalid_goal", "reason": ""}, "reason"),
    ({"name": 5}, "name"),
])
def test_path_result_rejects(fields: dict[str, Any], name: str) -> None:
    base: dict[str, Any] = dict(name="q", status="timeout", joint_names=("a", "b"), path=[[0.0, 1.0]])
    base.update(fields)
    with pytest.raises(InvalidArgumentError) as info:
        PathResult(**base)
    assert info.value.name == name


def test_unsolved_path_may_be_empty() -> None:
    result = PathResult(name="q", status=PathStatus.TIMEOUT, joint_names=("a", "b"), path=np.empty((0, 5)))
    assert result.path.shape == (0, 2) and result.reason is None and result.stats == {}
