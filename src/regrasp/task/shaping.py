"""Reward shaping: user preferences added to the task MDP's rewards.

A shaping is any callable ``(action, intersections) -> float`` evaluated once per action
when the MDP is built; its value is added to the action's success reward (negative
values discourage the action). A shaping may also offer ``batch(actions, intersections)``,
the same values for all actions at once (the built-in ones do: a big level has tens of
thousands of actions but few distinct placement pairs). The MTG baseline reads the same values as extra edge
cost, so one preference steers both planners.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import InvalidArgumentError
from ..foliation.records import IntersectionSet
from ..geometry import wrap_angle, yaw_of
from ..foliation.manifolds import ActionKind
from .elements import Action

__all__ = ["CombinedShaping", "LiftTorqueShaping", "RewardShaping", "SlideShaping", "checked_shaping"]


def checked_shaping(value: object, action: Action) -> float:
    """A shaping's value for `action` as a float, or the error naming the action."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not math.isfinite(value):
        raise InvalidArgumentError("shaping", f"must return a finite number (action {action.id}, {action.kind.value})",
                                   value=value)
    return float(value)


@runtime_checkable
class RewardShaping(Protocol):
    """A reward added to an action's success reward (≤ 0 to discourage it).

    Called once per action when the MDP is built, so it may be plain Python.
    """

    def __call__(self, action: Action, intersections: IntersectionSet) -> float: ...


@dataclass(frozen=True, kw_only=True)
class SlideShaping:
    """Discourages slides: −(penalty_per_slide + penalty_per_m·d_xy + penalty_per_rad·|Δyaw|).

    Why a fixed part: with equal success probabilities, "slide to the goal, then lift"
    and "lift, then transfer" differ only in where the step cost falls, and the MDP
    would slide a liftable object merely to defer a step. Sliding risks the object
    (friction, toppling), so the paper slides only to make a better grasp reachable;
    a per-slide penalty of a few steps makes that the preferred choice. The distance
    part prefers short slides, which keep the object near the robot.

    penalty_per_slide: reward units per slide. penalty_per_m: per metre moved in xy.
    penalty_per_rad: per radian of yaw change.
    """

    penalty_per_slide: float = 2.0
    penalty_per_m: float = 1.0
    penalty_per_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("penalty_per_slide", "penalty_per_m", "penalty_per_rad"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InvalidArgumentError(name, "must be a finite number >= 0", value=v)

    def __call__(self, action: Action, intersections: IntersectionSet) -> float:
        if action.kind is not ActionKind.SLIDE:
            return 0.0
        return self._between(intersections, action.from_placement, action.to_placement)

    def _between(self, intersections: IntersectionSet, p: int, p2: int) -> float:
        a = intersections.placements[p]
        b = intersections.placements[p2]
        d = float(np.hypot(*(np.asarray(a)[:2, 3] - np.asarray(b)[:2, 3])))
        dyaw = abs(wrap_angle(yaw_of(np.asarray(a)) - yaw_of(np.asarray(b))))
        return -(self.penalty_per_slide + self.penalty_per_m * d + self.penalty_per_rad * dyaw)

    def batch(self, actions: Sequence[Action], intersections: IntersectionSet) -> np.ndarray:
        """`self(a, intersections)` for every action (K,): once per placement pair slid between."""
        out = np.zeros(len(actions))
        memo: dict[tuple[int, int], float] = {}
        for a in actions:
            if a.kind is ActionKind.SLIDE:
                key = (a.from_placement, a.to_placement)
                v = memo.get(key)
                if v is None:
                    v = memo[key] = self._between(intersections, *key)
                out[a.id] = v
        return out


@dataclass(frozen=True, kw_only=True)
class LiftTorqueShaping:
    """Prefers lifting near the centre of mass: −penalty_at_limit · τ/τ_max on each lift.

    τ is the lift grasp's torque in the intersection set (the planner's estimate) and
    τ_max the gripper's holding limit. Every high-quality grasp holds in principle, but
    one at 95 % of the limit swings with a few millimetres of COM error, and the
    paper's point is to re-grasp near the COM; with equal success probabilities the
    MDP then takes the grasp with the most margin. The default (one reward unit, a
    step's cost, at the limit) never buys a lower torque with an extra slide.
    """

    max_holding_torque: float
    penalty_at_limit: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_holding_torque", "penalty_at_limit"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InvalidArgumentError(name, "must be a finite number >= 0", value=v)
        if self.max_holding_torque == 0:
            raise InvalidArgumentError("max_holding_torque", "must be > 0 (N·m)", value=self.max_holding_torque)

    def __call__(self, action: Action, intersections: IntersectionSet) -> float:
        if action.kind is not ActionKind.LIFT:
            return 0.0
        tau = float(intersections.torques[action.grasp_id])
        return -self.penalty_at_limit * min(tau / self.max_holding_torque, 1.0)

    def batch(self, actions: Sequence[Action], intersections: IntersectionSet) -> np.ndarray:
        """`self(a, intersections)` for every action (K,)."""
        out = np.zeros(len(actions))
        for a in actions:
            if a.kind is ActionKind.LIFT:
                out[a.id] = self(a, intersections)
        return out


@dataclass(frozen=True)
class CombinedShaping:
    """The sum of several shapings."""

    parts: tuple[RewardShaping, ...]

    def __post_init__(self) -> None:
        for k, part in enumerate(self.parts):
            if not callable(part):
                raise InvalidArgumentError(f"parts[{k}]", "must be callable(action, intersections) -> float",
                                           value=part)

    def __call__(self, action: Action, intersections: IntersectionSet) -> float:
        return float(sum(part(action, intersections) for part in self.parts))

    def batch(self, actions: Sequence[Action], intersections: IntersectionSet) -> np.ndarray:
        """`self(a, intersections)` for every action (K,), summed in the same order; a part
        without `batch` is called per action."""
        total = np.zeros(len(actions))
        for part in self.parts:
            values = part.batch(actions, intersections) if callable(getattr(part, "batch", None)) else \
                np.array([checked_shaping(part(a, intersections), a) for a in actions], dtype=float)
            total = total + values
        return total
