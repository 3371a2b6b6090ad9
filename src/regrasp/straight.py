"""Straight task-space motions of a held object: the short way of a slide or a carry.

A slide is a push across the table and a transfer a carry: when nothing is in the way,
the object should go straight from where it is to where it must be. The motion planner
samples joint space, so its answers wander; here the object's own motion is made
straight instead:

- `straight_held_path`: the object's origin on the straight line between its poses at
  two configurations, its yaw turning uniformly, its roll and pitch (and on a slide its
  height) kept; the arm follows by damped least-squares IK, its redundancy pulled toward
  the straight joint-space blend of the two ends so that it arrives at the goal's
  configuration itself.
- `plan_held_motion`: that straight motion when it is valid (IK along it, the manifold's
  constraint and support rule, collisions, joint steps within the path format's 0.05),
  else the motion planner's answer, shortened by straight stretches inside the manifold.

Only the caller's `MotionPlanner` checks validity, with the same checker and rules as its
own paths (`MotionPlanner.held_path_problems`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pinocchio as pin

from .collision import Situation
from .foliation.constraints import ManifoldConstraint, object_pose
from .geometry import Transform, invert, wrap_angle, yaw_of
from .kinematics import compiled_ik
from .motion import MAX_JOINT_STEP, MotionPlanner, MotionResult, MotionStats
from .robots import RobotModel
from .specs import ObjectSpec
from .trajectory import PathStatus

log = logging.getLogger(__name__)

__all__ = ["object_travel_xy", "plan_held_motion", "shorten_held_path", "straight_held_path"]

STEP_M = 0.005
"""Object travel (m) between two solved poses of a straight motion."""
STEP_RAD = 0.05
"""Object rotation (rad) between two solved poses."""
SHORTEN_ATTEMPTS = 96
"""Straight motions `shorten_held_path` tries at most (a count, not a time: the same seed
gives the same plan on any machine)."""
_TOL_M, _TOL_RAD = 1e-5, 1e-4  # IK accuracy on the object's pose
_MAX_BISECT = 4                # halvings of a step whose joints jump


def object_travel_xy(poses: np.ndarray) -> float:
    """Length (m) of the path of the object frame's origin in the table (xy) plane."""
    xy = np.asarray(poses)[:, :2, 3]
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()) if len(xy) > 1 else 0.0


class _Follower:
    """IK that tracks object poses, with a null-space pull toward a joint-space reference
    (the compiled core's `PoseIk.follow` on the grasp frame)."""

    def __init__(self, robot: RobotModel, data: pin.Data, grasp: Transform) -> None:
        self.ik = compiled_ik(robot)
        self.grasp = np.asarray(grasp, dtype=float)  # grasp frame = T_world_object · grasp

    def solve(self, T_object: Transform, q_from: np.ndarray, q_ref: np.ndarray, iterations: int = 30,
              damping: float = 1e-6, pull: float = 0.5, null_rounds: int = 4) -> np.ndarray | None:
        """A configuration near `q_from` that holds the object at `T_object`: Newton steps
        with step halving (never a step that makes the error grow, each at most 0.1 per
        joint), then a few null-space steps toward `q_ref` (each at most a quarter of the
        joint-step rule), re-converged; None unless within 10x the tolerance at the end."""
        return self.ik.follow(T_object @ self.grasp, q_from, q_ref, *self.settings(iterations, damping, pull,
                                                                                   null_rounds))

    @staticmethod
    def settings(iterations: int = 30, damping: float = 1e-6, pull: float = 0.5,
                 null_rounds: int = 4) -> tuple:
        """The follower's arguments after the poses: iterations, damping, pull, null-space
        rounds, tolerances (m, rad), the largest Newton and null-space steps per joint."""
        return iterations, damping, pull, null_rounds, _TOL_M, _TOL_RAD, 0.1, 0.25 * MAX_JOINT_STEP


def straight_held_path(robot: RobotModel, data: pin.Data, q_start: Sequence[float], q_goal: Sequence[float],
                       grasp: Transform, *, max_joint_step: float = MAX_JOINT_STEP) -> np.ndarray | None:
    """Waypoints (N, nq) that carry the held object straight from its pose at `q_start` to
    its pose at `q_goal`, or None where IK or the joint-step rule fails or the arm would
    end in another configuration than `q_goal`.

    The object's origin moves on the straight line, its yaw turns uniformly and its roll
    and pitch stay those at `q_start` (a slide's height stays too: both ends lie on one
    manifold). The first waypoint is `q_start`, the last `q_goal`, exactly.
    """
    q0 = np.asarray(q_start, dtype=float)
    q1 = np.asarray(q_goal, dtype=float)
    T0 = object_pose(robot, data, q0, grasp)
    T1 = object_pose(robot, data, q1, grasp)
    dyaw = wrap_angle(yaw_of(T1) - yaw_of(T0))
    # the object may turn either way; near a half turn both are tried (the arm's ends
    # decide which one it can follow), the shorter first
    turns = [dyaw] + ([dyaw - math.copysign(2 * math.pi, dyaw)] if abs(dyaw) > 0.75 * math.pi else [])
    follower = _Follower(robot, data, grasp)
    for turn in turns:
        path = _follow(follower, q0, q1, T0, T1[:3, 3] - T0[:3, 3], turn, max_joint_step)
        if path is not None:
            return path
    return None


def _follow(follower: _Follower, q0: np.ndarray, q1: np.ndarray, T0: Transform, dp: np.ndarray, dyaw: float,
            max_joint_step: float) -> np.ndarray | None:
    """The straight motion of `straight_held_path` for one way of turning (`dyaw`, rad):
    `n` poses solved in turn, a step whose joints jump halved (at most `_MAX_BISECT`
    times), the arm ending in `q1`'s configuration (the compiled core's `follow_line`)."""
    n = max(1, int(math.ceil(max(float(np.linalg.norm(dp)) / STEP_M, abs(dyaw) / STEP_RAD))))
    return follower.ik.follow_line(q0, q1, T0, dp, dyaw, follower.grasp, n, _MAX_BISECT, max_joint_step,
                                   *follower.settings())


def shorten_held_path(motion: MotionPlanner, path: np.ndarray, constraint: ManifoldConstraint, *,
                      held_object: ObjectSpec, situation: Situation, deadline: float,
                      passes: int = 2, max_attempts: int = SHORTEN_ATTEMPTS) -> np.ndarray:
    """`path` with stretches replaced by straight object motions that are valid (constraint,
    support rule, collisions, joint steps) and shorter in the table plane: from each kept
    waypoint, the farthest later one reachable straight, found by bisection (a detour
    around an obstacle becomes a few straight pushes), over `passes` passes. The work is
    bounded by `max_attempts` straight motions tried, so that the same path comes out
    however loaded the machine is; `deadline` (`time.perf_counter()` s) only stops it
    early when the caller's time limit would be broken."""
    robot, data = motion.scene.robot, motion.data
    grasp = constraint.grasp
    attempts = 0

    def more() -> bool:
        return attempts < max_attempts and time.perf_counter() < deadline

    def straight(a: np.ndarray, b: np.ndarray, old: np.ndarray) -> np.ndarray | None:
        nonlocal attempts
        attempts += 1
        piece = straight_held_path(robot, data, a, b, grasp)
        if piece is None or _travel(robot, data, piece, grasp) >= _travel(robot, data, old, grasp):
            return None
        problems = motion.held_path_problems(piece, constraint, held_object=held_object, situation=situation)
        return None if problems else piece

    for _ in range(passes):
        out = [path[0]]
        i, last = 0, len(path) - 1
        changed = False
        while i < last:
            # path[i] -> path[i + 1] is the path's own step; bisect for the farthest straight one
            lo, hi, best = i + 1, last, None
            if hi > lo and more():
                best = straight(path[i], path[last], path[i:last + 1])
                if best is not None:
                    lo = last
            while hi - lo > 1 and more():
                mid = (lo + hi) // 2
                piece = straight(path[i], path[mid], path[i:mid + 1])
                if piece is not None:
                    lo, best = mid, piece
                else:
                    hi = mid
            if best is None:
                out.append(path[i + 1])
                i += 1
            else:
                out.extend(best[1:])
                i = lo
                changed = True
        path = np.array(out)
        if not changed or not more():
            break
    return path


def _travel(robot: RobotModel, data: pin.Data, path: np.ndarray, grasp: Transform) -> float:
    """The held object's travel in the table plane along `path` (grasp frames from the compiled chain)."""
    return object_travel_xy(compiled_ik(robot).frames(path) @ invert(grasp))


def plan_held_motion(motion: MotionPlanner, q_start: np.ndarray, q_goal: np.ndarray,
                     constraint: ManifoldConstraint, *, held_object: ObjectSpec, situation: Situation,
                     time_limit_s: float, seed: int) -> MotionResult:
    """A slide or a carry from `q_start` to `q_goal` on `constraint`'s manifold: the straight
    object motion when it is valid, else the motion planner's answer shortened by straight
    stretches. Honours `time_limit_s` as a whole."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit_s
    robot = motion.scene.robot
    straight = straight_held_path(robot, motion.data, q_start, q_goal, constraint.grasp)
    if straight is not None:
        problems = motion.held_path_problems(straight, constraint, held_object=held_object, situation=situation)
        if not problems:
            log.debug("%s: straight object motion, %d waypoints", constraint.kind.value, len(straight))
            return MotionResult(status=PathStatus.SOLVED, path=straight,
                                stats=MotionStats(planning_time_s=time.perf_counter() - t0))
        log.debug("%s: the straight object motion is not valid (%s): planning a detour",
                  constraint.kind.value, problems[0])
    remaining = deadline - time.perf_counter()
    if remaining <= 0:
        return MotionResult(status=PathStatus.TIMEOUT, path=np.zeros((0, robot.nq)),
                            stats=MotionStats(planning_time_s=time.perf_counter() - t0),
                            reason="time limit reached trying the straight motion")
    result = motion.plan(q_start, q_goal, constraint=constraint, held_object=held_object, situation=situation,
                         time_limit_s=remaining, seed=seed)
    if not result.solved:
        return result
    shorter = shorten_held_path(motion, result.path, constraint, held_object=held_object, situation=situation,
                                deadline=deadline)
    return replace(result, path=shorter,
                   stats=replace(result.stats, planning_time_s=time.perf_counter() - t0))
