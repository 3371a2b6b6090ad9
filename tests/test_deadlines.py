"""Issue 17: `infeasible` is a proof that does not depend on the clock, a time limit is
spent in full before giving up, and every stage returns by its deadline.

The three failures the issue measured (`regrasp plan SCENE --com oracle --seed 0`):
a feasible scene declared infeasible under a short limit (rearrange-hammer-far), a
timeout after less than half of the budget, and a 35 % overrun at 1 s. The checks
below are the deadline contract itself (`planning_time_s` within T + 10 %, or T + 0.3 s
for small T), never a claim about the machine's speed.
"""

from __future__ import annotations

import copy
import json
import time

import numpy as np
import pytest

from conftest import shared_path

from regrasp.analysis import AnalysisSettings
from regrasp.data import BUILTIN_SCENES
from regrasp.deadline import Deadline, DeadlineExceeded, allowed_overrun_s
from regrasp.foliation.intersections import IntersectionSampler, IntersectionSettings, sample_intersections
from regrasp.perception import AntipodalGraspPredictor
from regrasp.io import load_scene, parse_scene
from regrasp.planner import RegraspPlanner, RegraspSettings
from regrasp.task import MdpSettings
from regrasp.trajectory import PlanStatus

ORACLE = RegraspSettings(analysis=AnalysisSettings(com="oracle"))


def _within_deadline(plan, limit: float, wall: float) -> None:
    bound = limit + allowed_overrun_s(limit)
    assert plan.stats["planning_time_s"] <= bound, (plan.stats["planning_time_s"], limit, plan.reason)
    assert wall <= bound + 0.05, (wall, limit)  # the call itself returns in time, not only its clock


def _plan(scene, limit: float, *, seed: int = 0, settings: RegraspSettings = ORACLE, **kw):
    planner = RegraspPlanner(scene, settings=settings, **kw)  # builds the robot model: not part of planning
    t = time.perf_counter()
    plan = planner.plan(seed=seed, time_limit_s=limit)
    return plan, time.perf_counter() - t


# ------------------------------------------------------------------ the deadline object

def test_a_deadline_counts_down_and_can_be_cancelled() -> None:
    d = Deadline.after(30.0)
    assert not d.expired() and 29.0 < d.remaining() <= 30.0
    d.check("anything")
    d.cancel()
    assert d.expired() and d.remaining() <= 0.0
    with pytest.raises(DeadlineExceeded, match="time ran out during sensing"):
        d.check("sensing")
    assert allowed_overrun_s(1.0) == pytest.approx(0.3) and allowed_overrun_s(60.0) == pytest.approx(6.0)


# ------------------------------------------------------------------ failure 1: a clock-dependent "infeasible"

def _perceived(name: str):
    from regrasp.analysis import analyze  # noqa: PLC0415
    from regrasp.scene import Scene  # noqa: PLC0415

    scene = Scene.from_spec(load_scene(shared_path("scenes", f"{name}.json")))
    a = analyze(scene, np.random.default_rng(0), settings=AnalysisSettings(com="oracle"))
    spec = scene.spec.object
    return scene, a, [spec.start, spec.goal] + list(a.placements[2:4])


def test_intersections_cut_by_the_deadline_say_so_and_a_complete_set_does_not_depend_on_it() -> None:
    scene, a, placements = _perceived("direct-can")
    settings = IntersectionSettings(max_grasps=6, ik_solutions_per_pair=1, time_limit_s=float("inf"))
    gone = Deadline.after(0.0)
    cut = sample_intersections(scene, a.grasps.poses, a.high_quality, a.effective_torques, placements,
                               rng=np.random.default_rng(1), settings=settings, deadline=gone)
    assert cut.stats.timed_out and cut.stats.budget_exhausted and cut.items == ()
    runs = [sample_intersections(scene, a.grasps.poses, a.high_quality, a.effective_torques, placements,
                                 rng=np.random.default_rng(1), settings=settings, deadline=Deadline.after(limit))
            for limit in (600.0, 3600.0)]
    assert not any(r.stats.timed_out for r in runs)
    assert [(i.grasp_id, i.placement_id) for i in runs[0].items] == [(i.grasp_id, i.placement_id) for i in runs[1].items]
    # a complete set may seed the next level: its solved pairs are reused, the set is the same
    again = sample_intersections(scene, a.grasps.poses, a.high_quality, a.effective_torques, placements,
                                 rng=np.random.default_rng(1), settings=settings, prior=runs[0])
    assert again.stats.pairs_reused > 0
    assert {(i.grasp_id, i.placement_id) for i in runs[0].items} <= {(i.grasp_id, i.placement_id) for i in again.items}
    with pytest.raises(Exception, match="prior"):
        sample_intersections(scene, a.grasps.poses, a.high_quality, a.effective_torques, placements,
                             rng=np.random.default_rng(1), settings=settings, prior=cut)
    # sampled in slices (the planner tries each slice's pairs), the complete set is the same
    sampler = IntersectionSampler(scene, a.grasps.poses, a.high_quality, a.effective_torques, placements,
                                  rng=np.random.default_rng(1), settings=settings)
    sizes = []
    while not sampler.complete:
        part = sampler.advance(pairs=3)
        sizes.append(part.stats.pairs_examined)
    assert len(sizes) > 2 and sizes == sorted(sizes)
    whole = [(i.grasp_id, i.placement_id, i.q_grasp.tobytes()) for i in runs[0].items]
    assert [(i.grasp_id, i.placement_id, i.q_grasp.tobytes()) for i in part.items] == whole


def _unreachable_goal_demo():
    doc = copy.deepcopy(json.loads(BUILTIN_SCENES["demo"].read_text()))
    doc["object"]["goal"]["xyz"] = [1.22, 0.45, 0.72]  # on the table, beyond the arm
    return parse_scene(doc)


@pytest.mark.slow
def test_an_infeasible_verdict_is_the_same_whatever_the_time_limit() -> None:
    scene = _unreachable_goal_demo()
    verdicts = {}
    for limit in (3.0, 20.0, 60.0):
        plan, wall = _plan(scene, limit)
        _within_deadline(plan, limit, wall)
        verdicts[limit] = (plan.status, plan.reason)
    assert verdicts[60.0][0] is PlanStatus.INFEASIBLE, verdicts[60.0]
    assert "every one of 3 sampling levels examined in full" in verdicts[60.0][1]
    for status, reason in verdicts.values():  # a shorter limit may time out, never give another proof
        assert status is PlanStatus.TIMEOUT or (status, reason) == verdicts[60.0]


@pytest.mark.slow
@pytest.mark.parametrize("limit", [3.0, 5.0, 8.0])
def test_rearrange_hammer_far_is_never_infeasible_under_a_short_limit(limit: float) -> None:
    """The issue's first row: infeasible after 4.27 s at T = 5 and 6.69 s at T = 8, solved at 60 s."""
    plan, wall = _plan(load_scene(shared_path("scenes", "rearrange-hammer-far.json")), limit)
    _within_deadline(plan, limit, wall)
    assert plan.status in (PlanStatus.SOLVED, PlanStatus.TIMEOUT), plan.reason
    if plan.status is PlanStatus.TIMEOUT:
        assert "still open" in plan.reason or "time ran out during" in plan.reason


# ------------------------------------------------------------------ failure 2: giving up early

@pytest.mark.slow
@pytest.mark.parametrize("scene", ["direct-can", "rearrange-bar-box", "rearrange-hammer-far"])
def test_a_timeout_comes_only_after_the_whole_budget(scene: str) -> None:
    """The issue's second failure: timeouts after 1.33-1.62 s of a 3 s budget."""
    limit = 3.0
    plan, wall = _plan(load_scene(shared_path("scenes", f"{scene}.json")), limit)
    _within_deadline(plan, limit, wall)
    assert plan.status is not PlanStatus.INFEASIBLE, plan.reason
    if plan.status is PlanStatus.TIMEOUT:
        assert plan.stats["planning_time_s"] >= limit, plan.stats["planning_time_s"]


# ------------------------------------------------------------------ failure 3: overrunning the deadline

class _SlowPredictor:
    """The default grasp predictor behind a learned model's latency (it cannot be interrupted)."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s
        self.inner = AntipodalGraspPredictor(seed=0)

    def __call__(self, scene_cloud, object_cloud):
        time.sleep(self.delay_s)
        return self.inner(scene_cloud, object_cloud)


def test_a_stage_that_cannot_be_interrupted_still_returns_by_the_deadline() -> None:
    scene = load_scene(BUILTIN_SCENES["demo"])
    plan, wall = _plan(scene, 1.0, grasp_predictor=_SlowPredictor(4.0))
    _within_deadline(plan, 1.0, wall)
    assert plan.status is PlanStatus.TIMEOUT and "perception" in plan.reason


@pytest.mark.slow
@pytest.mark.parametrize("limit", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("scene", ["direct-can", "rearrange-bar-box", "rearrange-hammer-far"])
def test_every_run_returns_by_its_deadline(scene: str, limit: float) -> None:
    """The issue's third failure: 1.35 s for a 1 s limit."""
    plan, wall = _plan(load_scene(shared_path("scenes", f"{scene}.json")), limit)
    _within_deadline(plan, limit, wall)
    assert plan.status is not PlanStatus.INFEASIBLE, plan.reason


# ------------------------------------------------------------------ anytime: a found plan may be improved, on request

@pytest.mark.slow
def test_an_improving_run_whose_later_stage_runs_over_still_answers_its_best_plan() -> None:
    """With `improve`, a plan found before the deadline is the answer even when the stage in
    progress at the deadline does not return (here a user's progress callback that blocks as
    the next sampling level starts, as a slow logger or UI might): the watchdog hands back
    the best plan, not a timeout."""
    scene = load_scene(shared_path("scenes", "direct-can.json"))
    limit = 20.0
    seen: list[str] = []

    def blocking_progress(message: str) -> None:
        seen.append(message)
        if message.startswith("level 1:"):  # level 0 has been worked; the run is improving
            time.sleep(limit + 2 * allowed_overrun_s(limit))

    improving = RegraspSettings(analysis=AnalysisSettings(com="oracle"), improve=True)
    planner = RegraspPlanner(scene, settings=improving)
    t = time.perf_counter()
    plan = planner.plan(seed=1, time_limit_s=limit, progress=blocking_progress)
    wall = time.perf_counter() - t
    assert any(m.startswith("level 1:") for m in seen), "the run never reached a second level"
    assert plan.status is PlanStatus.SOLVED, plan.reason
    assert wall <= limit + allowed_overrun_s(limit)


@pytest.mark.slow
def test_improving_a_found_plan_is_optional_and_never_makes_it_longer() -> None:
    scene = load_scene(shared_path("scenes", "direct-can.json"))
    limit = 40.0
    first, wall = _plan(scene, limit, seed=1)
    assert first.status is PlanStatus.SOLVED, first.reason
    improving = RegraspSettings(analysis=AnalysisSettings(com="oracle"), improve=True)
    better, wall_better = _plan(scene, limit, seed=1, settings=improving)
    _within_deadline(better, limit, wall_better)
    assert better.status is PlanStatus.SOLVED, better.reason
    assert len(better.segments) <= len(first.segments)
    # by default a plan returns as soon as it is found; improving spends the rest of the budget
    assert better.stats["planning_time_s"] >= first.stats["planning_time_s"]


# ------------------------------------------------------------------ issue 15: the task MDP's build

@pytest.mark.slow
def test_a_task_mdp_build_past_the_limit_stops_at_its_own_check() -> None:
    """The MDP build looks at the run's deadline: a build whose (user's, slow) shaping is still
    running when the limit passes stops at its next check and the run reports its open work
    itself. Without the checks the build ran on and the watchdog had to abandon the stage
    ("time ran out during building the task MDP")."""
    scene = load_scene(shared_path("scenes", "direct-can.json"))
    limit = 30.0
    calls: list[int] = []
    start: list[float] = []

    def slow_shaping(action, intersections) -> float:
        if not calls:  # the first build's first action: wait out the limit
            time.sleep(max(0.0, start[0] + limit + 0.1 - time.perf_counter()))
        calls.append(action.id)
        time.sleep(0.002)  # then a slow preference: a whole level's build takes seconds
        return 0.0

    settings = RegraspSettings(analysis=AnalysisSettings(com="oracle"), mdp=MdpSettings(shaping=slow_shaping))
    planner = RegraspPlanner(scene, settings=settings)
    start.append(time.perf_counter())
    plan = planner.plan(seed=0, time_limit_s=limit)
    wall = time.perf_counter() - start[0]
    assert calls, "the run never built a task MDP"
    assert plan.status is PlanStatus.TIMEOUT
    assert "building the task MDP" not in (plan.reason or ""), plan.reason  # not the watchdog's verdict
    assert plan.reason.startswith("no complete plan within the time limit"), plan.reason
    _within_deadline(plan, limit, wall)
