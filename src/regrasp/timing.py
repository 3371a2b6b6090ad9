"""Time-parameterize a plan for execution: TOPP-RA along each segment's path.

A geometric plan says where the joints go; a robot also needs *when*. `time_plan`
gives every waypoint a `time_from_start` (FORMATS.md) so that the motion is as fast as
the joints' velocity and acceleration limits allow along the given path (TOPP-RA,
Pham & Pham 2018, through the `toppra` package: ``pip install regrasp[timing]``).

Each segment starts and ends at rest: between segments the gripper closes or opens, so
the arm stops there. Within a segment the path is the C² cubic spline through the
waypoints (parameterized by joint-space arc length), which TOPP-RA parameterizes on a
grid of `GRID_PER_STEP` points per waypoint interval; the waypoints' times are read off
that grid.

What "within the limits" means for the file (and what `measure_limits` and
`regrasp check` verify) is a property of the waypoints and their times alone, so a
checker needs no spline: in every segment, each interval's mean velocity
Δq/Δt is within the velocity limit, and consecutive mean velocities (with rest before
the first waypoint and after the last) differ by at most the acceleration limit times
the time between the intervals' midpoints. A motion that respects the limits at every
instant passes this test exactly (mean-value theorem); TOPP-RA enforces them at its
grid points only, so after parameterizing, the segment is slowed uniformly by the
smallest factor that makes the test pass (reported per segment; ~1.0–1.05 in practice).

Limits. Velocity: the URDF's `<limit velocity>` of each planning joint (Fetch:
torso 0.1 m/s, shoulder pan 1.256, shoulder lift 1.454, upper-arm roll 1.571, elbow
1.521, forearm roll 1.571, wrist flex and roll 2.268 rad/s). Acceleration: URDFs do not
give one; we choose `FETCH_ACCELERATION_LIMITS` — 0.5 m/s² for the torso, 1.5 rad/s² for
the shoulder, elbow and forearm joints, 2.5 rad/s² for the wrist. At 1.5 rad/s² on the
shoulder a hand 0.8 m out accelerates ≲ 1.2 m/s², an eighth of gravity, so inertia adds
little to the torque a grasp must carry; any joint reaches its top speed within ~1 s.
Other robots' joints default to `DEFAULT_ACCELERATION` (1.5 rad/s², 0.5 m/s²).

A joint's velocity limit is also capped at the speed its effort can hold against its
own viscous damping (`SUSTAINED_EFFORT_SHARE` of effort / damping, both from the URDF):
a joint whose damping at the URDF's top speed would take more than its effort cannot
move that fast at all. On the Fetch only the wrist roll is capped (7.36 N·m against
5 N·m·s/rad: 1.47 rad/s at full effort, 1.32 at the share, below the URDF's 2.268); timed
at 2.2 rad/s it fell 0.77 rad behind its command in the simulator and the fingers swept
a pan 5 cm across the table (rearrange-pan seed 1, Table I).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from .errors import InvalidArgumentError, RegraspError
from .robots import RobotModel
from .trajectory import Plan, PlanStatus, Segment

log = logging.getLogger(__name__)

__all__ = ["FETCH_ACCELERATION_LIMITS", "LimitRatios", "TimingLimits", "measure_limits", "time_path", "time_plan"]

FETCH_ACCELERATION_LIMITS: Mapping[str, float] = {
    "torso_lift_joint": 0.5,
    "shoulder_pan_joint": 1.5, "shoulder_lift_joint": 1.5, "upperarm_roll_joint": 1.5,
    "elbow_flex_joint": 1.5, "forearm_roll_joint": 1.5,
    "wrist_flex_joint": 2.5, "wrist_roll_joint": 2.5,
}
"""Acceleration limits (rad/s², m/s² for the torso) we choose for the Fetch's planning joints."""
DEFAULT_ACCELERATION = {"revolute": 1.5, "prismatic": 0.5}
"""rad/s² and m/s² for joints of other robots."""
SUSTAINED_EFFORT_SHARE = 0.9
"""Share of a joint's effort its damping may take at the top speed; the rest is left for
accelerating the arm and carrying the held object (for the Fetch's wrist roll, 0.74 N·m
against about 0.13 N·m to accelerate it at 2.5 rad/s² and the grasp's ≲ 0.05 N·m)."""
GRID_PER_STEP = 3
"""TOPP-RA grid points per waypoint interval."""
DUPLICATE_TOL = 1e-9
"""Waypoints closer than this (rad or m, every joint) to the previous one are the same point:
they get the same time."""
LIMIT_RTOL = 1e-6
"""Relative allowance on the limits when checking (rounding)."""


class TimingError(RegraspError):
    """A path could not be time-parameterized (the TOPP-RA solver failed and so did the fallback)."""


@dataclass(frozen=True, kw_only=True, eq=False)
class TimingLimits:
    """Per-joint velocity (rad/s or m/s) and acceleration (rad/s² or m/s²) limits, planning order."""

    joint_names: tuple[str, ...]
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name in ("velocity", "acceleration"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise InvalidArgumentError(name, f"must be {n} positive finite limits, one per joint of "
                                           f"{list(self.joint_names)}", value=arr.tolist())
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def for_robot(cls, robot: RobotModel, *, velocity_scale: float = 1.0,
                  acceleration_scale: float = 1.0) -> TimingLimits:
        """The URDF's velocity limits (capped where the effort cannot hold them against the
        damping) and our acceleration limits, each scaled by a factor in (0, 1]."""
        for name, value in (("velocity_scale", velocity_scale), ("acceleration_scale", acceleration_scale)):
            if not (math.isfinite(value) and 0 < value <= 1):
                raise InvalidArgumentError(name, "must be in (0, 1]", value=value)
        vel, acc = [], []
        for jid, name in zip(robot.joint_ids(), robot.planning_joints):
            joint = robot.model.joints[jid]
            v = float(robot.model.velocityLimit[joint.idx_v])
            if not (math.isfinite(v) and v > 0):
                raise InvalidArgumentError("velocity", f"joint {name} has no usable URDF velocity limit", value=v)
            vel.append(min(v, _sustained_velocity(robot.model, joint.idx_v)))
            kind = "prismatic" if joint.shortname().startswith("JointModelP") else "revolute"
            acc.append(FETCH_ACCELERATION_LIMITS.get(name, DEFAULT_ACCELERATION[kind]) if robot.name == "fetch"
                       else DEFAULT_ACCELERATION[kind])
        return cls(joint_names=tuple(robot.planning_joints), velocity=velocity_scale * np.array(vel),
                   acceleration=acceleration_scale * np.array(acc))


def _sustained_velocity(model, idx_v: int) -> float:
    """The fastest a joint moves with `SUSTAINED_EFFORT_SHARE` of its URDF effort spent
    on its URDF damping (inf when the URDF gives no damping or no effort)."""
    damping = float(model.damping[idx_v])
    effort = float(model.effortLimit[idx_v])
    if not (damping > 0 and math.isfinite(effort) and effort > 0):
        return math.inf
    return SUSTAINED_EFFORT_SHARE * effort / damping


@dataclass(frozen=True, kw_only=True)
class LimitRatios:
    """How close one timed path comes to its limits: the largest |v|/v_max and |a|/a_max
    over its joints (1.0 = at the limit), and where (waypoint interval, joint index).
    `jump` is True when a waypoint moves with no time to do it in (Δt = 0, Δq > 0)."""

    velocity: float
    acceleration: float
    velocity_at: tuple[int, int] | None
    acceleration_at: tuple[int, int] | None
    jump: bool = False

    def within(self, rtol: float = LIMIT_RTOL) -> bool:
        return not self.jump and self.velocity <= 1 + rtol and self.acceleration <= 1 + rtol


def measure_limits(path: np.ndarray, times: np.ndarray, limits: TimingLimits) -> LimitRatios:
    """The finite-difference limit test of one rest-to-rest timed path (module docstring).

    Intervals with Δt = 0 must not move (Δq ≤ `DUPLICATE_TOL`); they are skipped.
    """
    path = np.asarray(path, dtype=float)
    times = np.asarray(times, dtype=float)
    dq = np.diff(path, axis=0)
    dt = np.diff(times)
    still = dt <= 0
    jump = bool(np.any(np.abs(dq[still]) > DUPLICATE_TOL))
    dq, dt = dq[~still], dt[~still]
    index = np.flatnonzero(~still)
    if len(dt) == 0:
        return LimitRatios(velocity=0.0, acceleration=0.0, velocity_at=None, acceleration_at=None, jump=jump)
    v = dq / dt[:, None]
    rv = np.abs(v) / limits.velocity
    zero = np.zeros((1, path.shape[1]))
    dv = np.diff(np.vstack([zero, v, zero]), axis=0)               # rest before and after
    half = 0.5 * dt
    span = np.concatenate([half[:1], half[:-1] + half[1:], half[-1:]])  # between interval midpoints
    ra = np.abs(dv) / span[:, None] / limits.acceleration
    kv, ka = np.unravel_index(np.argmax(rv), rv.shape), np.unravel_index(np.argmax(ra), ra.shape)
    at_a = int(index[min(ka[0], len(index) - 1)])
    return LimitRatios(velocity=float(rv.max()), acceleration=float(ra.max()),
                       velocity_at=(int(index[kv[0]]), int(kv[1])), acceleration_at=(at_a, int(ka[1])), jump=jump)


def _distinct(path: np.ndarray) -> np.ndarray:
    """Indices of the waypoints that differ from the previous kept one."""
    keep = [0]
    for i in range(1, len(path)):
        if np.max(np.abs(path[i] - path[keep[-1]])) > DUPLICATE_TOL:
            keep.append(i)
    return np.array(keep)


def _toppra_times(points: np.ndarray, limits: TimingLimits) -> np.ndarray | None:
    """Times (from 0) of distinct waypoints by TOPP-RA, or None when its solver fails."""
    try:
        import toppra  # noqa: PLC0415
        import toppra.algorithm  # noqa: PLC0415
        import toppra.constraint  # noqa: PLC0415
    except ImportError as exc:
        raise TimingError("timing plans needs the package toppra (pip install 'regrasp[timing]')") from exc
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(steps)])
    path = toppra.SplineInterpolator(ss, points, bc_type="not-a-knot" if len(points) > 2 else "clamped")
    grid = np.concatenate([np.linspace(a, b, GRID_PER_STEP, endpoint=False) for a, b in zip(ss[:-1], ss[1:])]
                          + [ss[-1:]])
    constraints = [toppra.constraint.JointVelocityConstraint(np.column_stack([-limits.velocity, limits.velocity])),
                   toppra.constraint.JointAccelerationConstraint(
                       np.column_stack([-limits.acceleration, limits.acceleration]))]
    algorithm = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    _, sd, _, _ = algorithm.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None or not np.all(np.isfinite(sd)):
        return None
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    ds = np.diff(grid)
    mean_speed = 0.5 * (sd[:-1] + sd[1:])
    if np.any(mean_speed <= 0):
        return None
    t_grid = np.concatenate([[0.0], np.cumsum(ds / mean_speed)])  # constant path acceleration per grid interval
    return t_grid[::GRID_PER_STEP]


def _rest_to_rest_times(points: np.ndarray, limits: TimingLimits) -> np.ndarray:
    """Fallback: stop at every waypoint, each interval bang-bang within both limits (slow, always valid)."""
    dq = np.abs(np.diff(points, axis=0))
    dt = np.maximum(2.0 * dq / limits.velocity, 2.0 * np.sqrt(dq / limits.acceleration)).max(axis=1)
    return np.concatenate([[0.0], np.cumsum(dt)])


def time_path(path: np.ndarray, limits: TimingLimits, *, t0: float = 0.0) -> tuple[np.ndarray, float]:
    """(time of every waypoint from `t0`, the uniform slow-down applied after TOPP-RA)
    for a rest-to-rest motion along `path` (N, n_joints). Duplicate waypoints share a time."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != len(limits.joint_names) or len(path) == 0:
        raise InvalidArgumentError("path", f"must be (N >= 1, {len(limits.joint_names)})", value=path.shape)
    if not np.all(np.isfinite(path)):
        raise InvalidArgumentError("path", "must hold finite values")
    keep = _distinct(path)
    times = np.full(len(path), float(t0))
    if len(keep) == 1:
        return times, 1.0
    points = path[keep]
    local = _toppra_times(points, limits)
    if local is None:
        log.warning("TOPP-RA found no parameterization of a %d-waypoint path; stopping at every waypoint", len(points))
        local = _rest_to_rest_times(points, limits)
    ratios = measure_limits(points, local, limits)
    scale = max(1.0, ratios.velocity, math.sqrt(ratios.acceleration)) * (1.0 + 1e-9)
    local = local * scale
    owner = np.searchsorted(keep, np.arange(len(path)), side="right") - 1  # duplicates take their original's time
    return t0 + local[owner], scale


def time_plan(plan: Plan, robot: RobotModel, *, limits: TimingLimits | None = None,
              gripper_s: float = 0.0) -> Plan:
    """`plan` with every segment carrying `time_from_start`, fastest within `limits`
    (default `TimingLimits.for_robot(robot)`) along the plan's own paths.

    Each segment is a rest-to-rest motion; the next starts `gripper_s` (s) after the
    previous ended where the grasp changes (approach → holding, holding → release),
    else at the same instant. The plan's stats gain `duration_s` and `time_scaling`
    (the largest uniform slow-down TOPP-RA's grid needed). Only solved plans are timed.
    """
    if plan.status is not PlanStatus.SOLVED:
        raise InvalidArgumentError("plan", "only a solved plan can be timed", value=plan.status.value)
    if tuple(plan.joint_names) != tuple(robot.planning_joints):
        raise InvalidArgumentError("plan.joint_names", "must equal the robot's planning joints, in order",
                                   value=list(plan.joint_names))
    if not (math.isfinite(gripper_s) and gripper_s >= 0):
        raise InvalidArgumentError("gripper_s", "must be a finite non-negative number of seconds", value=gripper_s)
    limits = limits or TimingLimits.for_robot(robot)
    if limits.joint_names != tuple(robot.planning_joints):
        raise InvalidArgumentError("limits.joint_names", "must equal the robot's planning joints",
                                   value=list(limits.joint_names))
    t, worst, out = 0.0, 1.0, []
    previous: Segment | None = None
    for seg in plan.segments:
        if previous is not None and previous.holding != seg.holding:
            t += gripper_s
        times, scale = time_path(seg.path, limits, t0=t)
        worst = max(worst, scale)
        out.append(replace(seg, time_from_start=times))
        t = float(times[-1])
        previous = seg
    stats = {**plan.stats, "duration_s": round(t, 6), "time_scaling": round(worst, 6)}
    log.info("timed %d segments: %.2f s, TOPP-RA grid slow-down %.4f", len(out), t, worst)
    return replace(plan, segments=tuple(out), stats=stats)


def timing_problems(plan: Plan, limits: TimingLimits) -> list[tuple[int, str, str]]:
    """(segment, code, message) for every timed segment that breaks its limits or whose
    times do not continue the previous segment's; untimed segments are skipped."""
    problems: list[tuple[int, str, str]] = []
    last: float | None = None
    for i, seg in enumerate(plan.segments):
        times = seg.time_from_start
        if times is None:
            continue
        if last is not None and times[0] < last - 1e-9:
            problems.append((i, "time_from_start", f"starts at {times[0]:.6g} s, before the previous segment "
                             f"ended ({last:.6g} s)"))
        last = float(times[-1])
        r = measure_limits(seg.path, times, limits)
        if r.jump:
            problems.append((i, "time_from_start", "a waypoint moves in zero time (Δt = 0, Δq > 0)"))
        if r.velocity > 1 + LIMIT_RTOL and r.velocity_at is not None:
            k, j = r.velocity_at
            problems.append((i, "velocity_limit", f"joint {limits.joint_names[j]} moves at {r.velocity:.3f}× its "
                             f"velocity limit {limits.velocity[j]:.4g} between waypoints {k} and {k + 1}"))
        if r.acceleration > 1 + LIMIT_RTOL and r.acceleration_at is not None:
            k, j = r.acceleration_at
            problems.append((i, "acceleration_limit", f"joint {limits.joint_names[j]} accelerates at "
                             f"{r.acceleration:.3f}× its limit {limits.acceleration[j]:.4g} near waypoint {k}"))
    return problems

