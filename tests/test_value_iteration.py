"""Value iteration: hand-computed values on tiny MDPs, convergence, warm starts, sequences."""

from __future__ import annotations

import numpy as np
import pytest
from _task_fixtures import direct_set, make_intersections, q_init, rearrange_set, tiny_set

from regrasp.errors import InvalidArgumentError
from regrasp.task import (NO_ACTION, ActionKind, ConvergenceStatus, MdpSettings, SequenceStatus,
                          ValueIterationSettings, build_mdp, greedy_policy, most_likely_sequence, q_values,
                          task_sequence, value_iteration)

TIGHT = ValueIterationSettings(tolerance=1e-12)


def _tiny(gamma: float = 1.0):
    mdp = build_mdp(tiny_set(), q_init(), MdpSettings(gamma=gamma, failure_penalty=100.0, shaping=None))
    ids = dict(s0=mdp.start, pre0=mdp.pregrasp(0, 0), grasp0=mdp.grasp(0, 0), lifted0=mdp.lifted(0, 0),
               pre1=mdp.pregrasp(0, 1), grasp1=mdp.grasp(0, 1), target=mdp.lifted(0, 1), fail=mdp.failure)
    return mdp, ids


def test_hand_computed_values_undiscounted():
    # step −1, target +100, failure −100, inside p = 0.5, between p = 1, γ = 1:
    #   V(target) = 0,  V(LIFTED0) = transfer: .5·(100 + 0) − .5·100 = 0
    #   V(GRASP1) = lift into the target: 1·(100 + 0) = 100;  V(PRE1) = approach: −1 + 100 = 99
    #   V(GRASP0) = max(lift: −1 + 0 = −1, slide: .5·(−1 + 100) − 50 = −0.5,
    #                   release: −1 + V(PRE0)) = −0.5
    #   V(PRE0) = approach: −1 − 0.5 = −1.5;  V(s0) = transit: .5·(−1 − 1.5) − 50 = −51.25
    mdp, s = _tiny()
    result = value_iteration(mdp, TIGHT)
    assert result.status is ConvergenceStatus.CONVERGED
    expected = {"s0": -51.25, "pre0": -1.5, "grasp0": -0.5, "lifted0": 0.0, "pre1": 99.0, "grasp1": 100.0,
                "target": 0.0, "fail": 0.0}
    for name, value in expected.items():
        assert result.values[s[name]] == pytest.approx(value, abs=1e-9), name
    seq = task_sequence(mdp, result)
    assert seq.status is SequenceStatus.SOLVED
    assert seq.kinds == ("transit", "approach", "slide", "lift")
    assert seq.states == (s["s0"], s["pre0"], s["grasp0"], s["grasp1"], s["target"])
    assert seq.value == pytest.approx(-51.25)


def test_hand_computed_values_discounted():
    # γ = 0.9: V(GRASP1) = 100, V(PRE1) = −1 + .9·100 = 89, V(LIFTED0) = .5·100 − 50 = 0,
    #   V(GRASP0) = max(lift: −1 + .9·0 = −1, slide: .5·(−1 + 90) − 50 = −5.5) = −1,
    #   V(PRE0) = −1 + .9·(−1) = −1.9,  V(s0) = .5·(−1 + .9·(−1.9)) − 50 = −51.355
    mdp, s = _tiny(gamma=0.9)
    result = value_iteration(mdp, TIGHT)
    for name, value in {"s0": -51.355, "pre0": -1.9, "grasp0": -1.0, "pre1": 89.0, "grasp1": 100.0}.items():
        assert result.values[s[name]] == pytest.approx(value, abs=1e-9), name
    assert task_sequence(mdp, result).kinds == ("transit", "approach", "lift", "transfer")


def test_q_values_are_the_backup_of_the_values():
    mdp, s = _tiny()
    result = value_iteration(mdp, TIGHT)
    slide = mdp.action_between(s["grasp0"], s["grasp1"])
    lift = mdp.action_between(s["grasp0"], s["lifted0"])
    release = mdp.action_between(s["grasp0"], s["pre0"])
    assert result.q[slide.id] == pytest.approx(-0.5)
    assert result.q[lift.id] == pytest.approx(-1.0)
    assert result.q[release.id] == pytest.approx(-2.5)
    np.testing.assert_allclose(q_values(mdp, result.values), result.q)
    # At the fixed point each live state's value is its best Q (Bellman residual within tolerance).
    policy = greedy_policy(mdp, result)
    has = policy != NO_ACTION
    np.testing.assert_allclose(result.q[policy[has]], result.values[has], atol=1e-9)
    assert policy[s["target"]] == policy[s["fail"]] == NO_ACTION


def test_a_lower_probability_changes_the_plan():
    mdp, s = _tiny()
    slide = mdp.action_between(s["grasp0"], s["grasp1"])
    mdp.set_probabilities([slide.id], 0.1)
    result = value_iteration(mdp, TIGHT)
    # slide: .1·(−1 + 100) − .9·100 = −80.1 < lift: −1, so V(GRASP0) = −1 and the plan lifts.
    assert result.values[s["grasp0"]] == pytest.approx(-1.0)
    assert result.values[s["s0"]] == pytest.approx(0.5 * (-1 - 2.0) - 50)
    assert task_sequence(mdp, result).kinds == ("transit", "approach", "lift", "transfer")


def test_direct_case_lifts_without_sliding():
    mdp = build_mdp(direct_set(), q_init())
    seq = task_sequence(mdp, value_iteration(mdp))
    assert seq.status is SequenceStatus.SOLVED
    assert seq.kinds == ("transit", "approach", "lift", "transfer")
    assert {a.grasp_id for a in seq.actions} == {1}


def test_rearrange_case_slides_then_regrasps():
    mdp = build_mdp(rearrange_set(), q_init())
    seq = task_sequence(mdp, value_iteration(mdp))
    assert seq.status is SequenceStatus.SOLVED
    assert seq.kinds == ("transit", "approach", "slide", "release", "transit", "approach", "lift", "transfer")
    slide = seq.actions[2]
    assert (slide.grasp_id, slide.from_placement, slide.to_placement) == (0, 0, 1)
    assert seq.actions[-1].grasp_id == 1 and mdp.states[seq.states[-1]].is_target


def test_warm_start_converges_at_once_to_the_same_values():
    mdp = build_mdp(rearrange_set(), q_init())
    cold = value_iteration(mdp, TIGHT)
    warm = value_iteration(mdp, TIGHT, initial=cold)
    assert warm.iterations == 1 and warm.converged
    np.testing.assert_allclose(warm.values, cold.values, atol=1e-12)
    # After a change the warm start reaches the cold-start answer.
    mdp.set_probabilities([task_sequence(mdp, cold).actions[-1].id], 0.15)
    again_warm = value_iteration(mdp, TIGHT, initial=cold.values)
    again_cold = value_iteration(mdp, TIGHT)
    np.testing.assert_allclose(again_warm.values, again_cold.values, atol=1e-9)


def test_tolerance_and_iteration_cap():
    mdp = build_mdp(rearrange_set(), q_init())
    above = np.zeros(mdp.n_states)  # from above, certain cycles sink one step per sweep: many sweeps
    tight = value_iteration(mdp, TIGHT, initial=above)
    loose = value_iteration(mdp, ValueIterationSettings(tolerance=10.0), initial=above)
    assert loose.converged and loose.iterations < tight.iterations and loose.residual <= 10.0
    capped = value_iteration(mdp, ValueIterationSettings(max_iterations=1))
    assert capped.status is ConvergenceStatus.MAX_ITERATIONS and capped.iterations == 1 and capped.residual > 0
    assert not capped.values.flags.writeable


def test_dead_states_are_never_planned_into():
    # Grasp 0 lifts at the start, but its lift failed at the goal: LIFTED(0, 0) is dead.
    inter = make_intersections({(0, 0): True, (0, 1): False, (1, 1): True}, n_placements=2,
                               high_quality=(True, True), start=0, goal=1)
    mdp = build_mdp(inter, q_init(), MdpSettings(shaping=None))
    result = value_iteration(mdp, TIGHT)
    assert result.values[mdp.lifted(0, 0)] == -1000.0  # dead: as bad as failing
    lift = mdp.action_between(mdp.grasp(0, 0), mdp.lifted(0, 0))
    assert result.q[lift.id] == -np.inf
    seq = task_sequence(mdp, result)
    assert seq.status is SequenceStatus.SOLVED
    assert seq.kinds == ("transit", "approach", "slide", "release", "transit", "approach", "lift")


def _long_shots(mdp, p=1e-4):
    for a in mdp.actions:
        if a.inside:
            mdp.set_probabilities([a.id], p)


def test_failing_soon_can_beat_a_long_shot():
    # With every inside action at p = 1e-4, trying (success 1e-8, a certain step on the
    # way: approach at −1 against p·(T + F) = 0.11 to gain) is worth less than circling
    # through risky transits at the start placement (failing soon, at little step cost):
    # the optimal policy loops, and says so.
    mdp = build_mdp(direct_set(), q_init())
    _long_shots(mdp)
    result = value_iteration(mdp)
    assert result.converged
    seq = task_sequence(mdp, result)
    assert seq.status is SequenceStatus.LOOP and "returns to state" in seq.reason
    assert set(seq.kinds) == {"transit"}
    best = most_likely_sequence(mdp)
    assert best.status is SequenceStatus.SOLVED
    assert best.kinds == ("transit", "approach", "lift", "transfer")  # ties with slide + lift: shaping decides
    assert best.value == pytest.approx(1e-8)


def test_most_likely_sequence_maximizes_the_success_probability():
    mdp = build_mdp(rearrange_set(), q_init())
    best = most_likely_sequence(mdp)
    assert best.value == pytest.approx(0.5 ** 4)
    assert best.kinds == task_sequence(mdp, value_iteration(mdp)).kinds
    assert most_likely_sequence(mdp, start=mdp.target_states[0]).actions == ()


def test_no_target_and_unreachable():
    no_goal_lift = make_intersections({(0, 0): True, (0, 1): False}, n_placements=2, high_quality=(True,))
    mdp = build_mdp(no_goal_lift, q_init())
    seq = task_sequence(mdp, value_iteration(mdp))
    assert seq.status is SequenceStatus.NO_TARGET and seq.actions == () and seq.reason
    disconnected = make_intersections({(0, 0): False, (1, 1): True}, n_placements=2, high_quality=(False, True))
    mdp = build_mdp(disconnected, q_init())
    result = value_iteration(mdp)
    assert result.converged
    seq = task_sequence(mdp, result)
    assert seq.status is SequenceStatus.UNREACHABLE and "target" in seq.reason
    assert result.values[mdp.start] == -1000.0


def test_a_loop_in_the_values_is_reported():
    mdp, s = _tiny()
    values = np.full(mdp.n_states, -1000.0)
    values[[s["target"], s["fail"]]] = 0.0
    values[[s["pre0"], s["grasp0"]]] = 10.0  # approach and release now look best forever
    seq = task_sequence(mdp, values)
    assert seq.status is SequenceStatus.LOOP
    assert seq.kinds == ("transit", "approach", "release") and seq.states[-1] == s["pre0"]


def test_ties_go_to_the_lowest_action_id():
    # Two identical grasps at both placements: every choice between them is an exact tie.
    inter = make_intersections({(0, 0): True, (0, 1): True, (1, 0): True, (1, 1): True}, n_placements=2,
                               high_quality=(True, True))
    mdp = build_mdp(inter, q_init())
    result = value_iteration(mdp, TIGHT)
    first = [a for a in mdp.actions_from(mdp.start)]
    assert result.q[first[0].id] == result.q[first[1].id]
    seq = task_sequence(mdp, result)
    assert seq.actions[0] == min(first, key=lambda a: a.id)
    assert task_sequence(mdp, result) == seq  # deterministic


def test_start_may_be_any_state_and_bad_inputs_are_refused():
    mdp, s = _tiny()
    result = value_iteration(mdp, TIGHT)
    seq = task_sequence(mdp, result, start=s["pre1"])
    assert seq.kinds == ("approach", "lift")
    assert task_sequence(mdp, result, start=s["target"]).status is SequenceStatus.SOLVED
    with pytest.raises(InvalidArgumentError):
        task_sequence(mdp, result, start=mdp.n_states)
    with pytest.raises(InvalidArgumentError):
        task_sequence(mdp, np.zeros(3))
    with pytest.raises(InvalidArgumentError):
        value_iteration(mdp, initial=np.full(mdp.n_states, np.nan))
    with pytest.raises(InvalidArgumentError):
        ValueIterationSettings(tolerance=0.0)
    with pytest.raises(InvalidArgumentError):
        ValueIterationSettings(max_iterations=0)


def test_values_of_every_action_kind_appear_in_a_sequence():
    mdp = build_mdp(rearrange_set(), q_init())
    seq = task_sequence(mdp, value_iteration(mdp))
    assert {a.kind for a in seq.actions} == set(ActionKind) - {ActionKind.PLACE}  # the planner appends the place


def test_value_iteration_stops_at_its_deadline_and_the_planner_keeps_its_state():
    from _task_fixtures import q_init, random_intersections

    from regrasp.deadline import Deadline, DeadlineExceeded
    from regrasp.task import make_task_planner

    inter = random_intersections(6, 9, seed=3)
    spent = Deadline()
    spent.cancel()
    with pytest.raises(DeadlineExceeded, match="value iteration"):
        value_iteration(build_mdp(inter, q_init()), deadline=spent)
    deadline = Deadline()
    planner = make_task_planner(inter, q_init(), deadline=deadline)
    deadline.cancel()  # built in time; the first sequence is asked for too late
    with pytest.raises(DeadlineExceeded):
        planner.next_sequence()
    assert planner.last_result is None and planner.stats.plans == 0
