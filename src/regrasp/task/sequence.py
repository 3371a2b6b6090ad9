"""What a task planner hands to the motion planner: a typed sequence of actions.

Both task planners (the MDP's greedy policy and the MTG baseline) answer with a
`TaskSequence`; its status says why when there is no sequence, never `None`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from .elements import Action

__all__ = ["PlannerStats", "SequenceStatus", "TaskSequence"]


class SequenceStatus(StrEnum):
    """How extracting a sequence from the start state ended.

    SOLVED: the actions lead from the start to a target.
    NO_TARGET: the MDP has no target state (no liftable pair at the goal placement).
    UNREACHABLE: no chain of actions with p > 0 leads from the start to a target.
    LOOP: the greedy policy came back to a state it had visited: the values are not
        converged, or the remaining chances are so poor that failing soon (circling
        through risky actions) is worth more than the steps of a long shot.
    DEAD_END: the greedy policy reached a non-target state without a usable action.
    """

    SOLVED = "solved"
    NO_TARGET = "no_target"
    UNREACHABLE = "unreachable"
    LOOP = "loop"
    DEAD_END = "dead_end"


@dataclass(frozen=True, kw_only=True)
class TaskSequence:
    """A task plan: the actions to refine, in order.

    states: the states visited, starting at the start state (one more than `actions`).
    value: the planner's estimate for the start: MDP, V(start); MDP fallback and
        `most_likely_sequence`, the success probability Π p_a; MTG, minus the path weight.
    reason: why, when the status is not SOLVED, or why a fallback was used.
    fallback: True when the MDP's greedy policy would rather fail than try (it circles
        through risky actions) and this is the most probable sequence instead.
    Unless SOLVED, `actions` holds the prefix that was followed before the problem.
    """

    status: SequenceStatus
    actions: tuple[Action, ...]
    states: tuple[int, ...]
    value: float
    reason: str = ""
    fallback: bool = False

    @property
    def solved(self) -> bool:
        return self.status is SequenceStatus.SOLVED

    @property
    def kinds(self) -> tuple[str, ...]:
        """The action kinds in order, e.g. ``("transit", "approach", "lift", "transfer")``."""
        return tuple(a.kind.value for a in self.actions)

    def __len__(self) -> int:
        return len(self.actions)


@dataclass(frozen=True, kw_only=True)
class PlannerStats:
    """Counters of a task planner (FORMATS.md reports `replans` as `task_replans`).

    plans: sequences computed. replans: sequences computed after a failure was reported.
    successes / failures: reports received. sweeps: value-iteration sweeps (0 for MTG).
    """

    plans: int = 0
    replans: int = 0
    successes: int = 0
    failures: int = 0
    sweeps: int = 0
