"""The mode-transition-graph baseline: shortest leads, weights that learn, the shared interface."""

from __future__ import annotations

import pytest
from _task_fixtures import direct_set, make_intersections, q_init, random_intersections, rearrange_set

from regrasp.errors import InvalidArgumentError
from regrasp.task import (ActionKind, MdpSettings, MtgPlanner, MtgSettings, SequencePlanner, SequenceStatus,
                          TaskPlanner, WeightUpdateStatus, make_task_planner)


def test_initial_weights():
    planner = MtgPlanner(direct_set(), q_init())
    mdp = planner.mdp
    for a in mdp.actions:
        w = planner.weight(a)
        if a.kind is ActionKind.SLIDE:  # 1 + the default slide shaping as a cost: 2 + distance (m)
            assert w == pytest.approx(1.0 + 2.0 + 0.2 * abs(a.to_placement - a.from_placement))
        else:
            assert w == (1.0 if a.inside else 0.01)
    plain = MtgPlanner(direct_set(), q_init(), settings=MtgSettings(use_shaping=False))
    assert all(plain.weight(a) == 1.0 for a in mdp.actions if a.kind is ActionKind.SLIDE)


def test_shortest_lead_in_the_direct_case():
    planner = MtgPlanner(direct_set(), q_init())
    seq = planner.next_sequence()
    assert seq.status is SequenceStatus.SOLVED
    assert seq.kinds == ("transit", "approach", "lift", "transfer")
    assert seq.value == pytest.approx(-(1 + 0.01 + 0.01 + 1))
    assert planner.next_sequence() is seq


def test_rearrange_case_matches_the_mdp_planner():
    mtg = MtgPlanner(rearrange_set(), q_init()).next_sequence()
    mdp = TaskPlanner(rearrange_set(), q_init()).next_sequence()
    assert mtg.actions == mdp.actions


def test_failures_route_around():
    planner = MtgPlanner(direct_set(), q_init())
    mdp = planner.mdp
    first = planner.next_sequence()
    transfer = first.actions[-1]
    update = planner.report(transfer, False)
    assert update.status is WeightUpdateStatus.RAISED_ON_FAILURE and update.weight == pytest.approx(11.0)
    second = planner.next_sequence()
    # Next cheapest: slide grasp 1 to the goal (1 + 2 + 0.4) and lift there, 4.42 in all.
    assert second.kinds == ("transit", "approach", "slide", "lift")
    assert second.value == pytest.approx(-(1 + 0.01 + 3.4 + 0.01))
    planner.report(second.actions[2], False)
    third = planner.next_sequence()
    assert third.solved and transfer not in third.actions and second.actions[2] not in third.actions
    assert mdp.states[third.states[-1]].is_target
    assert planner.replans == 2 and planner.stats.failures == 2


def test_success_adds_a_little():
    planner = MtgPlanner(direct_set(), q_init(), settings=MtgSettings(failure_factor=2.0, failure_increment=0.0))
    seq = planner.next_sequence()
    update = planner.report(seq.actions[0], True)
    assert update.status is WeightUpdateStatus.RAISED_ON_SUCCESS and update.weight == pytest.approx(1.1)
    assert planner.report(seq.actions[-1], False).weight == pytest.approx(2.0)
    assert planner.stats.successes == 1 and planner.replans == 0
    planner.next_sequence()
    assert planner.replans == 1


def test_no_target_and_unreachable():
    no_target = MtgPlanner(make_intersections({(0, 0): True, (0, 1): False}, n_placements=2,
                                              high_quality=(True,)), q_init())
    assert no_target.next_sequence().status is SequenceStatus.NO_TARGET
    apart = MtgPlanner(make_intersections({(0, 0): False, (1, 1): True}, n_placements=2,
                                          high_quality=(False, True)), q_init())
    seq = apart.next_sequence()
    assert seq.status is SequenceStatus.UNREACHABLE and seq.reason


@pytest.mark.parametrize("kwargs", [dict(inside_weight=-1.0), dict(failure_factor=0.5),
                                    dict(failure_factor=1.0, failure_increment=0.0), dict(between_weight=float("nan"))])
def test_settings_are_validated(kwargs):
    with pytest.raises(InvalidArgumentError):
        MtgSettings(**kwargs)


def test_factory_swaps_planners_behind_one_interface():
    mdp_planner = make_task_planner(direct_set(), q_init())
    mtg_planner = make_task_planner(direct_set(), q_init(), planner="mtg")
    assert isinstance(mdp_planner, TaskPlanner) and isinstance(mtg_planner, MtgPlanner)
    for p in (mdp_planner, mtg_planner):
        assert isinstance(p, SequencePlanner)
        assert p.next_sequence().kinds == ("transit", "approach", "lift", "transfer")
    with pytest.raises(InvalidArgumentError, match="mdp, mtg"):
        make_task_planner(direct_set(), q_init(), planner="rrt")
    with pytest.raises(InvalidArgumentError):
        make_task_planner(direct_set(), q_init(), planner="mdp", mtg=MtgSettings())
    with pytest.raises(InvalidArgumentError):
        make_task_planner(direct_set(), q_init(), planner="mtg", fallback=False)
    # Without shaping, MTG cannot tell "slide to the goal, lift" from "lift, transfer".
    plain = make_task_planner(direct_set(), q_init(), planner="mtg", mdp_settings=MdpSettings(shaping=None))
    assert plain.next_sequence().value == pytest.approx(-2.02)


def test_scale():
    planner = MtgPlanner(random_intersections(30, 60, seed=7), q_init())
    seq = planner.next_sequence()
    assert seq.solved
    for _ in range(3):
        planner.report(seq.actions[-1], False)
        seq = planner.next_sequence()
        assert seq.solved
