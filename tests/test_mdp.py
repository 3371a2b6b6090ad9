"""The task MDP: states and actions exactly as the rules give them, on synthetic sets."""

from __future__ import annotations

import dataclasses
import math

import networkx as nx
import numpy as np
import pytest
from _task_fixtures import (COUNTS_PAIRS, COUNTS_QUALITY, NQ, counts_set, make_intersections, q_init,
                            random_intersections, tiny_set)

from regrasp.errors import InvalidArgumentError
from regrasp.task import (ActionKind, CombinedShaping, Foliation, LiftTorqueShaping, Manifold, MdpSettings,
                          SlideShaping, StateKind, build_mdp)

NO_SHAPING = MdpSettings(shaping=None)


def _by_kind(mdp, kind):
    return [a for a in mdp.actions if a.kind is kind]


def test_counts_follow_the_rules():
    mdp = build_mdp(counts_set(), q_init(), NO_SHAPING)
    # By hand (see COUNTS_PAIRS): 9 items, 3 liftable ((1,1), (1,2), (3,0)), one target (1,2).
    # Items per placement: p0 {0,2,3}, p1 {0,1,3}, p2 {0,1,2}; per grasp: g0 3, g1 2, g2 2, g3 2.
    assert mdp.n_states == 1 + 9 + 9 + 3 + 1  # s0, PREGRASP, GRASP, LIFTED, FAILURE
    counts = {k: len(_by_kind(mdp, k)) for k in ActionKind}
    assert counts == {
        ActionKind.TRANSIT: 3 + 3 * 2 * 3,     # s0 → 3 pregrasps at the start; 3·2 ordered pairs per placement
        ActionKind.APPROACH: 9,
        ActionKind.RELEASE: 9,
        ActionKind.LIFT: 3,
        ActionKind.SLIDE: 3 * 2 + 2 + 2 + 2,   # n(n−1) ordered placement pairs per grasp
        ActionKind.TRANSFER: 1,                # only (1,1) → (1,2); (3,0) has no liftable goal pair
        ActionKind.PLACE: 0,                   # the planner appends the place after the target: no MDP action
    }
    assert mdp.n_actions == 55
    assert [mdp.states[t].kind for t in mdp.target_states] == [StateKind.LIFTED]
    assert mdp.states[mdp.target_states[0]].grasp_id == 1 and mdp.states[mdp.target_states[0]].placement_id == 2


def test_counts_of_a_formula_on_a_random_set():
    inter = random_intersections(6, 9, seed=3)
    mdp = build_mdp(inter, q_init(), NO_SHAPING)
    items = inter.items
    per_p = {p: sum(it.placement_id == p for it in items) for p in range(6)}
    per_g = {g: sum(it.grasp_id == g for it in items) for g in range(9)}
    liftable = {(it.grasp_id, it.placement_id) for it in items if it.liftable}
    goal = inter.goal_placement
    n = len(items)
    assert mdp.n_states == 2 + 2 * n + len(liftable)
    expected = (per_p[inter.start_placement] + sum(k * (k - 1) for k in per_p.values())  # transit
                + 2 * n + len(liftable)                                               # approach, release, lift
                + sum(k * (k - 1) for k in per_g.values())                            # slide
                + sum(1 for g, p in liftable if p != goal and (g, goal) in liftable))  # transfer
    assert mdp.n_actions == expected


def test_states_lie_on_their_manifolds():
    mdp = build_mdp(counts_set(), q_init(), NO_SHAPING)
    s0 = mdp.states[mdp.start]
    assert s0.kind is StateKind.INITIAL and s0.manifolds == (Manifold(Foliation.REGRASP, 0),)
    np.testing.assert_array_equal(s0.q, q_init())
    g_hq = mdp.states[mdp.grasp(3, 1)]  # high-quality grasp, not liftable here: still on M_transfer(3)
    assert g_hq.manifolds == (Manifold(Foliation.REGRASP, 1), Manifold(Foliation.SLIDE, 3),
                              Manifold(Foliation.TRANSFER, 3))
    for g, hq in enumerate(COUNTS_QUALITY):
        on_transfer = Manifold(Foliation.TRANSFER, g)
        assert all((on_transfer in mdp.states[mdp.grasp(g, p)].manifolds) == hq
                   for gg, p in COUNTS_PAIRS if gg == g)
    g_lq = mdp.states[mdp.grasp(0, 1)]
    assert g_lq.manifolds == (Manifold(Foliation.REGRASP, 1), Manifold(Foliation.SLIDE, 0))
    assert mdp.states[mdp.pregrasp(2, 0)].manifolds == (Manifold(Foliation.REGRASP, 0),)
    assert mdp.states[mdp.lifted(3, 0)].manifolds == (Manifold(Foliation.TRANSFER, 3),)
    with pytest.raises(InvalidArgumentError):
        mdp.lifted(3, 1)  # its lift failed: no LIFTED state
    fail = mdp.states[mdp.failure]
    assert fail.kind is StateKind.FAILURE and fail.terminal and fail.q.size == 0
    item = mdp.item(1, 2)
    np.testing.assert_array_equal(mdp.states[mdp.lifted(1, 2)].q, item.q_lifted)
    np.testing.assert_array_equal(mdp.states[mdp.pregrasp(1, 2)].q, item.q_pregrasp)
    assert not mdp.states[0].q.flags.writeable


def test_actions_carry_kind_manifold_ends_and_probability():
    mdp = build_mdp(counts_set(), q_init(), NO_SHAPING)
    for a in mdp.actions:
        s, t = mdp.states[a.start], mdp.states[a.goal]
        assert mdp.probability(a) == a.initial_probability == (0.5 if a.inside else 1.0)
        assert len(a.manifolds) == (1 if a.inside else 2)
        if a.kind is ActionKind.TRANSIT:
            assert t.kind is StateKind.PREGRASP and s.placement_id == t.placement_id == a.from_placement
            assert s.kind is StateKind.INITIAL or s.grasp_id != t.grasp_id
            assert a.manifolds == (Manifold(Foliation.REGRASP, t.placement_id),)
            assert a.mode is Foliation.REGRASP
        elif a.kind is ActionKind.APPROACH:
            assert (s.kind, t.kind) == (StateKind.PREGRASP, StateKind.GRASP)
            assert a.manifolds == (Manifold(Foliation.REGRASP, s.placement_id), Manifold(Foliation.SLIDE, s.grasp_id))
        elif a.kind is ActionKind.RELEASE:
            assert (s.kind, t.kind) == (StateKind.GRASP, StateKind.PREGRASP)
            assert a.manifolds == (Manifold(Foliation.SLIDE, s.grasp_id), Manifold(Foliation.REGRASP, s.placement_id))
        elif a.kind is ActionKind.LIFT:
            assert (s.kind, t.kind) == (StateKind.GRASP, StateKind.LIFTED)
            assert a.manifolds[1] == Manifold(Foliation.TRANSFER, s.grasp_id) and a.mode is Foliation.TRANSFER
        elif a.kind is ActionKind.SLIDE:
            assert s.kind is t.kind is StateKind.GRASP and s.grasp_id == t.grasp_id == a.grasp_id
            assert s.placement_id != t.placement_id and (a.from_placement, a.to_placement) == (s.placement_id,
                                                                                               t.placement_id)
            assert a.manifolds == (Manifold(Foliation.SLIDE, a.grasp_id),) and a.mode is Foliation.SLIDE
        else:
            assert s.kind is t.kind is StateKind.LIFTED and t.is_target and s.placement_id != 2
            assert a.manifolds == (Manifold(Foliation.TRANSFER, a.grasp_id),)
        if a.kind in (ActionKind.APPROACH, ActionKind.RELEASE, ActionKind.LIFT, ActionKind.SLIDE,
                      ActionKind.TRANSFER):
            assert s.grasp_id == t.grasp_id == a.grasp_id


def test_no_lift_where_the_lift_failed_and_no_actions_out_of_targets():
    mdp = build_mdp(counts_set(), q_init(), NO_SHAPING)
    lifts = {(a.grasp_id, a.from_placement) for a in _by_kind(mdp, ActionKind.LIFT)}
    assert lifts == {g_p for g_p, liftable in COUNTS_PAIRS.items() if liftable}
    for t in mdp.target_states:
        assert mdp.actions_from(int(t)) == ()
    assert mdp.actions_from(mdp.failure) == ()


def test_ids_do_not_depend_on_item_order():
    inter = counts_set()
    shuffled = dataclasses.replace(inter, items=tuple(reversed(inter.items)))
    a, b = build_mdp(inter, q_init(), NO_SHAPING), build_mdp(shuffled, q_init(), NO_SHAPING)
    assert a.actions == b.actions
    assert [(s.kind, s.grasp_id, s.placement_id) for s in a.states] == [(s.kind, s.grasp_id, s.placement_id)
                                                                       for s in b.states]


def test_graph_mirrors_states_and_actions():
    mdp = build_mdp(counts_set(), q_init(), NO_SHAPING)
    g = mdp.graph
    assert isinstance(g, nx.DiGraph)
    assert g.number_of_nodes() == mdp.n_states and g.number_of_edges() == mdp.n_actions
    for a in mdp.actions:
        assert g.edges[a.start, a.goal]["action"] == a.id
        assert mdp.action_between(a.start, a.goal) == a
    with pytest.raises(InvalidArgumentError):
        mdp.action_between(mdp.start, mdp.failure)


def test_transition_matrix_and_expected_rewards():
    mdp = build_mdp(counts_set(), q_init(), NO_SHAPING)
    P = mdp.transition_matrix()
    assert P.shape == (mdp.n_actions, mdp.n_states)
    np.testing.assert_allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0)
    slide = _by_kind(mdp, ActionKind.SLIDE)[0]
    assert P[slide.id, slide.goal] == 0.5 and P[slide.id, mdp.failure] == 0.5
    # ρ = p·r − (1 − p)·F: a slide into a non-target state, a lift into one.
    assert mdp.expected_rewards()[slide.id] == pytest.approx(0.5 * -1.0 - 0.5 * 1000.0)
    transfer = _by_kind(mdp, ActionKind.TRANSFER)[0]
    assert mdp.rewards[transfer.id] == 100.0
    mdp.set_probabilities([slide.id], 0.2)
    assert mdp.transition_matrix()[slide.id, slide.goal] == pytest.approx(0.2)
    assert mdp.transition_matrix()[slide.id, mdp.failure] == pytest.approx(0.8)


def test_default_shaping_penalizes_slides_by_distance():
    mdp = build_mdp(counts_set(), q_init())  # default: SlideShaping(2 per slide, 1 per metre)
    for a in mdp.actions:
        if a.kind is ActionKind.SLIDE:
            d = 0.2 * abs(a.to_placement - a.from_placement)  # placements 0.2 m apart along x
            assert mdp.rewards[a.id] == pytest.approx(-1.0 - 2.0 - d)
            assert mdp.shaping_rewards[a.id] == pytest.approx(-2.0 - d)
        else:
            assert mdp.shaping_rewards[a.id] == 0.0


def test_custom_shaping_is_called_per_action():
    seen = []

    def shaping(action, intersections):
        seen.append(action.kind)
        return -0.5 if action.kind is ActionKind.TRANSIT else 0.0

    mdp = build_mdp(counts_set(), q_init(), MdpSettings(shaping=shaping))
    assert len(seen) == mdp.n_actions
    transit = _by_kind(mdp, ActionKind.TRANSIT)[0]
    assert mdp.rewards[transit.id] == pytest.approx(-1.5)


def test_lift_torque_shaping_prefers_the_grasp_nearest_the_com():
    inter = counts_set()
    limit = 0.05  # torques are 0.01 (high) and 0.1 (low, capped at the limit)
    shaping = CombinedShaping((SlideShaping(), LiftTorqueShaping(max_holding_torque=limit, penalty_at_limit=3.0)))
    mdp = build_mdp(inter, q_init(), MdpSettings(shaping=shaping))
    lifts = _by_kind(mdp, ActionKind.LIFT)
    assert lifts
    for a in lifts:
        expected = -3.0 * min(float(inter.torques[a.grasp_id]) / limit, 1.0)
        assert mdp.shaping_rewards[a.id] == pytest.approx(expected)
    slide = _by_kind(mdp, ActionKind.SLIDE)[0]
    assert mdp.shaping_rewards[slide.id] == pytest.approx(SlideShaping()(slide, inter))
    with pytest.raises(InvalidArgumentError, match="max_holding_torque"):
        LiftTorqueShaping(max_holding_torque=0.0)
    with pytest.raises(InvalidArgumentError, match="parts"):
        CombinedShaping((SlideShaping(), "not callable"))


def test_bad_shaping_is_refused():
    with pytest.raises(InvalidArgumentError, match="finite"):
        build_mdp(tiny_set(), q_init(), MdpSettings(shaping=lambda a, i: math.nan))
    with pytest.raises(InvalidArgumentError, match="< 0"):  # a cycle would pay with gamma = 1
        build_mdp(tiny_set(), q_init(), MdpSettings(shaping=lambda a, i: 5.0))
    build_mdp(tiny_set(), q_init(), MdpSettings(gamma=0.9, shaping=lambda a, i: 5.0))  # discounted: allowed


def test_liveness_prunes_dead_states():
    # Grasp 0 is liftable at the start but not at the goal: LIFTED(0, 0) cannot reach a target.
    inter = make_intersections({(0, 0): True, (1, 0): False, (1, 1): False, (2, 1): True},
                               n_placements=2, high_quality=(True, False, True), start=0, goal=1)
    mdp = build_mdp(inter, q_init(), NO_SHAPING)
    live = mdp.live_states()
    assert not live[mdp.lifted(0, 0)] and not live[mdp.failure]
    assert live[mdp.start] and live[mdp.lifted(2, 1)] and live[mdp.grasp(0, 0)]
    lift = mdp.action_between(mdp.grasp(0, 0), mdp.lifted(0, 0))
    assert not mdp.usable_actions()[lift.id]
    # A zero probability cuts the only way on: everything before it dies.
    slide = mdp.action_between(mdp.grasp(1, 0), mdp.grasp(1, 1))
    mdp.set_probabilities([slide.id], 0.0)
    assert not mdp.live_states()[mdp.start]


def test_probability_updates_respect_solved_actions():
    mdp = build_mdp(tiny_set(), q_init(), NO_SHAPING)
    v = mdp.version
    mdp.mark_solved([0])
    assert mdp.probability(0) == 1.0 and mdp.solved[0] and mdp.version > v
    with pytest.raises(InvalidArgumentError, match="solved"):
        mdp.set_probabilities([0], 0.3)
    with pytest.raises(InvalidArgumentError):
        mdp.set_probabilities([1], 1.5)
    with pytest.raises(ValueError):
        mdp.probabilities[1] = 0.2  # read-only view


def test_action_lookup_refuses_foreign_actions():
    a, b = build_mdp(tiny_set(), q_init(), NO_SHAPING), build_mdp(counts_set(), q_init(), NO_SHAPING)
    assert a.action(3) is a.actions[3]
    with pytest.raises(InvalidArgumentError):
        a.action(b.actions[-1])
    with pytest.raises(InvalidArgumentError):
        a.action(a.n_actions)


@pytest.mark.parametrize("change, match", [
    (dict(pairs={(0, 0): True, (1, 0): True}, high_quality=(True, False)), "not high-quality"),
    (dict(pairs={(0, 5): False}, high_quality=(True,)), "placement id"),
    (dict(pairs={(0, 0): False}, high_quality=(True,), start=4), "start_placement"),
])
def test_inconsistent_intersections_are_refused(change, match):
    pairs = change.pop("pairs")
    with pytest.raises(InvalidArgumentError, match=match):
        build_mdp(make_intersections(pairs, n_placements=2, **change), q_init())


def test_duplicate_pairs_and_bad_configurations_are_refused():
    inter = tiny_set()
    with pytest.raises(InvalidArgumentError, match="duplicates"):
        build_mdp(dataclasses.replace(inter, items=inter.items + inter.items[:1]), q_init())
    with pytest.raises(InvalidArgumentError, match="q_init"):
        build_mdp(inter, [0.0, math.nan, 0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="length 3"):  # items' configurations are of length NQ
        build_mdp(inter, np.zeros(3))
    assert NQ != 3


@pytest.mark.parametrize("kwargs", [
    dict(gamma=0.0), dict(gamma=1.1), dict(gamma=math.nan), dict(step_reward=0.0), dict(step_reward=1.0),
    dict(target_reward=0.0), dict(failure_penalty=-1.0), dict(inside_probability=0.0),
    dict(between_probability=1.5), dict(shaping="slides"),
])
def test_settings_are_validated(kwargs):
    with pytest.raises(InvalidArgumentError):
        MdpSettings(**kwargs)


def test_settings_are_frozen_and_keyword_only():
    s = MdpSettings(gamma=0.9, step_reward=0.0)  # a zero step reward is fine when discounted
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.gamma = 0.5
    with pytest.raises(TypeError):
        MdpSettings(0.9)
    with pytest.raises(InvalidArgumentError):
        SlideShaping(penalty_per_slide=-1.0)


# ------------------------------------------------------------------ the run's deadline

class _CancelAfter:
    """A shaping that ends `deadline` at its `calls`-th call (a build that outlives the run's budget)."""

    def __init__(self, deadline, calls: int) -> None:
        self.deadline, self.calls, self.seen = deadline, calls, 0

    def __call__(self, action, intersections) -> float:
        self.seen += 1
        if self.seen == self.calls:
            self.deadline.cancel()
        return -0.1


def test_the_build_stops_at_its_deadline_during_the_shaping():
    from regrasp.deadline import Deadline, DeadlineExceeded
    from regrasp.task import mdp as mdp_module

    inter = random_intersections(40, 60, seed=5, reach=0.9)
    full = build_mdp(inter, q_init(), NO_SHAPING)
    assert full.n_actions > 2 * mdp_module.DEADLINE_STRIDE  # the build passes several checks
    deadline = Deadline()
    shaping = _CancelAfter(deadline, 10)
    with pytest.raises(DeadlineExceeded, match="building the task MDP"):
        build_mdp(inter, q_init(), MdpSettings(shaping=shaping), deadline=deadline)
    assert shaping.seen <= 10 + mdp_module.SHAPING_STRIDE  # stopped at the next check, not at the end


def test_a_spent_deadline_builds_nothing_and_the_planners_pass_it_on():
    from regrasp.deadline import Deadline, DeadlineExceeded
    from regrasp.task import make_task_planner

    spent = Deadline()
    spent.cancel()
    with pytest.raises(DeadlineExceeded, match="building the task MDP"):
        build_mdp(tiny_set(), q_init(), NO_SHAPING, deadline=spent)
    for planner in ("mdp", "mtg"):
        with pytest.raises(DeadlineExceeded, match="building the task MDP"):
            make_task_planner(tiny_set(), q_init(), planner=planner, deadline=spent)
    # an open deadline changes nothing
    assert build_mdp(tiny_set(), q_init(), NO_SHAPING, deadline=Deadline()).n_actions == \
        build_mdp(tiny_set(), q_init(), NO_SHAPING).n_actions


def test_the_deadline_must_be_a_deadline():
    with pytest.raises(InvalidArgumentError, match="deadline"):
        build_mdp(tiny_set(), q_init(), NO_SHAPING, deadline=5.0)


def test_batched_shaping_gives_exactly_the_per_action_values():
    """The built-in shapings value all actions at once (`batch`); the MDP's rewards are the
    same numbers as one call per action (a wrapper without `batch` forces that path)."""
    inter = random_intersections(8, 12, seed=7, reach=0.8)
    shaping = CombinedShaping((SlideShaping(penalty_per_rad=0.5), LiftTorqueShaping(max_holding_torque=0.4)))

    def per_action(action, intersections):
        return shaping(action, intersections)

    batched = build_mdp(inter, q_init(), MdpSettings(shaping=shaping))
    one_by_one = build_mdp(inter, q_init(), MdpSettings(shaping=per_action))
    assert np.any(batched.shaping_rewards != 0)
    assert np.array_equal(batched.shaping_rewards, one_by_one.shaping_rewards)
    assert np.array_equal(batched.rewards, one_by_one.rewards)


def test_a_combined_shaping_calls_parts_without_batch_one_action_at_a_time():
    inter = random_intersections(5, 6, seed=2)
    seen = []

    def custom(action, intersections):
        seen.append(action.id)
        return -0.25 if action.kind is ActionKind.APPROACH else 0.0

    mdp = build_mdp(inter, q_init(), MdpSettings(shaping=CombinedShaping((SlideShaping(), custom))))
    assert sorted(seen) == list(range(mdp.n_actions))
    approach = np.array([a.kind is ActionKind.APPROACH for a in mdp.actions])
    assert np.all(mdp.shaping_rewards[approach] == -0.25)


def test_a_combined_part_without_batch_is_still_checked():
    inter = random_intersections(5, 6, seed=2)
    with pytest.raises(InvalidArgumentError, match="shaping"):
        build_mdp(inter, q_init(), MdpSettings(shaping=CombinedShaping((SlideShaping(), lambda a, i: math.nan))))
