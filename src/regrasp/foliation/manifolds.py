"""The foliation model: the three foliations, their manifolds, and the motions between them.

A foliation is a family of manifolds indexed by a co-parameter (the paper's Fig. 2):

- F_regrasp: one manifold per placement. The object rests at the placement and is an
  obstacle; the robot moves freely with the gripper open (`Situation.FREE`).
- F_slide: one manifold per grasp. The object is held in the grasp and slides on the
  table: its height, roll and pitch stay fixed (`ConstraintKind.SLIDE`), contact with the
  table is intended (`Situation.HOLDING_ON_TABLE`).
- F_transfer: one manifold per high-quality grasp. The object is held upright off the
  table (`ConstraintKind.UPRIGHT`, `Situation.HOLDING_LIFTED`). Low-quality grasps have
  none: lifted by them the object would swing.

This is the one vocabulary of the task MDP (`regrasp.task`), the motion queries the
planner makes on each manifold, the plan's segments (`regrasp.trajectory`) and the
checker (`regrasp.check`). The enum values are the strings of the plan file (FORMATS.md,
"Plan": a segment's `mode` and `action`), so a member is written and read as that string.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

from .constraints import ConstraintKind

if TYPE_CHECKING:
    from ..collision import Situation

__all__ = ["ActionKind", "Foliation", "Manifold"]


class Foliation(StrEnum):
    """The three foliations of the regrasp problem (a plan segment's `mode`)."""

    REGRASP = "regrasp"
    SLIDE = "slide"
    TRANSFER = "transfer"

    @property
    def holding(self) -> bool:
        """Whether the object moves with the gripper on this foliation's manifolds."""
        return self is not Foliation.REGRASP

    @property
    def constraint_kind(self) -> ConstraintKind:
        """The built-in constraint a motion on one of its manifolds keeps."""
        return _CONSTRAINT[self]

    @property
    def situation(self) -> Situation:
        """The contacts a motion on one of its manifolds is allowed."""
        # imported here: the collision module's compiled core imports the plan's types,
        # which are written in this vocabulary
        from ..collision import Situation  # noqa: PLC0415

        return Situation(_SITUATION[self])


_CONSTRAINT = {Foliation.REGRASP: ConstraintKind.NONE, Foliation.SLIDE: ConstraintKind.SLIDE,
               Foliation.TRANSFER: ConstraintKind.UPRIGHT}
_SITUATION = {Foliation.REGRASP: "free", Foliation.SLIDE: "holding_on_table", Foliation.TRANSFER: "holding_lifted"}
"""`Situation` values (`regrasp.collision`)."""


@dataclass(frozen=True, order=True)
class Manifold:
    """One leaf of a foliation: M_regrasp(placement id), M_slide(grasp id) or M_transfer(grasp id).

    The co-parameter is an id into the `IntersectionSet` the manifold was named from; an
    immutable, hashable value (an MDP holds tens of thousands of them).
    """

    foliation: Foliation
    co_parameter: int

    def __str__(self) -> str:
        return f"M_{self.foliation.value}({self.co_parameter})"


class ActionKind(StrEnum):
    """The motion a plan segment makes (its `action`); the task MDP's actions are all of
    them but `PLACE`, which the planner appends after the last transfer (a lift reversed)."""

    TRANSIT = "transit"
    APPROACH = "approach"
    RELEASE = "release"
    SLIDE = "slide"
    LIFT = "lift"
    TRANSFER = "transfer"
    PLACE = "place"

    @property
    def inside(self) -> bool:
        """True for motions inside one manifold (planned by the motion planner, risky)."""
        return self in _INSIDE

    @property
    def mode(self) -> Foliation:
        """The foliation a plan segment of this action lies in (FORMATS.md `mode`)."""
        return _MODE[self]

    @property
    def holding(self) -> bool:
        """A segment of this action holds the object (FORMATS.md `holding`)."""
        return self.mode.holding

    @property
    def off_table(self) -> bool:
        """The held object is off the table during (part of) a segment of this action."""
        return self.mode is Foliation.TRANSFER


_INSIDE = frozenset({ActionKind.TRANSIT, ActionKind.SLIDE, ActionKind.TRANSFER})
_MODE = {
    ActionKind.TRANSIT: Foliation.REGRASP, ActionKind.APPROACH: Foliation.REGRASP,
    ActionKind.RELEASE: Foliation.REGRASP, ActionKind.SLIDE: Foliation.SLIDE,
    ActionKind.LIFT: Foliation.TRANSFER, ActionKind.TRANSFER: Foliation.TRANSFER,
    ActionKind.PLACE: Foliation.TRANSFER,
}
