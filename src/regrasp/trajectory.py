"""Plans and paths: what the planners hand back, typed and immutable.

`regrasp.io` writes these as `regrasp.plan/1` and `regrasp.path/1` files (FORMATS.md) and
reads them back; a checker can read the same files without any regrasp code. Every
constructor validates, so a `Plan` in memory is always one that could be written.

Equality compares content: names, statuses, stats and waypoints exactly, poses to
`POSE_ATOL` — the file form of a pose is roll-pitch-yaw, which reproduces a rotation
matrix only to rounding, and a plan read back from its file should equal the plan.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Any

import numpy as np

from ._frozen import FrozenMap, freeze_json, readonly
from .errors import InvalidArgumentError
from .foliation.manifolds import ActionKind, Foliation
from .geometry import Transform, readonly_transform

MODES: tuple[str, ...] = tuple(f.value for f in Foliation)
"""The foliations a segment can lie in (the `Foliation` values)."""

ACTIONS: tuple[str, ...] = tuple(k.value for k in ActionKind)
"""The motions a segment can make (FORMATS.md, "Plan"; the `ActionKind` values)."""

SEGMENT_FIELDS: tuple[str, ...] = ("mode", "action", "holding", "object_pose", "grasp", "path", "time_from_start")
"""Keys of a segment in a plan file; any other key is kept in `Segment.extra`."""

POSE_ATOL = 1e-9
"""Absolute tolerance (m, and rotation-matrix entries) to which poses compare equal."""


class PlanStatus(StrEnum):
    """How a task-planning run ended; only `solved` plans reach the goal."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    TIMEOUT = "timeout"


class PathStatus(StrEnum):
    """How a single motion query ended."""

    SOLVED = "solved"
    TIMEOUT = "timeout"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"


def _set(obj: object, name: str, value: Any) -> None:
    """Normalise a field of a frozen dataclass during `__post_init__`."""
    object.__setattr__(obj, name, value)


def _status(enum: type[Enum], value: Any) -> Any:
    try:
        return enum(value)
    except ValueError:
        allowed = ", ".join(m.value for m in enum)
        raise InvalidArgumentError("status", f"must be one of {allowed}", value=value) from None


def _numbers(value: Any, name: str, what: str) -> np.ndarray:
    """A read-only float64 copy of an array of real numbers (not bools, not strings)."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        raise InvalidArgumentError(name, f"must be {what}", value=value)
    return readonly(raw)


def _waypoints(path: Any, name: str, *, width: int | None = None, min_rows: int = 0) -> np.ndarray:
    """A read-only (N, n_joints) float64 array of finite values."""
    arr = _numbers(path, name, "an (N, n_joints) array of numbers")
    if arr.ndim != 2 or (width is not None and arr.shape[1] != width) or arr.shape[0] < min_rows:
        cols = "n_joints" if width is None else str(width)
        raise InvalidArgumentError(name, f"must have shape (N >= {min_rows}, {cols})", value=arr.shape)
    if arr.shape[1] == 0 or not np.isfinite(arr).all():
        raise InvalidArgumentError(name, "must hold finite values over at least one joint", value=path)
    return arr


def _pose(value: Any, name: str) -> Transform | None:
    return None if value is None else readonly_transform(value, name)


def _joint_names(names: Any) -> tuple[str, ...]:
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise InvalidArgumentError("joint_names", "must be a sequence of joint names", value=names)
    out = tuple(names)
    if not out or not all(isinstance(n, str) and n for n in out) or len(set(out)) != len(out):
        raise InvalidArgumentError("joint_names", "must be non-empty, unique, non-empty strings", value=names)
    return out


def _reason(reason: Any, required: bool) -> str | None:
    if reason is not None and not isinstance(reason, str):
        raise InvalidArgumentError("reason", "must be a string or None", value=reason)
    if required and not reason:
        raise InvalidArgumentError("reason", "is required for this status: say why")
    return reason


def _times(value: Any, n: int) -> np.ndarray | None:
    """A read-only (n,) array of finite, non-negative, non-decreasing times (s), or None."""
    if value is None:
        return None
    arr = _numbers(value, "time_from_start", "a list of times (s), one per waypoint")
    if arr.shape != (n,) or not np.isfinite(arr).all() or (n and arr[0] < 0):
        raise InvalidArgumentError("time_from_start", f"must be {n} finite non-negative times, one per waypoint",
                                   value=arr.shape)
    if np.any(np.diff(arr) < 0):
        k = int(np.flatnonzero(np.diff(arr) < 0)[0])
        raise InvalidArgumentError("time_from_start", f"must not decrease (waypoint {k + 1}: {arr[k + 1]:.6g} s "
                                   f"after {arr[k]:.6g} s)")
    return arr


def _same_times(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return bool(np.array_equal(a, b))


def _same_pose(a: Transform | None, b: Transform | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return bool(np.allclose(a, b, rtol=0.0, atol=POSE_ATOL))


@dataclass(frozen=True, kw_only=True, eq=False)
class Segment:
    """One motion of a plan, in one mode, making one action.

    `path` is (N >= 1, n_joints) over the plan's joint names. `grasp` is the grasp frame
    in the object frame, required while `holding` (the object then moves with the
    hand); `object_pose` is the object's world pose, required while not holding (the
    object then stays there). `time_from_start` (s, one per waypoint, non-decreasing) is
    set when the plan has been timed (`regrasp.timing`). `extra` keeps fields a later
    format version adds. `mode` and `action` may be given as their strings; they are kept
    as the `Foliation` and `ActionKind` members (which compare and write as the strings).
    """

    mode: Foliation
    action: ActionKind
    holding: bool
    path: np.ndarray
    object_pose: Transform | None = None
    grasp: Transform | None = None
    time_from_start: np.ndarray | None = None
    extra: Mapping[str, Any] = field(default_factory=FrozenMap)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InvalidArgumentError("mode", f"must be one of {', '.join(MODES)}", value=self.mode)
        if self.action not in ACTIONS:
            raise InvalidArgumentError("action", f"must be one of {', '.join(ACTIONS)}", value=self.action)
        _set(self, "mode", Foliation(self.mode))
        _set(self, "action", ActionKind(self.action))
        if not isinstance(self.holding, (bool, np.bool_)):
            raise InvalidArgumentError("holding", "must be a bool", value=self.holding)
        _set(self, "holding", bool(self.holding))
        _set(self, "path", _waypoints(self.path, "path", min_rows=1))
        _set(self, "object_pose", _pose(self.object_pose, "object_pose"))
        _set(self, "grasp", _pose(self.grasp, "grasp"))
        _set(self, "time_from_start", _times(self.time_from_start, len(self.path)))
        if self.holding and self.grasp is None:
            raise InvalidArgumentError("grasp", "is required while holding: the object moves with the hand")
        if not self.holding and self.object_pose is None:
            raise InvalidArgumentError("object_pose", "is required while not holding: the object stays there")
        if not isinstance(self.extra, Mapping):
            raise InvalidArgumentError("extra", "must be a mapping", value=self.extra)
        clash = sorted(set(self.extra) & set(SEGMENT_FIELDS))
        if clash:
            raise InvalidArgumentError("extra", "must not repeat a segment field", value=clash)
        _set(self, "extra", freeze_json(self.extra, "extra"))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Segment):
            return NotImplemented
        return (
            (self.mode, self.action, self.holding) == (other.mode, other.action, other.holding)
            and np.array_equal(self.path, other.path)
            and _same_pose(self.object_pose, other.object_pose)
            and _same_pose(self.grasp, other.grasp)
            and _same_times(self.time_from_start, other.time_from_start)
            and self.extra == other.extra
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, kw_only=True, eq=False)
class Plan:
    """A task planner's answer for one scene: a `regrasp.plan/1` document.

    `joint_names` are the scene's planning joints, in order; every segment's path is over
    them. `reason` says why a plan is `infeasible` (required then). `stats` is free-form
    JSON data (`planning_time_s`, `com_estimate`, `mass`, ...), stored frozen.
    """

    scene: str
    status: PlanStatus
    joint_names: tuple[str, ...]
    segments: tuple[Segment, ...] = ()
    stats: Mapping[str, Any] = field(default_factory=FrozenMap)
    reason: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.scene, str) or not self.scene:
            raise InvalidArgumentError("scene", "must be the scene's name", value=self.scene)
        _set(self, "status", _status(PlanStatus, self.status))
        names = _joint_names(self.joint_names)
        _set(self, "joint_names", names)
        segments = tuple(self.segments)
        for i, seg in enumerate(segments):
            if not isinstance(seg, Segment):
                raise InvalidArgumentError(f"segments[{i}]", "must be a Segment", value=seg)
            if seg.path.shape[1] != len(names):
                raise InvalidArgumentError(f"segments[{i}].path", f"must have {len(names)} columns "
                                           "(one per joint name)", value=seg.path.shape)
        if self.status is PlanStatus.SOLVED and not segments:
            raise InvalidArgumentError("segments", "a solved plan has at least one segment")
        _check_times_continue(segments)
        _set(self, "segments", segments)
        _set(self, "stats", _stats(self.stats))
        _set(self, "reason", _reason(self.reason, self.status is PlanStatus.INFEASIBLE))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Plan):
            return NotImplemented
        return (
            (self.scene, self.status, self.joint_names, self.reason)
            == (other.scene, other.status, other.joint_names, other.reason)
            and self.segments == other.segments
            and self.stats == other.stats
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, kw_only=True, eq=False)
class PathResult:
    """A motion planner's answer to one query: a `regrasp.path/1` document.

    `path` is (N, n_joints) over `joint_names`; it may be empty unless `solved`.
    `reason` says why a start or goal is invalid (required then).
    """

    name: str
    status: PathStatus
    joint_names: tuple[str, ...]
    path: np.ndarray
    stats: Mapping[str, Any] = field(default_factory=FrozenMap)
    reason: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidArgumentError("name", "must be the query's name", value=self.name)
        status = _status(PathStatus, self.status)
        _set(self, "status", status)
        names = _joint_names(self.joint_names)
        _set(self, "joint_names", names)
        path = np.empty((0, len(names))) if _is_empty(self.path) else self.path
        min_rows = 1 if status is PathStatus.SOLVED else 0
        _set(self, "path", _waypoints(path, "path", width=len(names), min_rows=min_rows))
        _set(self, "stats", _stats(self.stats))
        needs_reason = status in (PathStatus.INVALID_START, PathStatus.INVALID_GOAL)
        _set(self, "reason", _reason(self.reason, needs_reason))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PathResult):
            return NotImplemented
        return (
            (self.name, self.status, self.joint_names, self.reason)
            == (other.name, other.status, other.joint_names, other.reason)
            and np.array_equal(self.path, other.path)
            and self.stats == other.stats
        )

    __hash__ = None  # type: ignore[assignment]


def _check_times_continue(segments: Sequence[Segment]) -> None:
    """Timed segments' clocks continue: none starts before the previous timed one ended."""
    last: float | None = None
    for i, seg in enumerate(segments):
        if seg.time_from_start is None:
            continue
        if last is not None and seg.time_from_start[0] < last:
            raise InvalidArgumentError(f"segments[{i}].time_from_start", f"starts at {seg.time_from_start[0]:.6g} s, "
                                       f"before the previous segment ended ({last:.6g} s)")
        last = float(seg.time_from_start[-1])


def _is_empty(path: Any) -> bool:
    """True for `[]` or a zero-size array: an unsolved query may have no waypoints at all."""
    return isinstance(path, (list, tuple, np.ndarray)) and len(path) == 0


def _stats(stats: Any) -> Mapping[str, Any]:
    if not isinstance(stats, Mapping):
        raise InvalidArgumentError("stats", "must be a mapping", value=stats)
    return freeze_json(stats, "stats")
