"""Value iteration on the task MDP, the greedy policy, and the task sequence it yields.

Formulation (exactly what `value_iteration` computes). For an action a from s to s'
with success probability p_a and success reward r_a = R(s') + shaping(a)
(`TaskMdp.rewards`; R = target_reward at a target, step_reward elsewhere), F the
failure penalty and γ the discount:

    Q(a)  = p_a·(r_a + γ·V(s')) − (1 − p_a)·F
          = ρ_a + γ·(P V)_a,          ρ_a = p_a·r_a − (1 − p_a)·F,
                                      P (A×N, sparse): P[a, s'] = p_a, P[a, FAILURE] = 1 − p_a
    V(s)  = max over usable actions a from s of Q(a)     for live, non-terminal s
    V(s)  = 0                                            for targets and FAILURE (terminal)
    V(s)  = −F                                           for dead states (no target reachable)

An action is usable when p_a > 0 and both its ends are live (`TaskMdp.usable_actions`):
a dead state counts as failing and is never planned into. Sweeps are synchronous
(Jacobi): V_{k+1} = max(ρ + γ P V_k) per state, vectorized as one sparse product and
one segmented max (`np.maximum.reduceat`) over actions grouped by source. They stop
when max_s |V_{k+1}(s) − V_k(s)| ≤ tolerance, or after `max_iterations`.

With γ = 1 this is a stochastic shortest-path problem: every live state has a policy
that ends (at a target or in FAILURE) and a cycle of certain actions costs a step per
turn, so value iteration converges from any start — which is what lets re-planning
warm-start from the previous values after probabilities change. A cold start begins at
−F: from below, values rise along paths in a few sweeps, whereas from above a cycle of
certain actions (approach ⇄ release) only sinks by one step reward per sweep.

The optimal policy can prefer to fail: when every remaining way to a target is a long
shot, circling through risky actions (failing soon, at little step cost) is worth more
than paying the steps of an attempt. `task_sequence` then reports a LOOP, and
`most_likely_sequence` gives the sequence with the highest success probability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import networkx as nx
import numpy as np

from ..deadline import Deadline
from ..errors import InvalidArgumentError
from .mdp import TaskMdp
from .sequence import SequenceStatus, TaskSequence

__all__ = [
    "NO_ACTION", "ConvergenceStatus", "ValueIterationSettings", "ValueResult", "greedy_policy",
    "most_likely_sequence", "q_values", "task_sequence", "value_iteration",
]

NO_ACTION = -1
"""Policy entry of a state without a usable action (terminal or dead)."""


@dataclass(frozen=True, kw_only=True)
class ValueIterationSettings:
    """tolerance: stop when no value changes by more than this in a sweep (reward units).
    max_iterations: sweeps at most."""

    tolerance: float = 1e-6
    max_iterations: int = 100_000

    def __post_init__(self) -> None:
        if not (isinstance(self.tolerance, (int, float)) and math.isfinite(self.tolerance) and self.tolerance > 0):
            raise InvalidArgumentError("tolerance", "must be a positive number", value=self.tolerance)
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise InvalidArgumentError("max_iterations", "must be an int >= 1", value=self.max_iterations)


class ConvergenceStatus(StrEnum):
    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"


@dataclass(frozen=True, kw_only=True, eq=False)
class ValueResult:
    """values: (N,) V per state. q: (A,) Q per action (−inf for unusable actions).
    iterations: sweeps made. residual: the last sweep's largest change."""

    status: ConvergenceStatus
    values: np.ndarray
    q: np.ndarray
    iterations: int
    residual: float

    @property
    def converged(self) -> bool:
        return self.status is ConvergenceStatus.CONVERGED


def _fixed_values(mdp: TaskMdp) -> tuple[np.ndarray, np.ndarray]:
    """(mask of states that are backed up, value of the others)."""
    live = mdp.live_states()
    terminal = mdp.terminal
    update = live & ~terminal
    fixed = np.where(terminal, 0.0, -mdp.settings.failure_penalty)
    return update, fixed


def _check_values(mdp: TaskMdp, values: np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.shape != (mdp.n_states,) or not np.all(np.isfinite(v)):
        raise InvalidArgumentError(name, f"must be {mdp.n_states} finite values, one per state", value=v.shape)
    return v


def q_values(mdp: TaskMdp, values: np.ndarray | ValueResult) -> np.ndarray:
    """(A,) Q(a) = ρ_a + γ (P V)_a for usable actions, −inf for the others."""
    v = _check_values(mdp, values.values if isinstance(values, ValueResult) else values, "values")
    q = mdp.expected_rewards() + mdp.settings.gamma * (mdp.transition_matrix() @ v)
    return np.where(mdp.usable_actions(), q, -np.inf)


SWEEPS_PER_DEADLINE_CHECK = 64
"""`value_iteration` looks at its deadline once per this many sweeps."""


def value_iteration(mdp: TaskMdp, settings: ValueIterationSettings | None = None,
                    initial: np.ndarray | ValueResult | None = None, *,
                    deadline: Deadline | None = None) -> ValueResult:
    """Optimal values of `mdp` under its current probabilities (see the module docstring).

    initial: values to start from (re-planning passes the previous result); −F by
        default. Terminal and dead states are reset to their fixed values first.
    deadline: raises `DeadlineExceeded` at a check past it (a big MDP under load may
        sweep for seconds).
    """
    settings = settings if settings is not None else ValueIterationSettings()
    update, fixed = _fixed_values(mdp)
    if initial is None:
        v = np.full(mdp.n_states, -mdp.settings.failure_penalty)
    else:
        v = _check_values(mdp, initial.values if isinstance(initial, ValueResult) else initial, "initial").copy()
    v[~update] = fixed[~update]

    usable = mdp.usable_actions()
    ids = np.flatnonzero(usable)
    src = mdp.sources[ids]
    order = np.argsort(src, kind="stable")
    ids, src = ids[order], src[order]
    starts = np.flatnonzero(np.r_[True, src[1:] != src[:-1]]) if ids.size else np.empty(0, dtype=np.int64)
    heads = src[starts]
    # Restricting P and ρ to usable actions, sorted by source, makes each sweep one
    # sparse product and one segmented max.
    matrix = mdp.transition_matrix()[ids]
    rho = mdp.expected_rewards()[ids]
    gamma = mdp.settings.gamma

    residual = math.inf
    iterations = 0
    status = ConvergenceStatus.MAX_ITERATIONS
    if heads.size == 0:
        residual, status = 0.0, ConvergenceStatus.CONVERGED
    while heads.size and iterations < settings.max_iterations:
        if deadline is not None and iterations % SWEEPS_PER_DEADLINE_CHECK == 0:
            deadline.check(f"value iteration (sweep {iterations})")
        q = rho + gamma * (matrix @ v)
        best = np.maximum.reduceat(q, starts)
        residual = float(np.max(np.abs(best - v[heads])))
        v[heads] = best
        iterations += 1
        if residual <= settings.tolerance:
            status = ConvergenceStatus.CONVERGED
            break
    values = v
    values.setflags(write=False)
    q_all = q_values(mdp, values)
    q_all.setflags(write=False)
    return ValueResult(status=status, values=values, q=q_all, iterations=iterations, residual=residual)


def greedy_policy(mdp: TaskMdp, values: np.ndarray | ValueResult) -> np.ndarray:
    """(N,) the action each state takes (`NO_ACTION` where none is usable).

    The best Q wins; exact ties go to the lowest action id, so the policy is
    deterministic.
    """
    v = values.values if isinstance(values, ValueResult) else values
    q = q_values(mdp, v)
    ids = np.flatnonzero(np.isfinite(q))
    policy = np.full(mdp.n_states, NO_ACTION, dtype=np.int64)
    if ids.size == 0:
        return policy
    src = mdp.sources[ids]
    order = np.lexsort((ids, -q[ids], src))
    ids, src = ids[order], src[order]
    first = np.r_[True, src[1:] != src[:-1]]
    policy[src[first]] = ids[first]
    return policy


def task_sequence(mdp: TaskMdp, values: np.ndarray | ValueResult, start: int | None = None) -> TaskSequence:
    """The actions the greedy policy takes from `start` (default s0) to a target."""
    v = _check_values(mdp, values.values if isinstance(values, ValueResult) else values, "values")
    start = mdp.start if start is None else int(start)
    if not 0 <= start < mdp.n_states:
        raise InvalidArgumentError("start", f"must be a state id in [0, {mdp.n_states})", value=start)
    value = float(v[start])
    if mdp.target_states.size == 0:
        return TaskSequence(status=SequenceStatus.NO_TARGET, actions=(), states=(start,), value=value,
                            reason="no liftable (grasp, goal placement) pair: the MDP has no target state")
    if mdp.states[start].is_target:
        return TaskSequence(status=SequenceStatus.SOLVED, actions=(), states=(start,), value=value)
    if not mdp.live_states()[start]:
        return TaskSequence(status=SequenceStatus.UNREACHABLE, actions=(), states=(start,), value=value,
                            reason=f"no chain of actions with p > 0 leads from state {start} to a target")
    policy = greedy_policy(mdp, v)
    actions = []
    states = [start]
    visited = {start}
    s = start
    while not mdp.states[s].is_target:
        a = int(policy[s])
        if a == NO_ACTION:
            return TaskSequence(status=SequenceStatus.DEAD_END, actions=tuple(actions), states=tuple(states),
                                value=value, reason=f"state {s} ({mdp.states[s].kind.value}) has no usable action")
        action = mdp.actions[a]
        actions.append(action)
        s = action.goal
        states.append(s)
        if s in visited:
            return TaskSequence(status=SequenceStatus.LOOP, actions=tuple(actions), states=tuple(states), value=value,
                                reason=f"the greedy policy returns to state {s}")
        visited.add(s)
    return TaskSequence(status=SequenceStatus.SOLVED, actions=tuple(actions), states=tuple(states), value=value)


TIE_WEIGHT = 1e-6
"""Weight of −r_a (steps and shaping) against −log p_a in `most_likely_sequence`."""


def most_likely_sequence(mdp: TaskMdp, start: int | None = None) -> TaskSequence:
    """The sequence most likely to succeed: the path from `start` to a target maximizing
    Π p_a over usable actions (Dijkstra on −log p_a), ties to fewer steps and less shaping.

    Since each action that succeeds leads to one state, Π p_a along a path is exactly
    the success probability of following it. `value` is that probability.
    """
    start = mdp.start if start is None else int(start)
    if not 0 <= start < mdp.n_states:
        raise InvalidArgumentError("start", f"must be a state id in [0, {mdp.n_states})", value=start)
    if mdp.target_states.size == 0:
        return TaskSequence(status=SequenceStatus.NO_TARGET, actions=(), states=(start,), value=0.0,
                            reason="no liftable (grasp, goal placement) pair: the MDP has no target state")
    if mdp.states[start].is_target:
        return TaskSequence(status=SequenceStatus.SOLVED, actions=(), states=(start,), value=1.0)
    if not mdp.live_states()[start]:
        return TaskSequence(status=SequenceStatus.UNREACHABLE, actions=(), states=(start,), value=0.0,
                            reason=f"no chain of actions with p > 0 leads from state {start} to a target")
    usable = mdp.usable_actions()
    with np.errstate(divide="ignore"):
        weight = -np.log(mdp.probabilities) + TIE_WEIGHT * np.maximum(0.0, -mdp.rewards)
    dist, paths = nx.single_source_dijkstra(
        mdp.graph, start, weight=lambda u, v, d: weight[d["action"]] if usable[d["action"]] else None)
    cost, target = min((dist[int(t)], int(t)) for t in mdp.target_states if int(t) in dist)
    states = tuple(paths[target])
    actions = tuple(mdp.action_between(u, v) for u, v in zip(states[:-1], states[1:]))
    probability = float(np.prod([mdp.probabilities[a.id] for a in actions]))
    return TaskSequence(status=SequenceStatus.SOLVED, actions=actions, states=states, value=probability)
