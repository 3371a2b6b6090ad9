"""Re-planning: probability updates, the similarity rule, and the MDP task planner's loop."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _task_fixtures import direct_set, make_intersections, placement, q_init, random_intersections, rearrange_set

from regrasp.errors import InvalidArgumentError
from regrasp.task import (ActionKind, SequenceStatus, SimilarityRule, TaskPlanner, UpdateStatus, build_mdp,
                          make_task_planner, nearby_placements, on_failure, on_success, similar_actions)


def _slide(mdp, g, p, p2):
    return mdp.action_between(mdp.grasp(g, p), mdp.grasp(g, p2))


def test_success_is_certain_for_good():
    mdp = build_mdp(rearrange_set(), q_init())
    slide = _slide(mdp, 0, 0, 1)
    update = on_success(mdp, slide)
    assert update.status is UpdateStatus.RAISED and mdp.probability(slide) == 1.0 and mdp.solved[slide.id]
    assert on_success(mdp, slide).status is UpdateStatus.UNCHANGED
    failed = on_failure(mdp, slide)  # contradicts the solved path: ignored
    assert failed.status is UpdateStatus.UNCHANGED and mdp.probability(slide) == 1.0


def test_failure_lowers_by_the_factor_down_to_the_floor():
    mdp = build_mdp(rearrange_set(), q_init())
    slide = _slide(mdp, 0, 0, 1)
    seen = []
    for _ in range(5):
        seen.append(on_failure(mdp, slide).probability)
    np.testing.assert_allclose(seen, [0.15, 0.045, 0.0135, 0.01, 0.01])
    approach = mdp.action_between(mdp.pregrasp(0, 0), mdp.grasp(0, 0))
    assert on_failure(mdp, approach).probability == pytest.approx(0.3)  # between actions drop too


def test_a_probability_below_the_floor_is_never_raised():
    mdp = build_mdp(rearrange_set(), q_init())
    slide = _slide(mdp, 0, 0, 1)
    mdp.set_probabilities([slide.id], 0.001)
    assert on_failure(mdp, slide).probability == pytest.approx(0.001)


def _nearby_set():
    # p0 and p1 are 2 cm apart (and 0.1 rad); p2 and p4 are 3 cm apart; p3 is near p2 in xy
    # but turned by 0.5 rad. Grasps 0 and 1 reach everything; grasp 2 lifts at the goal p2.
    poses = [placement(0.60), placement(0.62, 0.0, 0.1), placement(1.0), placement(1.01, 0.0, 0.5),
             placement(1.03)]
    pairs = {(g, p): False for g in (0, 1) for p in range(5)}
    pairs[(2, 2)] = True
    return make_intersections(pairs, n_placements=5, high_quality=(False, False, True), start=0, goal=2,
                              placements=poses)


def test_nearby_placements_use_xy_and_yaw():
    near = nearby_placements(_nearby_set(), SimilarityRule())
    assert near[0, 1] and near[2, 4] and near[1, 0] and np.all(np.diag(near))
    assert not near[2, 3]  # 1 cm in xy, but 0.5 rad > 20° in yaw
    assert not near[0, 2]
    assert nearby_placements(_nearby_set(), SimilarityRule(placement_yaw_rad=math.pi))[2, 3]


def test_similar_slides_share_the_placement_pair_or_the_grasp_nearby():
    mdp = build_mdp(_nearby_set(), q_init())
    failed = _slide(mdp, 0, 0, 2)
    similar = {(a.grasp_id, a.from_placement, a.to_placement) for a in
               (mdp.actions[i] for i in similar_actions(mdp, failed))}
    assert similar == {(1, 0, 2),                        # same placement pair, other grasp
                       (0, 0, 4), (0, 1, 2), (0, 1, 4)}  # same grasp, both ends nearby
    on_success(mdp, _slide(mdp, 1, 0, 2))
    update = on_failure(mdp, failed)
    assert update.status is UpdateStatus.LOWERED and update.probability == pytest.approx(0.15)
    assert len(update.similar) == 3  # the solved one is left alone
    p = mdp.probabilities
    for i in update.similar:
        assert p[i] == pytest.approx(0.35)
    assert mdp.probability(_slide(mdp, 1, 0, 2)) == 1.0
    assert mdp.probability(_slide(mdp, 0, 0, 3)) == 0.5 and mdp.probability(_slide(mdp, 0, 2, 0)) == 0.5


def test_similar_transfers_share_the_placement_pair():
    mdp = build_mdp(rearrange_set(), q_init())
    transfer = mdp.action_between(mdp.lifted(1, 1), mdp.lifted(1, 2))
    similar = [mdp.actions[i] for i in similar_actions(mdp, transfer)]
    assert [(a.kind, a.grasp_id, a.from_placement) for a in similar] == [(ActionKind.TRANSFER, 3, 1)]


def test_similar_transits_share_the_target_configuration():
    mdp = build_mdp(rearrange_set(), q_init())
    transit = mdp.action_between(mdp.pregrasp(0, 1), mdp.pregrasp(1, 1))
    similar = [mdp.actions[i] for i in similar_actions(mdp, transit)]
    assert [(a.start, a.goal) for a in similar] == [(mdp.pregrasp(3, 1), mdp.pregrasp(1, 1))]
    # A radius wider than the configurations' spread takes every other transit.
    wide = similar_actions(mdp, transit, SimilarityRule(configuration_radius=2.0))
    n_transits = sum(a.kind is ActionKind.TRANSIT for a in mdp.actions)
    assert len(wide) == n_transits - 1
    approach = mdp.action_between(mdp.pregrasp(1, 1), mdp.grasp(1, 1))
    assert similar_actions(mdp, approach).size == 0  # no other approach ends at that grasp


@pytest.mark.parametrize("kwargs", [
    dict(failure_factor=0.0), dict(failure_factor=1.5), dict(similar_factor=0.2), dict(similar_factor=1.1),
    dict(floor=1.0), dict(floor=-0.1), dict(placement_distance_m=math.inf), dict(configuration_radius=-1.0),
])
def test_similarity_rule_is_validated(kwargs):
    with pytest.raises(InvalidArgumentError):
        SimilarityRule(**kwargs)


def test_failures_change_the_sequence_and_solved_actions_stay_certain():
    planner = TaskPlanner(rearrange_set(), q_init())
    first = planner.next_sequence()
    assert first.kinds == ("transit", "approach", "slide", "release", "transit", "approach", "lift", "transfer")
    assert planner.next_sequence() is first  # nothing reported: nothing recomputed
    for a in first.actions[:-1]:
        planner.report(a, True)
    update = planner.report(first.actions[-1], False)
    assert update.status is UpdateStatus.LOWERED
    second = planner.next_sequence()
    assert second.solved and second.actions != first.actions
    assert first.actions[-1] not in second.actions
    assert all(planner.mdp.probability(a) == 1.0 for a in first.actions[:-1])
    previous = second
    for _ in range(3):  # keep failing the last unsolved action: the plan moves on each time
        unsolved = [a for a in previous.actions if not planner.mdp.solved[a.id]]
        planner.report(unsolved[-1], False)
        nxt = planner.next_sequence()
        assert nxt.solved and nxt.actions != previous.actions and nxt.value < previous.value
        previous = nxt
    assert all(planner.mdp.probability(a) == 1.0 for a in first.actions[:-1])
    assert planner.stats.replans == planner.replans == 4
    assert planner.stats.failures == 4 and planner.stats.successes == 7 and planner.stats.plans == 5


def test_the_planner_is_deterministic():
    def run():
        planner = TaskPlanner(direct_set(), q_init())
        out = []
        for _ in range(4):
            seq = planner.next_sequence()
            out.append(seq.actions)
            planner.report(seq.actions[-1], False)
        return out, planner.values.copy()

    (a, va), (b, vb) = run(), run()
    assert a == b
    np.testing.assert_array_equal(va, vb)


@pytest.mark.parametrize("planner_name", ["mdp", "mtg"])
def test_the_loop_routes_around_infeasible_actions(planner_name):
    """A stand-in motion planner: some actions can never be planned, the rest always can."""
    inter = direct_set()
    planner = make_task_planner(inter, q_init(), planner=planner_name)
    mdp = planner.mdp
    infeasible = {mdp.action_between(mdp.lifted(1, 0), mdp.lifted(1, 2)).id,  # transfer with grasp 1
                  _slide(mdp, 1, 0, 2).id}                                    # sliding grasp 1 to the goal
    solved: set[int] = set()
    for _ in range(50):
        seq = planner.next_sequence()
        assert seq.solved
        for a in seq.actions:
            if a.id in solved:
                continue
            if a.id in infeasible:
                planner.report(a, False)
                break
            planner.report(a, True)
            solved.add(a.id)
        else:
            break
    else:
        pytest.fail("the task planner never found a feasible sequence")
    assert not infeasible & {a.id for a in seq.actions}
    assert mdp.states[seq.states[-1]].is_target
    assert planner.replans >= 1


@pytest.mark.parametrize("planner_name", ["mdp", "mtg"])
def test_an_impossible_action_is_never_proposed_again(planner_name):
    """An action whose motion can never start (invalid start or goal) leaves the plan for good."""
    planner = make_task_planner(direct_set(), q_init(), planner=planner_name)
    first = planner.next_sequence()
    doomed = next(a for a in first.actions if a.inside)
    planner.report(doomed, False, impossible=True)
    if planner_name == "mdp":
        assert planner.mdp.probability(doomed) == 0.0
    else:
        assert math.isinf(planner.weight(doomed))
    for _ in range(20):
        seq = planner.next_sequence()
        if not seq.solved:
            break
        assert doomed.id not in {a.id for a in seq.actions}
        fresh = next((a for a in seq.actions if a.inside and not planner.mdp.solved[a.id]), None)
        if fresh is None:
            break
        planner.report(fresh, False)
    with pytest.raises(InvalidArgumentError, match="impossible"):
        planner.report(first.actions[0], True, impossible=True)


def test_the_planner_falls_back_to_the_most_probable_sequence():
    planner = TaskPlanner(direct_set(), q_init())
    strict = TaskPlanner(direct_set(), q_init(), fallback=False)
    for p in (planner, strict):
        ids = [a.id for a in p.mdp.actions if a.inside]
        p.mdp.set_probabilities(ids, 1e-4)
    seq = planner.next_sequence()
    assert seq.solved and seq.fallback and "fallback" in seq.reason
    assert seq.kinds == ("transit", "approach", "lift", "transfer")
    assert strict.next_sequence().status is SequenceStatus.LOOP


def test_unreachable_is_reported_not_raised():
    planner = TaskPlanner(make_intersections({(0, 0): False, (1, 1): True}, n_placements=2,
                                             high_quality=(False, True)), q_init())
    seq = planner.next_sequence()
    assert seq.status is SequenceStatus.UNREACHABLE and not seq.solved


def test_reports_take_ids_and_refuse_strangers():
    planner = TaskPlanner(direct_set(), q_init())
    seq = planner.next_sequence()
    planner.report(seq.actions[0].id, True)
    assert planner.mdp.solved[seq.actions[0].id]
    other = build_mdp(rearrange_set(), q_init())
    with pytest.raises(InvalidArgumentError):
        planner.report(other.actions[-1], False)


def test_scale_many_placements_and_grasps():
    inter = random_intersections(30, 60, seed=7)
    planner = TaskPlanner(inter, q_init())
    mdp = planner.mdp
    assert mdp.n_states > 1000 and mdp.n_actions > 30_000
    seq = planner.next_sequence()
    assert seq.solved and planner.last_result.converged
    for _ in range(5):
        planner.report(seq.actions[-1], False)
        nxt = planner.next_sequence()
        assert nxt.solved and planner.last_result.converged
        assert nxt.actions != seq.actions or mdp.probability(seq.actions[-1]) > 0.01
        seq = nxt
    assert planner.replans == 5
    assert dataclasses.asdict(planner.stats)["failures"] == 5
