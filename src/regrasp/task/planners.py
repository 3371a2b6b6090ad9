"""One interface for both task planners, so the task ⇄ motion loop can swap them.

`make_task_planner(..., planner="mdp")` gives the paper's MDP planner
(`regrasp.task.replanning.TaskPlanner`), ``planner="mtg"`` the mode-transition-graph
baseline (`regrasp.task.mtg.MtgPlanner`). Both answer `next_sequence()` with a
`TaskSequence` and learn from `report(action, solved)`.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Protocol, runtime_checkable

import numpy as np

from ..deadline import Deadline
from ..errors import InvalidArgumentError
from ..foliation.records import IntersectionSet
from .elements import Action
from .mdp import MdpSettings, TaskMdp
from .mtg import MtgPlanner, MtgSettings
from .replanning import SimilarityRule, TaskPlanner
from .sequence import PlannerStats, TaskSequence
from .value_iteration import ValueIterationSettings

__all__ = ["PlannerKind", "SequencePlanner", "make_task_planner"]


class PlannerKind(StrEnum):
    MDP = "mdp"
    MTG = "mtg"


@runtime_checkable
class SequencePlanner(Protocol):
    """What the task ⇄ motion loop needs from a task planner."""

    name: str

    @property
    def mdp(self) -> TaskMdp: ...

    @property
    def stats(self) -> PlannerStats: ...

    @property
    def replans(self) -> int: ...

    def next_sequence(self) -> TaskSequence: ...

    def report(self, action: Action | int, solved: bool, *, impossible: bool = False) -> object: ...


def make_task_planner(intersections: IntersectionSet, q_init: np.ndarray, *, planner: str = "mdp",
                      mdp_settings: MdpSettings | None = None,
                      value_iteration_settings: ValueIterationSettings | None = None,
                      similarity: SimilarityRule | None = None, mtg: MtgSettings | None = None,
                      fallback: bool | None = None, deadline: Deadline | None = None) -> SequencePlanner:
    """A task planner by name: ``"mdp"`` (the paper's) or ``"mtg"`` (Kingston et al.'s baseline).

    Settings that do not apply to the chosen planner are refused, not ignored.
    fallback: the MDP planner's loop fallback (default True; see `TaskPlanner`).
    deadline: the MDP build stops at it (`DeadlineExceeded`).
    """
    try:
        kind = PlannerKind(planner)
    except ValueError:
        raise InvalidArgumentError("planner", f"must be one of {', '.join(k.value for k in PlannerKind)}",
                                   value=planner) from None
    if kind is PlannerKind.MDP:
        if mtg is not None:
            raise InvalidArgumentError("mtg", "applies only to planner='mtg'")
        return TaskPlanner(intersections, q_init, mdp_settings=mdp_settings,
                           value_iteration_settings=value_iteration_settings, similarity=similarity,
                           fallback=True if fallback is None else fallback, deadline=deadline)
    if value_iteration_settings is not None or similarity is not None or fallback is not None:
        raise InvalidArgumentError("value_iteration_settings/similarity/fallback", "apply only to planner='mdp'")
    return MtgPlanner(intersections, q_init, settings=mtg, mdp_settings=mdp_settings, deadline=deadline)
