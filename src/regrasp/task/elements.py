"""The vocabulary of the task MDP: foliations and manifolds, states and actions.

Plain immutable records; `regrasp.task.mdp` builds them from an intersection set and
keeps everything that changes (success probabilities) out of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np

__all__ = ["KIND_CODES", "Action", "ActionKind", "Foliation", "Manifold", "State", "StateKind"]


class Foliation(StrEnum):
    """The three foliations of the regrasp problem (the `mode` of a plan segment)."""

    REGRASP = "regrasp"
    SLIDE = "slide"
    TRANSFER = "transfer"


@dataclass(frozen=True, order=True)
class Manifold:
    """One leaf of a foliation: M_regrasp(placement id), M_slide(grasp id) or M_transfer(grasp id)."""

    foliation: Foliation
    co_parameter: int

    def __str__(self) -> str:
        return f"M_{self.foliation.value}({self.co_parameter})"


class StateKind(StrEnum):
    INITIAL = "initial"
    PREGRASP = "pregrasp"
    GRASP = "grasp"
    LIFTED = "lifted"
    FAILURE = "failure"


class ActionKind(StrEnum):
    """The motion an action stands for; the values are FORMATS.md's segment actions."""

    TRANSIT = "transit"
    APPROACH = "approach"
    RELEASE = "release"
    SLIDE = "slide"
    LIFT = "lift"
    TRANSFER = "transfer"

    @property
    def inside(self) -> bool:
        """True for motions inside one manifold (planned by the motion planner, risky)."""
        return self in _INSIDE

    @property
    def mode(self) -> Foliation:
        """The foliation a plan segment of this action lies in (FORMATS.md `mode`)."""
        return _MODE[self]


_INSIDE = frozenset({ActionKind.TRANSIT, ActionKind.SLIDE, ActionKind.TRANSFER})
_MODE = {
    ActionKind.TRANSIT: Foliation.REGRASP, ActionKind.APPROACH: Foliation.REGRASP,
    ActionKind.RELEASE: Foliation.REGRASP, ActionKind.SLIDE: Foliation.SLIDE,
    ActionKind.LIFT: Foliation.TRANSFER, ActionKind.TRANSFER: Foliation.TRANSFER,
}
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
