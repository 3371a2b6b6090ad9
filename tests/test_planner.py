"""The regrasp planner end to end: plans that the independent checker accepts, the
modes the scene calls for, the baselines, determinism, and quick, honest failures."""

from __future__ import annotations

import copy
import json
from functools import lru_cache
from pathlib import Path

import pytest

from conftest import shared_path
from regrasp.analysis import AnalysisSettings
from regrasp.check import check_plan
from regrasp.cli import main
from regrasp.data import BUILTIN_SCENES
from regrasp.errors import InvalidArgumentError
from regrasp.io import load_scene, parse_scene, plan_to_dict, read_plan
from regrasp.planner import RegraspPlanner, RegraspSettings
from regrasp.trajectory import PlanStatus

SCENES = shared_path("scenes")
ORACLE = RegraspSettings(analysis=AnalysisSettings(com="oracle"))


@lru_cache(maxsize=None)
def _plan(scene: str, planner: str = "regrasp", com: str = "oracle", seed: int = 0):
    spec = load_scene(SCENES / f"{scene}.json") if scene != "demo" else load_scene(BUILTIN_SCENES["demo"])
    settings = RegraspSettings(planner=planner, analysis=AnalysisSettings(com=com))
    return spec, RegraspPlanner(spec, settings=settings).plan(seed=seed, time_limit_s=60.0)


def _actions(plan) -> list[str]:
    return [s.action for s in plan.segments]


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["rearrange-bar-box", "rearrange-hammer-far"])
def test_rearrange_scenes_slide_then_regrasp_and_pass_the_checker(scene: str) -> None:
    spec, plan = _plan(scene)
    assert plan.status is PlanStatus.SOLVED, plan.reason
    actions = _actions(plan)
    assert "slide" in actions
    slide = actions.index("slide")
    assert actions[slide + 1] == "release"  # let go ...
    assert "approach" in actions[slide + 1:] and "lift" in actions[slide + 1:]  # ... and re-grasp before lifting
    report = check_plan(spec, plan)
    assert report.ok, report.format()
    assert plan.stats["motion_queries"] >= 3
    assert len(plan.stats["com_estimate"]) == 3 and plan.stats["mass"] == pytest.approx(spec.object.mass)


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["direct-can", "direct-cereal"])
def test_a_direct_scene_is_planned_without_a_slide(scene: str) -> None:
    spec, plan = _plan(scene)
    assert plan.status is PlanStatus.SOLVED, plan.reason
    assert "slide" not in _actions(plan)
    assert _actions(plan)[-2:] == ["place", "release"]
    assert check_plan(spec, plan).ok


@pytest.mark.slow
def test_the_default_geometric_com_plans_a_uniform_rearrange_scene() -> None:
    spec, plan = _plan("rearrange-bar-box", com="geometric")
    assert plan.status is PlanStatus.SOLVED, plan.reason
    assert "slide" in _actions(plan)
    assert check_plan(spec, plan).ok


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["rearrange-bar-box", "rearrange-hammer-far"])
def test_the_direct_baseline_fails_or_says_its_grasp_is_low_quality(scene: str) -> None:
    _, plan = _plan(scene, planner="direct")
    if plan.status is PlanStatus.SOLVED:
        assert plan.stats["grasp_quality"] == "low"
        assert any("low-quality" in w for w in plan.stats["warnings"])
    else:
        assert plan.status is PlanStatus.INFEASIBLE and plan.reason.startswith("direct:")


@pytest.mark.slow
def test_the_mtg_baseline_plans_over_the_same_foliation() -> None:
    spec, plan = _plan("rearrange-bar-box", planner="mtg")
    assert plan.status is PlanStatus.SOLVED, plan.reason
    assert plan.stats["planner"] == "mtg"
    assert check_plan(spec, plan).ok


def _without_timings(plan) -> dict:
    doc = plan_to_dict(plan)
    stats = dict(doc["stats"])
    for key in ("planning_time_s", "perception_time_s", "stage_time_s"):
        stats.pop(key, None)
    inter = dict(stats.get("intersections", {}))
    inter.pop("time_s", None)
    stats["intersections"] = inter
    doc["stats"] = stats
    return doc


@pytest.mark.slow
def test_the_same_seed_gives_the_same_plan() -> None:
    spec = load_scene(BUILTIN_SCENES["demo"])
    first = RegraspPlanner(spec).plan(seed=3, time_limit_s=120.0)
    second = RegraspPlanner(spec).plan(seed=3, time_limit_s=120.0)
    assert first.status is PlanStatus.SOLVED, first.reason
    assert json.dumps(_without_timings(first), sort_keys=True) == json.dumps(_without_timings(second), sort_keys=True)


def _demo_doc() -> dict:
    return json.loads(BUILTIN_SCENES["demo"].read_text())


@pytest.mark.slow
@pytest.mark.parametrize("case, expect", [
    ("unreachable goal", "no high-quality grasp is reachable"),
    ("goal inside an obstacle", "the goal placement overlaps tea-box"),
    ("object too wide", "nothing fits the gripper"),
])
def test_impossible_problems_are_infeasible_with_a_reason(case: str, expect: str) -> None:
    doc = copy.deepcopy(_demo_doc())
    if case == "unreachable goal":
        doc["object"]["goal"]["xyz"] = [1.22, 0.45, 0.72]  # on the table, beyond the arm
    elif case == "goal inside an obstacle":
        doc["object"]["goal"]["xyz"] = [0.93, 0.30, 0.72]  # where the tea box stands
    else:
        doc["object"]["parts"] = [{"shape": "box", "size": [0.2, 0.2, 0.12], "mass": 0.5,
                                   "pose": {"xyz": [0, 0, 0.06], "rpy": [0, 0, 0]}}]
    plan = RegraspPlanner(parse_scene(doc), settings=ORACLE).plan(seed=0, time_limit_s=60.0)
    assert plan.status is PlanStatus.INFEASIBLE
    assert expect in plan.reason
    assert plan.segments == ()


def test_bad_arguments_are_refused() -> None:
    spec = load_scene(BUILTIN_SCENES["demo"])
    planner = RegraspPlanner(spec)
    with pytest.raises(InvalidArgumentError, match="seed"):
        planner.plan(seed=-1)
    with pytest.raises(InvalidArgumentError, match="time_limit_s"):
        planner.plan(time_limit_s=0.0)
    with pytest.raises(InvalidArgumentError, match="planner"):
        RegraspSettings(planner="astar")


@pytest.mark.slow
def test_cli_plan_and_check_round_trip(tmp_path: Path) -> None:
    out = tmp_path / "demo.plan.json"
    assert main(["-q", "plan", "demo", "-o", str(out), "--seed", "1"]) == 0
    plan = read_plan(out)
    assert plan.status is PlanStatus.SOLVED
    assert main(["-q", "check", "demo", str(out)]) == 0
    # a tampered plan is caught by the checker
    doc = json.loads(out.read_text())
    doc["segments"][0]["path"][3][1] += 0.3
    bad = tmp_path / "bad.plan.json"
    bad.write_text(json.dumps(doc))
    assert main(["-q", "check", "demo", str(bad)]) == 1
