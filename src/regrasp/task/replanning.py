"""Re-planning: what the task planner learns from the motion planner, and the MDP planner.

When the motion planner solves an action, the action is certain from then on; when it
fails, the action becomes less likely, and so do actions that would probably fail for
the same reason (a `SimilarityRule`):

- on success: p ← 1.0, and the action is marked solved: nothing lowers it again;
- on failure: p ← max(floor, p·failure_factor) for the action, and
  p ← max(floor, p·similar_factor) for every unsolved similar action, where similar is
  - slide / transfer: the same placement pair (from, to) with another grasp, or the same
    grasp between placements near the failed pair's (each end within
    `placement_distance_m` in xy and `placement_yaw_rad` in yaw; a placement is near
    itself);
  - transit / approach / release / lift: the same kind of motion to a target
    configuration within `configuration_radius` (max-norm, rad or m) of the failed one's
    — with the default 0, only motions into the very same state.

Then value iteration runs again from the current values (`TaskPlanner`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..deadline import Deadline
from ..errors import InvalidArgumentError
from ..foliation.records import IntersectionSet
from ..geometry import yaw_of
from ..foliation.manifolds import ActionKind
from .elements import KIND_CODES, Action
from .mdp import MdpSettings, TaskMdp, build_mdp
from .sequence import PlannerStats, SequenceStatus, TaskSequence
from .value_iteration import (ValueIterationSettings, ValueResult, most_likely_sequence, task_sequence,
                              value_iteration)

log = logging.getLogger(__name__)

__all__ = [
    "ProbabilityUpdate", "SimilarityRule", "TaskPlanner", "UpdateStatus", "nearby_placements", "on_failure",
    "on_success", "similar_actions",
]


@dataclass(frozen=True, kw_only=True)
class SimilarityRule:
    """How a failure lowers success probabilities (see the module docstring).

    failure_factor: multiplies the failed action's probability, in (0, 1].
    similar_factor: multiplies each similar action's probability, in [failure_factor, 1]
        (similar actions drop less than the one that failed).
    floor: no probability is lowered below this, in [0, 1). With 0 a failed action can
        become impossible; the default keeps every action a last resort.
    placement_distance_m: placements this close in xy (m) count as nearby.
    placement_yaw_rad: ... and this close in yaw (rad).
    configuration_radius: target configurations this close (max-norm, rad or m) count
        as the same for transit / approach / release / lift.
    """

    failure_factor: float = 0.3
    similar_factor: float = 0.7
    floor: float = 0.01
    placement_distance_m: float = 0.05
    placement_yaw_rad: float = math.radians(20.0)
    configuration_radius: float = 0.0

    def __post_init__(self) -> None:
        for name in ("failure_factor", "similar_factor", "floor", "placement_distance_m", "placement_yaw_rad",
                     "configuration_radius"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InvalidArgumentError(name, "must be a finite number >= 0", value=v)
        if not 0 < self.failure_factor <= 1:
            raise InvalidArgumentError("failure_factor", "must be in (0, 1]", value=self.failure_factor)
        if not self.failure_factor <= self.similar_factor <= 1:
            raise InvalidArgumentError("similar_factor", f"must be in [failure_factor={self.failure_factor}, 1]",
                                       value=self.similar_factor)
        if self.floor >= 1:
            raise InvalidArgumentError("floor", "must be in [0, 1)", value=self.floor)


class UpdateStatus(StrEnum):
    RAISED = "raised"  # success: probability set to 1 and the action marked solved
    LOWERED = "lowered"  # failure: the action and its similar ones lowered
    UNCHANGED = "unchanged"  # success of a solved action, or failure reported for one (ignored)


@dataclass(frozen=True, kw_only=True)
class ProbabilityUpdate:
    """status; action: its id; probability: its probability now; similar: ids lowered with it."""

    status: UpdateStatus
    action: int
    probability: float
    similar: tuple[int, ...] = ()


def nearby_placements(intersections: IntersectionSet, rule: SimilarityRule) -> np.ndarray:
    """(P, P) bool: placements within the rule's xy distance and yaw of each other."""
    poses = np.asarray(intersections.placements, dtype=float).reshape(-1, 4, 4)
    xy = poses[:, :2, 3]
    yaw = np.array([yaw_of(t) for t in poses])
    dist = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    dyaw = np.abs((yaw[:, None] - yaw[None, :] + math.pi) % (2 * math.pi) - math.pi)
    return (dist <= rule.placement_distance_m) & (dyaw <= rule.placement_yaw_rad)


def similar_actions(mdp: TaskMdp, action: Action | int, rule: SimilarityRule | None = None) -> np.ndarray:
    """Ids of the unsolved actions similar to `action` (itself excluded), ascending."""
    rule = rule if rule is not None else SimilarityRule()
    a = mdp.action(action)
    same_kind = mdp.kinds == KIND_CODES.index(a.kind)
    if a.kind in (ActionKind.SLIDE, ActionKind.TRANSFER):
        near = nearby_placements(mdp.intersections, rule)
        fp, tp, g = mdp.from_placements, mdp.to_placements, mdp.grasps
        same_pair = (fp == a.from_placement) & (tp == a.to_placement) & (g != a.grasp_id)
        same_grasp_nearby = (g == a.grasp_id) & near[a.from_placement, fp] & near[a.to_placement, tp]
        mask = same_kind & (same_pair | same_grasp_nearby)
    else:
        configs = mdp.configurations
        target_q = configs[a.goal]
        cand = np.flatnonzero(same_kind)
        dist = np.max(np.abs(configs[mdp.targets_of[cand]] - target_q), axis=1)
        mask = np.zeros(mdp.n_actions, dtype=bool)
        mask[cand[dist <= rule.configuration_radius]] = True
    mask[a.id] = False
    mask &= ~mdp.solved
    return np.flatnonzero(mask)


def _lowered(p: np.ndarray, factor: float, floor: float) -> np.ndarray:
    """p·factor, not below the floor, and never above p (one already under the floor stays)."""
    return np.minimum(p, np.maximum(floor, p * factor))


def on_success(mdp: TaskMdp, action: Action | int) -> ProbabilityUpdate:
    """The motion planner solved `action`: p ← 1.0 for good."""
    a = mdp.action(action)
    if mdp.solved[a.id]:
        return ProbabilityUpdate(status=UpdateStatus.UNCHANGED, action=a.id, probability=1.0)
    mdp.mark_solved([a.id])
    return ProbabilityUpdate(status=UpdateStatus.RAISED, action=a.id, probability=1.0)


def on_failure(mdp: TaskMdp, action: Action | int, rule: SimilarityRule | None = None) -> ProbabilityUpdate:
    """The motion planner failed on `action`: lower it and its similar actions."""
    rule = rule if rule is not None else SimilarityRule()
    a = mdp.action(action)
    if mdp.solved[a.id]:
        log.warning("failure reported for action %d (%s), already solved: its probability stays 1.0", a.id,
                    a.kind.value)
        return ProbabilityUpdate(status=UpdateStatus.UNCHANGED, action=a.id, probability=1.0)
    similar = similar_actions(mdp, a, rule)
    p = mdp.probabilities
    mdp.set_probabilities(similar, _lowered(p[similar], rule.similar_factor, rule.floor))
    mdp.set_probabilities([a.id], _lowered(p[[a.id]], rule.failure_factor, rule.floor))
    return ProbabilityUpdate(status=UpdateStatus.LOWERED, action=a.id, probability=float(mdp.probabilities[a.id]),
                             similar=tuple(int(i) for i in similar))


class TaskPlanner:
    """The MDP task planner: build once, then alternate `next_sequence()` and `report()`.

    Deterministic: the same intersections, settings and reports give the same sequences.
    Each `next_sequence()` after a report runs value iteration again, warm-started from
    the current values (capped at −F after a failure, which converges in a few sweeps
    where the uncapped values would sink slowly).

    fallback: when the greedy policy loops (the values say failing soon beats every
    remaining attempt, or value iteration hit its cap), propose the most probable
    sequence instead (`most_likely_sequence`, marked `fallback=True`): the motion planner
    is still owed the best attempt. With False the LOOP result is returned as is.

    deadline: the build, value iteration and the fallback stop at it (`DeadlineExceeded`;
    the planner's state is as before the call that raised).
    """

    name = "mdp"

    def __init__(self, intersections: IntersectionSet, q_init: np.ndarray, *, mdp_settings: MdpSettings | None = None,
                 value_iteration_settings: ValueIterationSettings | None = None,
                 similarity: SimilarityRule | None = None, fallback: bool = True,
                 deadline: Deadline | None = None) -> None:
        self._fallback = bool(fallback)
        self._deadline = deadline
        self._mdp = build_mdp(intersections, q_init, mdp_settings, deadline=deadline)
        self._vi = value_iteration_settings if value_iteration_settings is not None else ValueIterationSettings()
        self._similarity = similarity if similarity is not None else SimilarityRule()
        self._result: ValueResult | None = None
        self._sequence: TaskSequence | None = None
        self._failed_since_plan = False
        self._stats = PlannerStats()

    @property
    def mdp(self) -> TaskMdp:
        return self._mdp

    @property
    def values(self) -> np.ndarray:
        """The current values (−F before the first plan)."""
        if self._result is None:
            return np.full(self._mdp.n_states, -self._mdp.settings.failure_penalty)
        return self._result.values

    @property
    def last_result(self) -> ValueResult | None:
        return self._result

    @property
    def stats(self) -> PlannerStats:
        return self._stats

    @property
    def replans(self) -> int:
        return self._stats.replans

    def next_sequence(self) -> TaskSequence:
        """The greedy sequence under the current probabilities (recomputed only after a report)."""
        if self._sequence is not None:
            return self._sequence
        initial = None if self._result is None else self._result.values
        if initial is not None and self._failed_since_plan:
            # A failure only lowers values. From above, a cycle of certain actions
            # (approach ⇄ release) sinks by one step reward per sweep; from below (capped
            # at −F) values rise along paths in a few sweeps.
            initial = np.minimum(initial, -self._mdp.settings.failure_penalty)
        self._result = value_iteration(self._mdp, self._vi, initial=initial, deadline=self._deadline)
        if not self._result.converged:
            log.warning("value iteration stopped after %d sweeps (residual %.3g)", self._result.iterations,
                        self._result.residual)
        seq = task_sequence(self._mdp, self._result)
        if seq.status is SequenceStatus.LOOP and self._fallback:
            if self._deadline is not None:
                self._deadline.check("the most likely task sequence")
            best = most_likely_sequence(self._mdp)
            log.info("greedy policy loops (%s); proposing the most probable sequence (p = %.3g)", seq.reason,
                     best.value)
            seq = dataclasses.replace(best, fallback=True, reason=f"fallback: {seq.reason}")
        self._sequence = seq
        replan = self._failed_since_plan
        self._failed_since_plan = False
        s = self._stats
        self._stats = PlannerStats(plans=s.plans + 1, replans=s.replans + replan, successes=s.successes,
                                   failures=s.failures, sweeps=s.sweeps + self._result.iterations)
        log.debug("%s plan %d (%d sweeps): %s %s", self.name, self._stats.plans, self._result.iterations,
                  self._sequence.status.value, self._sequence.kinds)
        return self._sequence

    def report(self, action: Action | int, solved: bool, *, impossible: bool = False) -> ProbabilityUpdate:
        """What the motion planner found for `action`: solved, or failed.

        `impossible`: the failure is certain to repeat (the motion's start or goal is
        invalid, not merely unsolved in time), so the action's probability goes to 0
        instead of the similarity rule's floor; similar actions drop as for any failure.
        """
        if impossible and solved:
            raise InvalidArgumentError("impossible", "a solved action cannot be impossible")
        if solved:
            update = on_success(self._mdp, action)
        else:
            update = on_failure(self._mdp, action, self._similarity)
            if impossible and not self._mdp.solved[self._mdp.action(action).id]:
                self._mdp.set_probabilities([self._mdp.action(action).id], 0.0)
                update = dataclasses.replace(update, probability=0.0)
        if update.status is not UpdateStatus.UNCHANGED:
            self._sequence = None
            self._failed_since_plan |= not solved
        s = self._stats
        self._stats = PlannerStats(plans=s.plans, replans=s.replans, successes=s.successes + bool(solved),
                                   failures=s.failures + (not solved), sweeps=s.sweeps)
        return update
