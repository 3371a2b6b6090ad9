"""The task MDP's states and actions, over the foliation model's manifolds.

Plain immutable records; `regrasp.task.mdp` builds them from an intersection set and
keeps everything that changes (success probabilities) out of them. Foliations,
manifolds and action kinds are `regrasp.foliation.manifolds`'s, the same the plan uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np

from ..foliation.manifolds import ActionKind, Foliation, Manifold

__all__ = ["KIND_CODES", "Action", "State", "StateKind"]


class StateKind(StrEnum):
    INITIAL = "initial"
    PREGRASP = "pregrasp"
    GRASP = "grasp"
    LIFTED = "lifted"
    FAILURE = "failure"


KIND_CODES: tuple[ActionKind, ...] = tuple(ActionKind)
"""`TaskMdp.kinds[a]` indexes this tuple (small ints keep the similarity rules vectorized)."""


@dataclass(frozen=True, kw_only=True, eq=False)
class State:
    """An end configuration of an intersection motion.

    grasp_id / placement_id: the item's co-parameters (None for s0's grasp and for FAILURE).
    q: the configuration, read-only (empty for FAILURE).
    manifolds: every manifold the configuration lies on.
    """

    id: int
    kind: StateKind
    grasp_id: int | None
    placement_id: int | None
    q: np.ndarray
    manifolds: tuple[Manifold, ...]
    is_target: bool = False

    @property
    def terminal(self) -> bool:
        return self.is_target or self.kind is StateKind.FAILURE

    def __repr__(self) -> str:
        return f"State({self.id}, {self.kind.value}, g={self.grasp_id}, p={self.placement_id})"


class Action(NamedTuple):
    """One motion between two states (a named tuple: an MDP holds tens of thousands).

    manifolds: the manifold an inside action lies in, as a 1-tuple, or the pair
        (from, to) a between action crosses.
    grasp_id: the grasp held or approached (for a transit: the grasp it goes to).
    from_placement / to_placement: where the object rests before and after (equal unless
        the action slides or transfers it).
    initial_probability: the success probability at construction; the current one is
        `TaskMdp.probability(action)` because re-planning changes it.
    """

    id: int
    kind: ActionKind
    start: int
    goal: int
    manifolds: tuple[Manifold, ...]
    grasp_id: int
    from_placement: int
    to_placement: int
    initial_probability: float

    @property
    def inside(self) -> bool:
        return self.kind.inside

    @property
    def mode(self) -> Foliation:
        return self.kind.mode
