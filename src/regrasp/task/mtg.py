"""Baseline task planner: the mode transition graph of Kingston et al. 2020.

"Informing Multi-Modal Planning with Synergistic Discrete Leads" plans a lead (a
sequence of mode transitions) as a shortest path in a weighted graph and makes edges
more expensive when the motion planner fails on them. Here the graph is the MDP's own
state/action graph, so both planners propose comparable sequences and the motion
planner can take either (``planner="mtg"`` in `make_task_planner`):

- weight of an action at the start: `inside_weight` inside a manifold (transit, slide,
  transfer), `between_weight` across manifolds (approach, release, lift), plus the MDP
  shaping as a cost (max(0, −shaping(a))) when `use_shaping`;
- on failure: w ← w·failure_factor + failure_increment;
- on success: w ← w + success_increment (Kingston's planner penalizes every edge of a
  lead slightly, which diversifies the next lead);
- a lead is the minimum-weight path (Dijkstra) from s0 to the nearest target; ties go to
  the target with the lowest id.

There are no probabilities and no similarity: this is the baseline.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from enum import StrEnum

import networkx as nx
import numpy as np

from ..deadline import Deadline
from ..errors import InvalidArgumentError
from ..foliation.records import IntersectionSet
from .elements import Action
from .mdp import MdpSettings, TaskMdp, build_mdp
from .sequence import PlannerStats, SequenceStatus, TaskSequence

log = logging.getLogger(__name__)

__all__ = ["MtgPlanner", "MtgSettings", "WeightUpdate", "WeightUpdateStatus"]


@dataclass(frozen=True, kw_only=True)
class MtgSettings:
    """Edge weights of the mode transition graph (dimensionless, ≥ 0).

    inside_weight / between_weight: initial weights of inside / between actions.
    failure_factor (≥ 1) and failure_increment: w ← w·factor + increment on failure.
    success_increment: added on success.
    use_shaping: add the MDP's shaping (as a cost) to the initial weights.
    """

    inside_weight: float = 1.0
    between_weight: float = 0.01
    failure_factor: float = 1.0
    failure_increment: float = 10.0
    success_increment: float = 0.1
    use_shaping: bool = True

    def __post_init__(self) -> None:
        for name in ("inside_weight", "between_weight", "failure_factor", "failure_increment", "success_increment"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InvalidArgumentError(name, "must be a finite number >= 0", value=v)
        if self.failure_factor < 1:
            raise InvalidArgumentError("failure_factor", "must be >= 1 (a failure never makes an edge cheaper)",
                                       value=self.failure_factor)
        if self.failure_factor == 1 and self.failure_increment == 0:
            raise InvalidArgumentError("failure_increment", "must be > 0 when failure_factor is 1")


class WeightUpdateStatus(StrEnum):
    RAISED_ON_FAILURE = "raised_on_failure"
    RAISED_ON_SUCCESS = "raised_on_success"


@dataclass(frozen=True, kw_only=True)
class WeightUpdate:
    status: WeightUpdateStatus
    action: int
    weight: float


class MtgPlanner:
    """The MTG baseline with the `TaskPlanner` interface (`next_sequence`, `report`)."""

    name = "mtg"

    def __init__(self, intersections: IntersectionSet, q_init: np.ndarray, *, settings: MtgSettings | None = None,
                 mdp_settings: MdpSettings | None = None, deadline: Deadline | None = None) -> None:
        self._settings = settings if settings is not None else MtgSettings()
        self._deadline = deadline
        self._mdp = build_mdp(intersections, q_init, mdp_settings, deadline=deadline)
        s = self._settings
        inside = np.array([a.inside for a in self._mdp.actions], dtype=bool)
        w = np.where(inside, s.inside_weight, s.between_weight).astype(float)
        if s.use_shaping:
            w += np.maximum(0.0, -self._mdp.shaping_rewards)
        self._weights = w
        self._sequence: TaskSequence | None = None
        self._failed_since_plan = False
        self._stats = PlannerStats()

    @property
    def mdp(self) -> TaskMdp:
        """The MDP whose states and actions the graph is made of (its probabilities are unused)."""
        return self._mdp

    @property
    def weights(self) -> np.ndarray:
        v = self._weights.view()
        v.setflags(write=False)
        return v

    def weight(self, action: Action | int) -> float:
        return float(self._weights[self._mdp.action(action).id])

    @property
    def stats(self) -> PlannerStats:
        return self._stats

    @property
    def replans(self) -> int:
        return self._stats.replans

    def _lead(self) -> TaskSequence:
        mdp = self._mdp
        start = mdp.start
        targets = mdp.target_states
        if targets.size == 0:
            return TaskSequence(status=SequenceStatus.NO_TARGET, actions=(), states=(start,), value=0.0,
                                reason="no liftable (grasp, goal placement) pair: the graph has no target")
        w = self._weights
        # an impossible action (infinite weight) is no edge at all
        dist, paths = nx.single_source_dijkstra(
            mdp.graph, start, weight=lambda u, v, d: w[d["action"]] if math.isfinite(w[d["action"]]) else None)
        reached = [(dist[int(t)], int(t)) for t in targets if int(t) in dist]
        if not reached:
            return TaskSequence(status=SequenceStatus.UNREACHABLE, actions=(), states=(start,), value=-math.inf,
                                reason=f"no path in the mode transition graph from state {start} to a target")
        cost, target = min(reached)
        states = tuple(paths[target])
        actions = tuple(mdp.action_between(u, v) for u, v in zip(states[:-1], states[1:]))
        return TaskSequence(status=SequenceStatus.SOLVED, actions=actions, states=states, value=-float(cost))

    def next_sequence(self) -> TaskSequence:
        """The current minimum-weight lead (recomputed only after a report)."""
        if self._sequence is not None:
            return self._sequence
        if self._deadline is not None:
            self._deadline.check("the mode transition graph's shortest path")
        self._sequence = self._lead()
        s = self._stats
        self._stats = PlannerStats(plans=s.plans + 1, replans=s.replans + self._failed_since_plan,
                                   successes=s.successes, failures=s.failures, sweeps=0)
        self._failed_since_plan = False
        log.debug("mtg plan %d: %s %s", self._stats.plans, self._sequence.status.value, self._sequence.kinds)
        return self._sequence

    def report(self, action: Action | int, solved: bool, *, impossible: bool = False) -> WeightUpdate:
        """What the motion planner found for `action`: its weight grows (a little on success).

        `impossible`: the failure is certain to repeat (the motion's start or goal is
        invalid), so the action leaves the graph (infinite weight).
        """
        a = self._mdp.action(action)
        s = self._settings
        if impossible and solved:
            raise InvalidArgumentError("impossible", "a solved action cannot be impossible")
        if impossible:
            self._weights[a.id] = math.inf
            status = WeightUpdateStatus.RAISED_ON_FAILURE
            self._failed_since_plan = True
        elif solved:
            self._weights[a.id] += s.success_increment
            status = WeightUpdateStatus.RAISED_ON_SUCCESS
        else:
            self._weights[a.id] = self._weights[a.id] * s.failure_factor + s.failure_increment
            status = WeightUpdateStatus.RAISED_ON_FAILURE
            self._failed_since_plan = True
        self._sequence = None
        st = self._stats
        self._stats = PlannerStats(plans=st.plans, replans=st.replans, successes=st.successes + bool(solved),
                                   failures=st.failures + (not solved), sweeps=0)
        return WeightUpdate(status=status, action=a.id, weight=float(self._weights[a.id]))
