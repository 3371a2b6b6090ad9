"""Task planning over the intersections of the foliations.

Data flow: `IntersectionSet` → `build_mdp` (states, actions, rewards) → `value_iteration`
→ `task_sequence` (the greedy plan) → motion planner → `on_success` / `on_failure` →
value iteration again. `TaskPlanner` wraps that loop; `MtgPlanner` is the
mode-transition-graph baseline with the same interface (`make_task_planner`).
"""

from __future__ import annotations

from ..foliation.manifolds import ActionKind, Foliation, Manifold
from .elements import Action, State, StateKind
from .mdp import MdpSettings, TaskMdp, build_mdp
from .mtg import MtgPlanner, MtgSettings, WeightUpdate, WeightUpdateStatus
from .planners import PlannerKind, SequencePlanner, make_task_planner
from .replanning import (ProbabilityUpdate, SimilarityRule, TaskPlanner, UpdateStatus, nearby_placements, on_failure,
                         on_success, similar_actions)
from .sequence import PlannerStats, SequenceStatus, TaskSequence
from .shaping import CombinedShaping, LiftTorqueShaping, RewardShaping, SlideShaping
from .value_iteration import (NO_ACTION, ConvergenceStatus, ValueIterationSettings, ValueResult, greedy_policy,
                              most_likely_sequence, q_values, task_sequence, value_iteration)

__all__ = [
    "NO_ACTION", "Action", "ActionKind", "CombinedShaping", "ConvergenceStatus", "Foliation", "LiftTorqueShaping", "Manifold", "MdpSettings", "MtgPlanner",
    "MtgSettings", "PlannerKind", "PlannerStats", "ProbabilityUpdate", "RewardShaping", "SequencePlanner",
    "SequenceStatus", "SimilarityRule", "SlideShaping", "State", "StateKind", "TaskMdp", "TaskPlanner",
    "TaskSequence", "UpdateStatus", "ValueIterationSettings", "ValueResult", "WeightUpdate", "WeightUpdateStatus",
    "build_mdp", "greedy_policy", "make_task_planner", "most_likely_sequence", "nearby_placements", "on_failure",
    "on_success", "q_values", "similar_actions", "task_sequence", "value_iteration",
]
