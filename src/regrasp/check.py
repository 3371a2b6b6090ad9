"""Verify a plan against its scene, independently of the planner that made it.

`check_plan(scene_spec, plan)` tests every property FORMATS.md ("Plan") promises for a
solved plan and returns a typed `CheckReport`: a list of `Violation`s, each with a stable
`code`, the segment and waypoint where it shows and a message that says what was found
and what was allowed. A planner's own bookkeeping is never trusted: object poses come
from forward kinematics (Pinocchio), collisions from a fresh `CollisionChecker` per
situation plus Coal's signed distance for the object against the table, grasp quality
from FORMATS' torque formula.

Violation codes (stable; a test or a CI gate may match on them):

==========================  ==============================================================
``joint_names``             joint names differ from the scene's planning joints (nothing
                            else is checked then: the columns mean something else)
``missing_reason``          an infeasible plan does not say why
``mode_action``             the action does not belong to the mode, or `holding` is wrong
``missing_grasp``           an approach or release without a grasp
``sequence``                a segment cannot follow the previous one (e.g. a holding
                            segment without an approach, a release in the air)
``first_waypoint``          the first waypoint is not the scene's `q_init` (1e-4)
``continuity``              a segment does not start where the previous one ended (1e-4)
``step_size``               consecutive waypoints more than 0.05 apart in some joint
``joint_limits``            a waypoint outside the joint limits (continuous joints ±π)
``collision``               a waypoint, or the motion between two, collides (robot with
                            itself, the table or obstacles; robot with the object outside
                            the allowed finger contacts; object with obstacles)
``table_contact``           the object penetrates the table more than 3 mm where contact is
                            allowed, or touches it where contact is forbidden
``grasp_width``             the object is wider, across the grasp, than the gripper opens
``grasp_not_reached``       an approach does not end (a release does not start) with the
                            grasp frame at the grasp (5 mm, 2°)
``grasp_mismatch``          the grasp changes from approach to holding to release
``object_pose_mismatch``    the object is not where the previous segment left it (5 mm, 2°)
``slide_height``            a slide changes the object's height (2 mm)
``slide_tilt``              a slide changes the object's roll or pitch (1°)
``slide_unsupported``       at a slide waypoint the object's centre of mass is not over the
                            table top, so the table no longer carries it (the true centre of
                            mass from the parts; `stats.com_estimate` for a scene without
                            parts)
``lift_tilt``               a lift, transfer or place changes the object's roll or pitch (1°)
``lift_not_vertical``       a lift does not go straight up (gross deviation: 1 cm sideways
                            or downward motion)
``place_not_vertical``      a place does not go straight down (same)
``released_off_table``      a released object does not rest on the table top (3 mm, 2°)
``com_not_over_table``      a released object's true centre of mass is not over the table
``missing_com_estimate``    a grasp leaves the table and `stats.com_estimate` is missing
``missing_mass``            a grasp leaves the table and `stats.mass` is missing
``low_quality_grasp``       a grasp used off the table carries more than
                            `gripper.max_holding_torque` for the predicted centre of mass
``goal_not_reached``        the last segment does not leave the object at the goal
                            (1 cm, 3° in yaw)
``time_from_start``         a timed segment starts before the previous one ended, or
                            moves a waypoint in zero time
``velocity_limit``          a timed segment's mean velocity between two waypoints exceeds
                            a joint's velocity limit (`regrasp.timing.TimingLimits`)
``acceleration_limit``      consecutive mean velocities of a timed segment (at rest before
                            and after it) differ by more than the acceleration limit allows
==========================  ==============================================================

`Info` records (not violations): ``true_torque`` — the torque each off-table grasp really
carries about its closing axis with the true centre of mass (how perception error shows),
``true_torque_over_limit`` when that exceeds the limit, ``not_checked`` when only the
structure of the plan could be checked, ``observed_jump`` — the object is not where the
previous segment left it, at the first waypoint of a release that the plan's
`stats.observed_jumps` lists: a camera saw it there (a slip in the hand or on the table)
and the loop planned again from where it was seen (`regrasp.execution`). That jump's
``object_pose_mismatch`` and ``grasp_not_reached`` at waypoint 0 are explained, not
violations; a jump the plan does not list, or one listed on a segment that is not a
release, still is one.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import coal
import numpy as np

from .collision import CollisionChecker, Situation, coal_shape
from .errors import InvalidArgumentError, RobotModelError, SceneError
from .foliation.constraints import object_pose, object_width_along
from .foliation.manifolds import ActionKind
from .geometry import Transform, invert, rotation_angle, wrap_angle, yaw_of
from .grasps import holding_torques, is_high_quality
from .io import load_scene, parse_plan, parse_scene, read_executed_plan
from .perception import true_center_of_mass
from .robots import RobotModel, load_robot
from .scene import Scene
from .specs import SceneSpec, TableSpec
from .trajectory import Plan, PlanStatus, Segment

__all__ = [
    "CheckReport", "Info", "SegmentSummary", "Violation", "check_files", "check_plan",
    "VIOLATION_CODES", "INFO_CODES",
]

# ----------------------------------------------------------------------------- tolerances

Q_MATCH_TOL = 1e-4
"""Largest joint difference (rad or m) between waypoints that must coincide: the first
waypoint and `q_init`, a segment's start and the previous segment's end."""
MAX_JOINT_STEP = 0.05
"""Largest change of any joint between consecutive waypoints (rad or m), a plain difference."""
STEP_SLACK = 1e-9
"""Rounding allowance (rad or m) on `MAX_JOINT_STEP` and on the joint limits."""
POSE_TOL_M = 0.005
"""How far (m) the object may be from where the previous segment left it."""
POSE_TOL_RAD = math.radians(2.0)
"""How far (rad) the object's orientation may be from where the previous segment left it."""
TABLE_PENETRATION_TOL_M = 0.003
TABLE_TOUCH_TOL_M = 2e-4  # a held object closer than this to the table top touches it

"""Deepest penetration (m) of the object into the table where contact is allowed."""
SLIDE_HEIGHT_TOL_M = 0.002
"""Largest change (m) of the object's height during a slide."""
TILT_TOL_RAD = math.radians(1.0)
"""Largest change (rad) of the object's roll and pitch in a slide, lift, transfer or place."""
REST_GAP_TOL_M = 0.003
"""Largest gap (m) between a released object's lowest point and the table top."""
REST_TILT_TOL_RAD = math.radians(2.0)
"""Largest tilt (rad) of a released object's z axis from the vertical."""
GOAL_TOL_M = 0.01
"""Largest distance (m) of the object's final position from the goal."""
GOAL_YAW_TOL_RAD = math.radians(3.0)
"""Largest difference (rad) of the object's final yaw from the goal's."""
VERTICAL_DRIFT_TOL_M = 0.01
"""Sideways motion (m) of the object in a lift or place that counts as a gross deviation."""
VERTICAL_BACKTRACK_TOL_M = 0.001
"""Motion (m) against the direction of a lift (down) or place (up) that counts as one."""
TORQUE_SLACK_NM = 1e-9
"""Rounding allowance (N·m) on the holding-torque limit."""
CONTACT_EDGE_STEP = 0.005
"""Joint step (rad or m) at which an edge leaving or reaching allowed table contact (the
first edge of a lift, the last of a place) is sampled for penetration."""
MAX_CHECKED_EDGE = 1.0
"""Edges with a larger joint change (rad or m) are not collision-checked: they already
violate `step_size` many times over, and sweeping them tells nothing more."""

VIOLATION_CODES: tuple[str, ...] = (
    "joint_names", "missing_reason", "mode_action", "missing_grasp", "sequence",
    "first_waypoint", "continuity", "step_size", "joint_limits", "collision", "table_contact",
    "grasp_width", "grasp_not_reached", "grasp_mismatch", "object_pose_mismatch", "slide_height",
    "slide_tilt", "slide_unsupported", "lift_tilt", "lift_not_vertical", "place_not_vertical", "released_off_table",
    "com_not_over_table", "missing_com_estimate", "missing_mass", "low_quality_grasp", "goal_not_reached",
    "time_from_start", "velocity_limit", "acceleration_limit",
)
"""Every code a `Violation` can carry (see the module docstring)."""

INFO_CODES: tuple[str, ...] = ("not_checked", "true_torque", "true_torque_over_limit", "scene_name", "observed_jump")
"""Every code an `Info` can carry. ``scene_name``: the plan names another scene (a plan
made from a camera's observation of a scene names the observed file; its geometry is
what is checked, against this scene)."""

JUMP_CODES = frozenset({"object_pose_mismatch", "grasp_not_reached"})
"""The violations an observed jump explains, at waypoint 0 of the release a look moved."""

ACTION_MODE: Mapping[str, tuple[str, bool]] = {k.value: (k.mode.value, k.holding) for k in ActionKind}
"""The mode and `holding` value each action belongs to (FORMATS.md, "Plan")."""

OFF_TABLE_ACTIONS = frozenset(k for k in ActionKind if k.off_table)
ON_TABLE_HOLDING = frozenset({ActionKind.APPROACH, ActionKind.SLIDE, ActionKind.PLACE})
"""Segments after which the object rests on the table, held or not, so it may be released."""

_Z = np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------- report types


@dataclass(frozen=True, kw_only=True)
class Violation:
    """One broken promise of the plan.

    `segment_index` / `waypoint_index` say where it first shows (None: the plan as a
    whole, or the segment as a whole); `count` how many waypoints or edges of that
    segment show it (the first one is described in `message`).
    """

    code: str
    segment_index: int | None
    waypoint_index: int | None
    message: str
    count: int = 1

    def __str__(self) -> str:
        where = _where(self.segment_index, self.waypoint_index)
        more = f" [{self.count} in this segment]" if self.count > 1 else ""
        return f"{self.code}{where}: {self.message}{more}"


@dataclass(frozen=True, kw_only=True)
class Info:
    """A fact worth reporting that is not a violation; `value` its number, if any (N·m for torques)."""

    code: str
    segment_index: int | None
    message: str
    value: float | None = None

    def __str__(self) -> str:
        return f"{self.code}{_where(self.segment_index, None)}: {self.message}"


@dataclass(frozen=True, kw_only=True, eq=False)
class SegmentSummary:
    """What one segment does, as the checker sees it.

    `object_start` / `object_end` are the object's world poses at its first and last
    waypoint (from FK while holding). `torque_estimate_nm` / `torque_true_nm` are the
    holding torques of an off-table grasp for the predicted and the true centre of mass
    (None when the segment is on the table or they could not be computed). For a slide,
    `travel_xy_m` is the length of the object frame origin's path in the table plane,
    `start_to_end_xy_m` the straight distance between its ends, and `unsupported_waypoints`
    the waypoints where the centre of mass is not over the table top (None otherwise).
    """

    index: int
    mode: str
    action: str
    holding: bool
    n_waypoints: int
    object_start: Transform
    object_end: Transform
    n_violations: int = 0
    torque_estimate_nm: float | None = None
    torque_true_nm: float | None = None
    travel_xy_m: float | None = None
    start_to_end_xy_m: float | None = None
    unsupported_waypoints: int | None = None

    def format(self) -> str:
        """One line: the action, its waypoints, where the object goes and what went wrong."""
        a, b = self.object_start[:3, 3], self.object_end[:3, 3]
        text = (f"[{self.index}] {self.mode}/{self.action} holding={str(self.holding).lower()} "
                f"{self.n_waypoints} waypoints, object ({a[0]:.3f}, {a[1]:.3f}, {a[2]:.3f}) -> "
                f"({b[0]:.3f}, {b[1]:.3f}, {b[2]:.3f})")
        if self.travel_xy_m is not None and self.start_to_end_xy_m is not None:
            text += f", travel {self.travel_xy_m:.3f} m for {self.start_to_end_xy_m:.3f} m start to end"
        if self.unsupported_waypoints:
            text += f", {self.unsupported_waypoints} waypoint(s) with the centre of mass off the table"
        if self.torque_estimate_nm is not None:
            text += f", torque {self.torque_estimate_nm:.4f} N·m predicted"
        if self.torque_true_nm is not None:
            text += f", {self.torque_true_nm:.4f} N·m true"
        return text + (f", {self.n_violations} violation(s)" if self.n_violations else "")


@dataclass(frozen=True, kw_only=True, eq=False)
class CheckReport:
    """The verdict on one plan: violations (empty when `ok`), infos and per-segment summaries.

    `checked` is False when only the structure could be checked (status not `solved`,
    or joint names that do not match the scene).
    """

    scene: str
    status: PlanStatus
    checked: bool
    violations: tuple[Violation, ...] = ()
    infos: tuple[Info, ...] = ()
    segments: tuple[SegmentSummary, ...] = ()
    observed_jumps: tuple[int, ...] = ()
    """Segments where the object jumped because a look saw it elsewhere and the plan says so
    (`stats.observed_jumps`): reported as ``observed_jump`` infos, not as violations."""

    @property
    def ok(self) -> bool:
        """True when the plan breaks no promise that was checked."""
        return not self.violations

    @property
    def codes(self) -> frozenset[str]:
        """The distinct violation codes."""
        return frozenset(v.code for v in self.violations)

    def by_code(self, code: str) -> tuple[Violation, ...]:
        """The violations with one code, in plan order."""
        return tuple(v for v in self.violations if v.code == code)

    def format(self) -> str:
        """A human-readable report: verdict, segments, violations, infos."""
        verdict = "OK" if self.ok else f"{len(self.violations)} violation(s)"
        if self.observed_jumps:
            verdict += (f" ({len(self.observed_jumps)} observed jump(s) at segment(s) "
                        f"{', '.join(map(str, self.observed_jumps))}, allowed)")
        lines = [f"plan for scene {self.scene!r} ({self.status.value}): {verdict}"]
        if self.segments:
            lines.append("segments:")
            lines += [f"  {s.format()}" for s in self.segments]
        if self.violations:
            lines.append("violations:")
            lines += [f"  {v}" for v in self.violations]
        if self.infos:
            lines.append("infos:")
            lines += [f"  {i}" for i in self.infos]
        return "\n".join(lines)


def _where(segment: int | None, waypoint: int | None) -> str:
    if segment is None:
        return ""
    return f" [segment {segment}" + ("" if waypoint is None else f", waypoint {waypoint}") + "]"


# ----------------------------------------------------------------------------- entry points


def check_plan(scene_spec: SceneSpec | Mapping[str, Any], plan: Plan | Mapping[str, Any], *,
               true_com: bool = True, robot: RobotModel | None = None) -> CheckReport:
    """Every property FORMATS.md promises for `plan` in `scene_spec`, as a `CheckReport`.

    Either argument may be a parsed document (a dict): it is validated first. `robot`
    reuses an already built model of `scene_spec.robot` (building one takes a fraction of
    a second). With `true_com`, each off-table grasp's torque under the true centre of
    mass is reported as `Info`. Malformed input raises `SceneError` naming the field.
    """
    spec = _require_poses(_as_scene(scene_spec))
    plan = _as_plan(plan)
    _validate_stats(plan)
    report = _Report()
    _check_header(spec, plan, report)
    model = _load_robot(spec) if robot is None else _matching_robot(robot, spec)
    if plan.joint_names != model.planning_joints:
        report.add("joint_names", None, None, f"joint_names {list(plan.joint_names)} differ from the scene's "
                   f"planning joints {list(model.planning_joints)} (same names, same order)")
        report.info("not_checked", None, "joint names differ from the scene's: no waypoint was checked")
        return report.build(spec, plan, checked=False)
    if plan.status is not PlanStatus.SOLVED:
        _check_unsolved(plan, report)
        return report.build(spec, plan, checked=False)
    summaries = _PlanChecker(spec, plan, model, report, true_com=true_com).run()
    return report.build(spec, plan, checked=True, segments=summaries)


def check_files(scene_path: str | Path, plan_path: str | Path, *, true_com: bool = True) -> CheckReport:
    """`check_plan` on a scene file and a plan file, or a run report's executed plan
    (both validated at entry)."""
    return check_plan(load_scene(scene_path), read_executed_plan(plan_path), true_com=true_com)


def _as_scene(value: SceneSpec | Mapping[str, Any]) -> SceneSpec:
    if isinstance(value, SceneSpec):
        return value
    if isinstance(value, Mapping):
        return parse_scene(value)
    raise SceneError("/", "expected a scene (a SceneSpec or a regrasp.scene/1 document)",
                     value=type(value).__name__)


def _as_plan(value: Plan | Mapping[str, Any]) -> Plan:
    if isinstance(value, Plan):
        return value
    if isinstance(value, Mapping):
        return parse_plan(value)
    raise SceneError("/", "expected a plan (a Plan or a regrasp.plan/1 document)", value=type(value).__name__)


def _require_poses(spec: SceneSpec) -> SceneSpec:
    """A scene spec built in code may leave out what a scene file must give, and a
    checker needs the truth: a scene with only a camera's observation cannot check."""
    if not spec.object.parts:
        raise SceneError("/object/parts", "checking a plan needs the object's true parts, and this scene gives only "
                         "an observation", allowed="the full scene the observation was taken of")
    for name in ("start", "goal"):
        if getattr(spec.object, name) is None:
            raise SceneError(f"/object/{name}", "missing required field", allowed="the object's resting pose")
    return spec


def _load_robot(spec: SceneSpec) -> RobotModel:
    """The scene's robot; a model that cannot be built is a bad `/robot` field."""
    try:
        return load_robot(spec.robot)
    except RobotModelError as exc:
        raise SceneError("/robot", str(exc), source=None if spec.source is None else str(spec.source)) from None


def _matching_robot(robot: RobotModel, spec: SceneSpec) -> RobotModel:
    """A caller's prebuilt model, refused when it cannot be this scene's: its `q_init`
    would silently be another scene's."""
    joints = spec.robot.planning_joints or robot.planning_joints
    q_init = {j: v for j, v in (spec.robot.q_init or {}).items() if j in robot.planning_joints}
    mismatch = tuple(joints) != robot.planning_joints or any(
        abs(robot.q_default[robot.planning_joints.index(j)] - v) > 1e-12 for j, v in q_init.items())
    if mismatch or robot.name != spec.robot.name:
        raise InvalidArgumentError("robot", f"was not built from scene {spec.name!r}'s robot (name, planning "
                                   "joints and q_init must match); leave it out to build the right one")
    return robot


def _check_header(spec: SceneSpec, plan: Plan, report: _Report) -> None:
    if plan.scene != spec.name:
        report.info("scene_name", None, f"the plan names scene {plan.scene!r}; checked against {spec.name!r}")


def _check_unsolved(plan: Plan, report: _Report) -> None:
    """An unsolved plan promises only its structure: a reason when it is infeasible."""
    if plan.status is PlanStatus.INFEASIBLE and not plan.reason:
        report.add("missing_reason", None, None, "an infeasible plan must say why in `reason`")
    why = f" (reason: {plan.reason})" if plan.reason else ""
    report.info("not_checked", None, f"status is {plan.status.value}{why}: only the structure was checked")


# ----------------------------------------------------------------------------- collecting


@dataclass
class _Report:
    """Findings as they are made; one `Violation` per (segment, code), counting repeats."""

    violations: list[Violation] = field(default_factory=list)
    infos: list[Info] = field(default_factory=list)
    jumps: list[int] = field(default_factory=list)
    _index: dict[tuple[str, int | None], int] = field(default_factory=dict)

    def add(self, code: str, segment: int | None, waypoint: int | None, message: str) -> None:
        key = (code, segment)
        if segment is not None and key in self._index:
            k = self._index[key]
            self.violations[k] = replace(self.violations[k], count=self.violations[k].count + 1)
            return
        self._index[key] = len(self.violations)
        self.violations.append(Violation(code=code, segment_index=segment, waypoint_index=waypoint, message=message))

    def info(self, code: str, segment: int | None, message: str, value: float | None = None) -> None:
        self.infos.append(Info(code=code, segment_index=segment, message=message, value=value))

    def count(self, segment: int) -> int:
        return sum(1 for v in self.violations if v.segment_index == segment)

    def build(self, spec: SceneSpec, plan: Plan, *, checked: bool,
              segments: Sequence[SegmentSummary] = ()) -> CheckReport:
        summaries = tuple(replace(s, n_violations=self.count(s.index)) for s in segments)
        ordered = sorted(self.violations, key=lambda v: (-1 if v.segment_index is None else v.segment_index,
                                                         VIOLATION_CODES.index(v.code)))
        return CheckReport(scene=spec.name, status=plan.status, checked=checked, violations=tuple(ordered),
                           infos=tuple(self.infos), segments=summaries, observed_jumps=tuple(self.jumps))


# ----------------------------------------------------------------------------- pose helpers


def _pose_error(a: Transform, b: Transform) -> tuple[float, float]:
    """(distance m, rotation angle rad) between two poses."""
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), rotation_angle(a[:3, :3].T @ b[:3, :3])


def _tilt_between(reference: Transform, pose: Transform) -> float:
    """Change (rad) of roll and pitch from `reference` to `pose`, blind to yaw: the angle
    the world's up axis, fixed in the object at `reference`, has turned away from up."""
    up_in_object = reference[:3, :3].T @ _Z
    w = pose[:3, :3] @ up_in_object
    return math.acos(max(-1.0, min(1.0, float(w[2]))))


def _tilt(pose: Transform) -> float:
    """Angle (rad) of the object's z axis from the world's up axis."""
    return math.acos(max(-1.0, min(1.0, float(pose[2, 2]))))


def _describe(pose: Transform) -> str:
    x, y, z = pose[:3, 3]
    return f"({x:.4f}, {y:.4f}, {z:.4f}) yaw {math.degrees(yaw_of(pose)):.1f}°"


def _over_table(point: np.ndarray, table: TableSpec) -> bool:
    """Whether a world point lies over the table's top face (inside its footprint)."""
    local = invert(table.pose) @ np.append(point, 1.0)
    return bool(np.all(np.abs(local[:2]) <= 0.5 * np.asarray(table.size[:2])))


def _outside_table(point: np.ndarray, table: TableSpec) -> float:
    """How far (m) a world point lies outside the table top's footprint (0 inside)."""
    local = invert(table.pose) @ np.append(point, 1.0)
    excess = np.abs(local[:2]) - 0.5 * np.asarray(table.size[:2])
    return float(np.linalg.norm(np.maximum(excess, 0.0)))


class _TableDistance:
    """Signed distance (m) of the object's parts to the table box, with Coal: negative is
    penetration depth. The checkers only say "touching" or not; the 3 mm allowance needs
    the depth."""

    def __init__(self, spec: SceneSpec) -> None:
        self._parts = [(coal_shape(p.shape), p.pose) for p in spec.object.parts]
        self._table = coal.Box(*spec.table.size)
        T = spec.table.pose
        self._table_tf = coal.Transform3s(T[:3, :3].copy(), T[:3, 3].copy())
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()

    def __call__(self, T_world_object: Transform) -> float:
        best = math.inf
        for geometry, local in self._parts:
            T = T_world_object @ local
            self._result.clear()
            d = coal.distance(geometry, coal.Transform3s(T[:3, :3].copy(), T[:3, 3].copy()),
                              self._table, self._table_tf, self._request, self._result)
            best = min(best, float(d))
        return best


# ----------------------------------------------------------------------------- the checker


@dataclass(frozen=True)
class _Seg:
    """A segment with the object's world pose at each waypoint (FK while holding)."""

    index: int
    segment: Segment
    poses: np.ndarray  # (N, 4, 4)

    @property
    def action(self) -> str:
        return self.segment.action

    @property
    def path(self) -> np.ndarray:
        return self.segment.path


class _PlanChecker:
    """The checks of one solved plan whose joint names match the scene."""

    def __init__(self, spec: SceneSpec, plan: Plan, robot: RobotModel, report: _Report, *, true_com: bool) -> None:
        self.spec = spec
        self.plan = plan
        self.robot = robot
        self.report = report
        self.true_com = true_com
        self.scene = Scene.from_spec(spec, robot=robot)
        self.data = self.scene.make_data()
        self.table_distance = _TableDistance(spec)
        self.com_true = _true_com(spec)
        self.com_support = self._support_com()
        self.listed_jumps = _stat_jumps(plan)
        self.unsupported: dict[int, int] = {}
        self.segs = [self._with_poses(i, s) for i, s in enumerate(plan.segments)]
        self.summaries: list[SegmentSummary] = []

    def add(self, code: str, seg: int | None, waypoint: int | None, message: str) -> None:
        self.report.add(code, seg, waypoint, message)

    def _with_poses(self, index: int, seg: Segment) -> _Seg:
        if seg.holding:
            poses = np.array([object_pose(self.robot, self.data, q, seg.grasp) for q in seg.path])
        else:
            poses = np.repeat(np.asarray(seg.object_pose)[None], len(seg.path), axis=0)
        return _Seg(index, seg, poses)

    def run(self) -> tuple[SegmentSummary, ...]:
        for s in self.segs:
            self._check_mode_action(s)
        self._check_sequence()
        self._check_waypoints()
        self._check_object_bookkeeping()
        self._check_grasps()
        self._check_collisions()
        for s in self.segs:
            self._check_constraint(s)
        self._check_releases()
        torques = self._check_quality()
        self._check_goal()
        self._check_timing()
        return tuple(self._summary(s, torques.get(s.index, (None, None))) for s in self.segs)

    # ---- modes, actions and their order

    def _check_mode_action(self, s: _Seg) -> None:
        seg = s.segment
        mode, holding = ACTION_MODE[seg.action]
        if seg.mode != mode or seg.holding != holding:
            self.add("mode_action", s.index, None, f"action {seg.action.value!r} belongs to mode {mode!r} with holding "
                     f"{str(holding).lower()}; got mode {seg.mode.value!r}, holding {str(seg.holding).lower()}")
        if seg.action in (ActionKind.APPROACH, ActionKind.RELEASE) and seg.grasp is None:
            self.add("missing_grasp", s.index, None, f"an {seg.action} needs the grasp it moves to or from")

    def _check_sequence(self) -> None:
        previous: str | None = None
        for s in self.segs:
            problem = _sequence_problem(previous, s.action, s.segment.holding)
            if problem:
                self.add("sequence", s.index, None, problem)
            previous = s.action

    # ---- joint-space promises

    def _check_waypoints(self) -> None:
        q_init = self.robot.q_default
        first = self.segs[0].path[0]
        err = float(np.max(np.abs(first - q_init)))
        if err > Q_MATCH_TOL:
            self.add("first_waypoint", 0, 0, f"the first waypoint is {err:.3g} from the scene's q_init "
                     f"{np.round(q_init, 4).tolist()} in joint {self._joint(np.abs(first - q_init))} "
                     f"(allowed {Q_MATCH_TOL:g})")
        for prev, s in zip(self.segs, self.segs[1:]):
            gap = np.abs(s.path[0] - prev.path[-1])
            if float(gap.max()) > Q_MATCH_TOL:
                self.add("continuity", s.index, 0, f"starts {gap.max():.3g} from where segment {prev.index} "
                         f"ended, in joint {self._joint(gap)} (allowed {Q_MATCH_TOL:g})")
        for s in self.segs:
            self._check_steps(s)
            self._check_limits(s)

    def _joint(self, diffs: np.ndarray) -> str:
        return self.robot.planning_joints[int(np.argmax(diffs))]

    def _check_steps(self, s: _Seg) -> None:
        steps = np.abs(np.diff(s.path, axis=0))
        for k in np.flatnonzero(steps.max(axis=1, initial=0.0) > MAX_JOINT_STEP + STEP_SLACK):
            self.add("step_size", s.index, int(k) + 1, f"joint {self._joint(steps[k])} moves {steps[k].max():.4g} "
                     f"from waypoint {k} to {k + 1} (allowed {MAX_JOINT_STEP:g})")

    def _check_limits(self, s: _Seg) -> None:
        lower, upper = self.robot.lower - STEP_SLACK, self.robot.upper + STEP_SLACK
        outside = (s.path < lower) | (s.path > upper)
        for k in np.flatnonzero(outside.any(axis=1)):
            j = int(np.flatnonzero(outside[k])[0])
            self.add("joint_limits", s.index, int(k), f"joint {self.robot.planning_joints[j]} = {s.path[k, j]:.6g} "
                     f"is outside [{self.robot.lower[j]:.6g}, {self.robot.upper[j]:.6g}]")

    # ---- where the object is

    def _check_object_bookkeeping(self) -> None:
        start = self.spec.object.start
        for s in self.segs:
            before = start if s.index == 0 else self.segs[s.index - 1].poses[-1]
            what = "the object's start pose" if s.index == 0 else f"where segment {s.index - 1} left it"
            d, a = _pose_error(before, s.poses[0])
            if (d > POSE_TOL_M or a > POSE_TOL_RAD) and self._observed_jump(s):
                self.report.jumps.append(s.index)
                self.report.info("observed_jump", s.index, f"object_pose {_describe(s.poses[0])} is {d * 1000:.1f} mm "
                                 f"and {math.degrees(a):.2f}° from {what} {_describe(before)}: a look saw it there "
                                 "and the plan went on from it (stats.observed_jumps)", value=d)
            elif d > POSE_TOL_M or a > POSE_TOL_RAD:
                source = "object_pose" if not s.segment.holding else "the object in the hand (FK)"
                self.add("object_pose_mismatch", s.index, 0, f"{source} {_describe(s.poses[0])} is {d * 1000:.1f} mm "
                         f"and {math.degrees(a):.2f}° from {what} {_describe(before)} "
                         f"(allowed {POSE_TOL_M * 1000:g} mm, {math.degrees(POSE_TOL_RAD):g}°)")

    def _observed_jump(self, s: _Seg) -> bool:
        """Whether the plan lists `s` as a release whose object pose a look moved (the
        loop writes a jump only there: after a slide, or where the object landed)."""
        return s.index in self.listed_jumps and s.action == ActionKind.RELEASE and not s.segment.holding

    def _check_grasps(self) -> None:
        """The hand reaches the grasp it approaches, holds that grasp, and releases it."""
        for s in self.segs:
            seg = s.segment
            if seg.grasp is None:
                continue
            if seg.action in (ActionKind.APPROACH, ActionKind.RELEASE):
                k = len(s.path) - 1 if seg.action == ActionKind.APPROACH else 0
                hand = object_pose(self.robot, self.data, s.path[k], seg.grasp)
                # at an observed jump the hand still holds the grasp where the object was
                # before the look moved it; it must be there
                jumped = k == 0 and s.index in self.report.jumps
                expected = self.segs[s.index - 1].poses[-1] if jumped else seg.object_pose
                d, a = _pose_error(expected, hand)
                if d > POSE_TOL_M or a > POSE_TOL_RAD:
                    self.add("grasp_not_reached", s.index, k, f"the hand at this waypoint would hold the object at "
                             f"{_describe(hand)}, {d * 1000:.1f} mm and {math.degrees(a):.2f}° from "
                             + (f"where segment {s.index - 1} left it (an observed jump moved object_pose)" if jumped
                                else "object_pose"))
            if s.index == 0:
                continue
            prev = self.segs[s.index - 1].segment
            if prev.grasp is None or not (seg.holding or prev.holding):
                continue
            d, a = _pose_error(prev.grasp, seg.grasp)
            if d > POSE_TOL_M or a > POSE_TOL_RAD:
                self.add("grasp_mismatch", s.index, None, f"the grasp differs from segment {s.index - 1}'s by "
                         f"{d * 1000:.1f} mm and {math.degrees(a):.2f}°: a held object cannot change grasp")

    # ---- collisions

    def _check_collisions(self) -> None:
        rest = self.scene.make_checker()
        held = rest.clone()
        held.set_object(self.spec.object.parts, self.spec.object.name)
        for s in self.segs:
            if s.segment.holding:
                self._check_held(s, held)
            else:
                self._check_resting(s, rest)

    def _check_resting(self, s: _Seg, checker: CollisionChecker) -> None:
        """Object at `object_pose`, gripper open; fingers may touch it in approach/release."""
        checker.place_object(s.segment.object_pose)
        checker.set_gripper_opening(None)
        checker.set_situation(Situation.FREE if s.action == ActionKind.TRANSIT else Situation.GRASPING)
        depth = -self.table_distance(s.segment.object_pose)
        if depth > TABLE_PENETRATION_TOL_M:
            self.add("table_contact", s.index, None, f"the resting object penetrates the table by "
                     f"{depth * 1000:.1f} mm (allowed {TABLE_PENETRATION_TOL_M * 1000:g} mm)")
        for k, q in enumerate(s.path):
            self._state(s.index, k, q, checker)
        for k in range(len(s.path) - 1):
            self._edge(s.index, k, s.path[k], s.path[k + 1], checker)

    def _check_held(self, s: _Seg, checker: CollisionChecker) -> None:
        """Object in the hand, gripper closed on it; table contact only where allowed."""
        grasp = s.segment.grasp
        checker.attach_object(grasp)
        width = object_width_along(self.spec.object.parts, grasp)
        gripper = self.robot.gripper
        if gripper is not None and width > gripper.max_opening_m:
            self.add("grasp_width", s.index, None, f"the object is {width * 1000:.1f} mm wide across the grasp; "
                     f"the gripper opens {gripper.max_opening_m * 1000:.1f} mm")
            width = gripper.max_opening_m
        checker.set_gripper_opening(width)
        touch = _contact_allowed(s.action, len(s.path))
        for k, q in enumerate(s.path):
            checker.set_situation(Situation.HOLDING_ON_TABLE if touch[k] else Situation.HOLDING_LIFTED)
            self._state(s.index, k, q, checker)
            if touch[k]:
                self._penetration(s.index, k, s.poses[k])
            elif self.table_distance(s.poses[k]) < TABLE_TOUCH_TOL_M:
                # resting on the top to within IK accuracy is touching, even if Coal sees a hair of a gap
                self.add("table_contact", s.index, k, "the held object rests on the table where contact is "
                         f"forbidden (gap {self.table_distance(s.poses[k]) * 1000:.2f} mm, "
                         f"less than {TABLE_TOUCH_TOL_M * 1000:g} mm)")
        for k in range(len(s.path) - 1):
            near_table = touch[k] or touch[k + 1]
            checker.set_situation(Situation.HOLDING_ON_TABLE if near_table else Situation.HOLDING_LIFTED)
            self._edge(s.index, k, s.path[k], s.path[k + 1], checker)
            if near_table:
                self._edge_penetration(s, k)

    def _state(self, seg: int, k: int, q: np.ndarray, checker: CollisionChecker) -> None:
        if checker.is_valid(q):
            return
        contacts = checker.contacts(q)
        table = [c for c in contacts if c.kind == "object-env" and c.second == "table"]
        other = [c for c in contacts if c not in table]
        if table:
            self.add("table_contact", seg, k, "the held object touches the table where contact is forbidden "
                     "(only resting, sliding, the first waypoint of a lift and the last of a place may)")
        if other or not table:
            names = ", ".join(f"{c.kind} {c.first} / {c.second}" for c in other[:3]) or "a contact"
            self.add("collision", seg, k, f"{names} at waypoint {k}")

    def _edge(self, seg: int, k: int, q0: np.ndarray, q1: np.ndarray, checker: CollisionChecker) -> None:
        """The motion from waypoint k to k+1: its interior states at the checker's resolution."""
        if float(np.max(np.abs(q1 - q0))) > MAX_CHECKED_EDGE or checker.is_edge_valid(q0, q1, check_ends=False):
            return
        if checker.situation is Situation.HOLDING_LIFTED and _free_with_table_contact(checker, q0, q1):
            self.add("table_contact", seg, k, f"the held object touches the table between waypoints {k} and "
                     f"{k + 1}, where contact is forbidden")
        else:
            self.add("collision", seg, k, f"the motion between waypoints {k} and {k + 1} collides")

    def _penetration(self, seg: int, k: int, pose: Transform) -> None:
        depth = -self.table_distance(pose)
        if depth > TABLE_PENETRATION_TOL_M:
            self.add("table_contact", seg, k, f"the object penetrates the table by {depth * 1000:.1f} mm "
                     f"(allowed {TABLE_PENETRATION_TOL_M * 1000:g} mm)")

    def _edge_penetration(self, s: _Seg, k: int) -> None:
        """Sample an edge next to allowed table contact: the checker allows any depth there."""
        q0, q1 = s.path[k], s.path[k + 1]
        n = max(1, int(math.ceil(float(np.max(np.abs(q1 - q0))) / CONTACT_EDGE_STEP)))
        for t in np.arange(1, n) / n:
            pose = object_pose(self.robot, self.data, q0 + t * (q1 - q0), s.segment.grasp)
            depth = -self.table_distance(pose)
            if depth > TABLE_PENETRATION_TOL_M:
                self.add("table_contact", s.index, k, f"the object penetrates the table by {depth * 1000:.1f} mm "
                         f"between waypoints {k} and {k + 1} (allowed {TABLE_PENETRATION_TOL_M * 1000:g} mm)")
                return

    # ---- manifold constraints

    def _check_constraint(self, s: _Seg) -> None:
        if s.action == ActionKind.SLIDE:
            self._check_slide(s)
        elif s.action in OFF_TABLE_ACTIONS:
            self._check_upright(s)
            if s.action == ActionKind.LIFT:
                self._check_vertical(s, "lift_not_vertical", reference=0, up=True)
            elif s.action == ActionKind.PLACE:
                self._check_vertical(s, "place_not_vertical", reference=len(s.path) - 1, up=False)

    def _check_slide(self, s: _Seg) -> None:
        self._check_support(s)
        ref = s.poses[0]
        for k, pose in enumerate(s.poses):
            dz = abs(float(pose[2, 3] - ref[2, 3]))
            if dz > SLIDE_HEIGHT_TOL_M:
                self.add("slide_height", s.index, k, f"the object's height changed by {dz * 1000:.1f} mm from the "
                         f"slide's first waypoint (allowed {SLIDE_HEIGHT_TOL_M * 1000:g} mm)")
            tilt = _tilt_between(ref, pose)
            if tilt > TILT_TOL_RAD:
                self.add("slide_tilt", s.index, k, f"the object's roll/pitch changed by {math.degrees(tilt):.2f}° "
                         f"from the slide's first waypoint (allowed {math.degrees(TILT_TOL_RAD):g}°)")

    def _support_com(self) -> np.ndarray | None:
        """The centre of mass a slide's support is judged by: the true one when the scene has
        parts, else the plan's estimate, else none (not checked)."""
        if self.spec.object.parts:
            return self.com_true
        com = self.plan.stats.get("com_estimate")
        return None if com is None else _stat_vector(com, "/stats/com_estimate")

    def _check_support(self, s: _Seg) -> None:
        """The table carries a sliding object only while its centre of mass is over the top."""
        if self.com_support is None:
            return
        off = 0
        for k, pose in enumerate(s.poses):
            com = pose[:3, :3] @ self.com_support + pose[:3, 3]
            if _over_table(com, self.spec.table):
                continue
            off += 1
            self.add("slide_unsupported", s.index, k, f"the object's centre of mass ({com[0]:.4f}, {com[1]:.4f}) "
                     f"is {_outside_table(com, self.spec.table) * 1000:.1f} mm outside the table top: the table no "
                     "longer carries it")
        self.unsupported[s.index] = off

    def _check_upright(self, s: _Seg) -> None:
        ref = s.poses[0]
        for k, pose in enumerate(s.poses):
            tilt = _tilt_between(ref, pose)
            if tilt > TILT_TOL_RAD:
                self.add("lift_tilt", s.index, k, f"the object's roll/pitch changed by {math.degrees(tilt):.2f}° "
                         f"from the {s.action}'s first waypoint (allowed {math.degrees(TILT_TOL_RAD):g}°)")

    def _check_vertical(self, s: _Seg, code: str, *, reference: int, up: bool) -> None:
        """A lift rises from its first waypoint, a place descends to its last, neither drifting sideways."""
        ref = s.poses[reference, :3, 3]
        heights = s.poses[:, 2, 3]
        for k, pose in enumerate(s.poses):
            drift = float(np.linalg.norm(pose[:2, 3] - ref[:2]))
            if drift > VERTICAL_DRIFT_TOL_M:
                self.add(code, s.index, k, f"the object is {drift * 1000:.1f} mm sideways from its position on the "
                         f"table (gross deviation above {VERTICAL_DRIFT_TOL_M * 1000:g} mm)")
        rises = np.diff(heights) if up else -np.diff(heights)
        for k in np.flatnonzero(rises < -VERTICAL_BACKTRACK_TOL_M):
            self.add(code, s.index, int(k) + 1, f"the object moves {'down' if up else 'up'} by "
                     f"{-rises[k] * 1000:.1f} mm in a {s.action}")

    # ---- resting after a release

    def _check_releases(self) -> None:
        for s in self.segs:
            if s.segment.holding or s.index == 0 or not self.segs[s.index - 1].segment.holding:
                continue
            self._check_rest(s)

    def _check_rest(self, s: _Seg) -> None:
        pose = s.segment.object_pose
        gap = self.table_distance(pose)
        tilt = _tilt(pose)
        if gap > REST_GAP_TOL_M or tilt > REST_TILT_TOL_RAD:
            self.add("released_off_table", s.index, None, f"the released object at {_describe(pose)} is "
                     f"{gap * 1000:.1f} mm above the table and tilted {math.degrees(tilt):.2f}° (allowed "
                     f"{REST_GAP_TOL_M * 1000:g} mm, {math.degrees(REST_TILT_TOL_RAD):g}°)")
        com = pose[:3, :3] @ self.com_true + pose[:3, 3]
        if not _over_table(com, self.spec.table):
            self.add("com_not_over_table", s.index, None, f"the released object's centre of mass "
                     f"({com[0]:.4f}, {com[1]:.4f}) is not over the table top")

    # ---- grasp quality

    def _check_quality(self) -> dict[int, tuple[float | None, float | None]]:
        """High-quality grasps off the table, for the predicted COM; the true torque as info.

        Returns (predicted, true) torque (N·m) per off-table segment.
        """
        off = [s for s in self.segs if s.action in OFF_TABLE_ACTIONS and s.segment.holding]
        if not off:
            return {}
        com_est, mass = self._estimates(off[0].index)
        limit = self.spec.gripper.max_holding_torque
        out: dict[int, tuple[float | None, float | None]] = {}
        for first, grasp, members in _episodes(off):
            est = None if com_est is None else float(holding_torques(grasp[None], com_est, mass)[0])
            true = float(holding_torques(grasp[None], self.com_true, self.spec.object.mass)[0])
            for s in members:
                out[s.index] = (est, true if self.true_com else None)
            if est is not None and not bool(is_high_quality(np.array([est]), limit + TORQUE_SLACK_NM)[0]):
                self.add("low_quality_grasp", first, None, f"the grasp carries {est:.4f} N·m for the predicted "
                         f"centre of mass {np.round(com_est, 4).tolist()} (limit {limit:g} N·m)")
            if self.true_com:
                self._true_torque_info(first, est, true, limit)
        return out

    def _true_torque_info(self, seg: int, est: float | None, true: float, limit: float) -> None:
        predicted = "" if est is None else f" (predicted {est:.4f} N·m)"
        self.report.info("true_torque", seg, f"with the true centre of mass the grasp carries {true:.4f} N·m"
                         f"{predicted}, limit {limit:g} N·m", value=true)
        if true > limit + TORQUE_SLACK_NM:
            self.report.info("true_torque_over_limit", seg, f"the grasp really carries {true:.4f} N·m, over the "
                             f"limit of {limit:g} N·m: the object would swing", value=true)

    def _estimates(self, seg: int) -> tuple[np.ndarray | None, float]:
        """`stats.com_estimate` and `stats.mass`, required once a grasp leaves the table."""
        stats = self.plan.stats
        com = stats.get("com_estimate")
        mass = stats.get("mass")
        if com is None:
            self.add("missing_com_estimate", seg, None, "a grasp leaves the table: stats.com_estimate (object frame, "
                     "m) must record the centre of mass the planner predicted")
        if mass is None:
            self.add("missing_mass", seg, None, "a grasp leaves the table: stats.mass (kg) must record the mass "
                     "the grasp quality was judged for")
        com_arr = None if com is None else _stat_vector(com, "/stats/com_estimate")
        mass_kg = self.spec.object.mass if mass is None else _stat_mass(mass, "/stats/mass")
        return com_arr, mass_kg

    # ---- the goal

    def _check_goal(self) -> None:
        last = self.segs[-1]
        pose, goal = last.poses[-1], self.spec.object.goal
        d = float(np.linalg.norm(pose[:3, 3] - goal[:3, 3]))
        dyaw = abs(wrap_angle(yaw_of(pose) - yaw_of(goal)))
        if d > GOAL_TOL_M or dyaw > GOAL_YAW_TOL_RAD:
            self.add("goal_not_reached", last.index, len(last.path) - 1, f"the plan leaves the object at "
                     f"{_describe(pose)}, {d * 1000:.1f} mm and {math.degrees(dyaw):.1f}° in yaw from the goal "
                     f"{_describe(goal)} (allowed {GOAL_TOL_M * 1000:g} mm, {math.degrees(GOAL_YAW_TOL_RAD):g}°)")

    def _check_timing(self) -> None:
        """Timed segments keep the robot's velocity and acceleration limits (`regrasp.timing`)."""
        from .timing import TimingLimits, timing_problems  # noqa: PLC0415

        if any(seg.time_from_start is not None for seg in self.plan.segments):
            for seg, code, message in timing_problems(self.plan, TimingLimits.for_robot(self.robot)):
                self.add(code, seg, None, message)

    def _summary(self, s: _Seg, torques: tuple[float | None, float | None]) -> SegmentSummary:
        seg = s.segment
        travel = ends = None
        if s.action == ActionKind.SLIDE:
            xy = s.poses[:, :2, 3]
            travel = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())
            ends = float(np.linalg.norm(xy[-1] - xy[0]))
        return SegmentSummary(index=s.index, mode=seg.mode, action=seg.action, holding=seg.holding,
                              n_waypoints=len(seg.path), object_start=s.poses[0].copy(),
                              object_end=s.poses[-1].copy(), torque_estimate_nm=torques[0],
                              torque_true_nm=torques[1], travel_xy_m=travel, start_to_end_xy_m=ends,
                              unsupported_waypoints=self.unsupported.get(s.index))


# ----------------------------------------------------------------------------- small rules


def _free_with_table_contact(checker: CollisionChecker, q0: np.ndarray, q1: np.ndarray) -> bool:
    """Whether a colliding lifted edge is free once the object may touch the table: that
    tells a forbidden table contact from any other collision."""
    checker.set_situation(Situation.HOLDING_ON_TABLE)
    try:
        return checker.is_edge_valid(q0, q1, check_ends=False)
    finally:
        checker.set_situation(Situation.HOLDING_LIFTED)


def _contact_allowed(action: str, n: int) -> list[bool]:
    """Per waypoint of a holding segment: may the object touch the table there?"""
    if action == ActionKind.SLIDE:
        return [True] * n
    allowed = [False] * n
    if action == ActionKind.LIFT:
        allowed[0] = True
    elif action == ActionKind.PLACE:
        allowed[-1] = True
    return allowed


def _sequence_problem(previous: str | None, action: str, holding: bool) -> str | None:
    """Why `action` cannot follow `previous` (None when it can). The object rests until an
    approach grasps it; a lift takes it off the table; only a place puts it back."""
    held_before = previous in ACTION_MODE and ACTION_MODE[previous][1]
    lifted = previous in (ActionKind.LIFT, ActionKind.TRANSFER)
    if holding and not (held_before or previous == ActionKind.APPROACH):
        return f"a {action} holds the object, but the previous segment ({previous or 'none'}) did not grasp it"
    if action == ActionKind.LIFT and lifted:
        return "a lift must start with the object on the table; it is already lifted"
    if action in (ActionKind.TRANSFER, ActionKind.PLACE) and not lifted:
        return f"a {action} carries a lifted object; the previous segment ({previous}) did not lift it"
    if action == ActionKind.SLIDE and lifted:
        return "a slide must start with the object on the table; it is lifted (place it first)"
    if action == ActionKind.RELEASE and previous not in ON_TABLE_HOLDING:
        return f"a release lets go of an object resting on the table; the previous segment ({previous or 'none'}) " \
               "did not put it there"
    if action in (ActionKind.TRANSIT, ActionKind.APPROACH) and held_before:
        return f"a {action} starts with the hand free, but the object is still held (release it first)"
    return None


def _episodes(off: Sequence[_Seg]) -> Iterator[tuple[int, np.ndarray, list[_Seg]]]:
    """Consecutive off-table segments holding the same grasp: (first index, grasp, segments)."""
    group: list[_Seg] = []
    for s in off:
        if group and (s.index != group[-1].index + 1 or not np.allclose(s.segment.grasp, group[-1].segment.grasp)):
            yield group[0].index, group[0].segment.grasp, group
            group = []
        group.append(s)
    if group:
        yield group[0].index, group[0].segment.grasp, group


def _true_com(spec: SceneSpec) -> np.ndarray:
    try:
        return true_center_of_mass(spec.object)
    except InvalidArgumentError as exc:
        raise SceneError("/object/parts", str(exc)) from None


def _validate_stats(plan: Plan) -> None:
    """Refuse a malformed `stats.com_estimate`, `stats.mass` or `stats.observed_jumps` at
    entry, before any check runs."""
    if plan.stats.get("com_estimate") is not None:
        _stat_vector(plan.stats["com_estimate"], "/stats/com_estimate")
    if plan.stats.get("mass") is not None:
        _stat_mass(plan.stats["mass"], "/stats/mass")
    _stat_jumps(plan)


def _stat_jumps(plan: Plan) -> frozenset[int]:
    """`stats.observed_jumps`: indices of executed segments (a run report's plan)."""
    value = plan.stats.get("observed_jumps")
    if value is None:
        return frozenset()
    n = len(plan.segments)
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence) or not all(
            isinstance(i, int) and not isinstance(i, bool) and 0 <= i < n for i in value):
        raise SceneError("/stats/observed_jumps", f"must be a list of segment indices in [0, {n})", value=value)
    return frozenset(value)


def _stat_vector(value: Any, pointer: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or isinstance(value, str):
        raise SceneError(pointer, "must be three finite numbers (object frame, m)", value=value)
    return arr


def _stat_mass(value: Any, pointer: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise SceneError(pointer, "must be a positive mass (kg)", value=value)
    return float(value)
