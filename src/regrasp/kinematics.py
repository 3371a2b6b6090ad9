"""Forward kinematics, Jacobians, inverse kinematics and Cartesian paths.

Free functions on ``(robot, data, q)`` in Pinocchio's style: `robot` is an immutable
`RobotModel`, `data` a workspace from `robot.model.createData()` that the call writes
into, and `q` a planning vector (one value per planning joint). Nothing is cached between
calls, so one `data` per thread is all a caller has to keep.
"""

from __future__ import annotations

import math
import numbers
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import _lazyprm
from .collision import add_chain
from .errors import InvalidArgumentError, KinematicsError
from .geometry import Transform, check_transform, make_transform, real_array
from .robots import RobotModel

MAX_IK_ITERATIONS = 10**6
"""Largest `IkSettings.max_iterations` / `restarts`: IK has no time limit, so a bound."""


def _frame_id(robot: RobotModel, frame: str | None) -> int:
    """Pinocchio id of a frame by name; None means the end effector (an empty name is an
    error, not a default: it is almost always a bug upstream)."""
    if frame is None:
        return robot.model.getFrameId(robot.end_effector)
    if not isinstance(frame, str) or not frame or not robot.model.existFrame(frame):
        raise InvalidArgumentError("frame", f"no frame named {str(frame)[:60]!r} in robot {robot.name} "
                                   f"(None means the end effector {robot.end_effector!r})")
    return robot.model.getFrameId(frame)


def frame_pose(robot: RobotModel, data: pin.Data, q: Sequence[float], frame: str | None = None,
               opening_m: float | None = None) -> Transform:
    """World pose (4x4) of a frame (default: the end effector) at `q`."""
    fid = _frame_id(robot, frame)
    pin.framesForwardKinematics(robot.model, data, robot.configuration(robot.check_vector(q, limits=False), opening_m))
    return np.array(data.oMf[fid].homogeneous)


def grasp_pose(robot: RobotModel, data: pin.Data, q: Sequence[float]) -> Transform:
    """World pose of the grasp frame: FK of the end effector times `T_ee_grasp`."""
    return frame_pose(robot, data, q) @ robot.T_ee_grasp


def frame_jacobian(robot: RobotModel, data: pin.Data, q: Sequence[float], frame: str | None = None,
                   local: bool = False) -> np.ndarray:
    """6 x nq Jacobian of a frame over the planning joints (linear rows first).

    `local=False` gives it in the world-aligned frame at the frame's origin, `local=True`
    in the frame itself.
    """
    fid = _frame_id(robot, frame)
    qp = robot.configuration(robot.check_vector(q, limits=False))
    ref = pin.ReferenceFrame.LOCAL if local else pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    full = pin.computeFrameJacobian(robot.model, data, qp, fid, ref)
    cols = [robot.model.joints[j].idx_v for j in robot.joint_ids()]
    return np.array(full[:, cols])


@dataclass(frozen=True, kw_only=True)
class IkSettings:
    """Damped least-squares IK settings.

    tolerance_m / tolerance_rad: position and orientation error accepted (m, rad).
    damping: Levenberg-Marquardt damping on JJᵀ.
    max_iterations: Newton steps per start.
    max_step: largest change of any joint per step (rad or m).
    restarts: random starts tried after the seeds, at most.
    min_separation: two solutions closer than this (max-norm, rad or m) count as one.
    """

    tolerance_m: float = 1e-4
    tolerance_rad: float = 1e-3
    damping: float = 1e-6
    max_iterations: int = 100
    max_step: float = 0.5
    restarts: int = 30
    min_separation: float = 0.1

    def __post_init__(self) -> None:
        for name in ("tolerance_m", "tolerance_rad", "max_step", "min_separation", "damping"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and v >= 0) or (
                    name != "damping" and v == 0):
                raise InvalidArgumentError(name, "must be a finite number > 0 (damping: >= 0)", value=v)
        for name, lo in (("max_iterations", 1), ("restarts", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not lo <= v <= MAX_IK_ITERATIONS:
                raise InvalidArgumentError(name, f"must be an integer in [{lo}, {MAX_IK_ITERATIONS}]", value=v)


def compiled_ik(robot: RobotModel) -> _lazyprm.PoseIk:
    """The compiled IK of the grasp frame on `robot`'s chain, built once per robot (the
    model never changes). Its methods keep no state between calls, so threads may share it."""
    ik = _COMPILED.get(robot)
    if ik is None:
        world = _lazyprm.CollisionWorld()
        add_chain(world, robot)
        ee = robot.model.frames[robot.ee_frame_id]
        ik = _lazyprm.PoseIk(world, int(ee.parentJoint), np.asarray(ee.placement.homogeneous) @ robot.T_ee_grasp,
                             robot.lower, robot.upper, robot.continuous)
        _COMPILED[robot] = ik
    return ik


_COMPILED: "weakref.WeakKeyDictionary[RobotModel, _lazyprm.PoseIk]" = weakref.WeakKeyDictionary()


def _solve_from(ik: _lazyprm.PoseIk, target: Transform, q0: np.ndarray, s: IkSettings) -> np.ndarray | None:
    """Damped least squares from `q0` to the grasp frame at `target` (compiled): bounded
    joints stop at their limits, continuous ones wrap into [-π, π)."""
    return ik.solve(target, q0, s.tolerance_m, s.tolerance_rad, s.damping, s.max_step, s.max_iterations)


def solve_ik(robot: RobotModel, data: pin.Data, target: Transform, *, rng: np.random.Generator,
             reference: Sequence[float] | None = None, seeds: Sequence[Sequence[float]] = (),
             max_solutions: int = 4, settings: IkSettings = IkSettings(),
             accept: Callable[[np.ndarray], bool] | None = None) -> list[np.ndarray]:
    """Joint vectors that put the grasp frame at `target` (world), within the joint limits.

    Starts from `seeds`, then from the `reference`, then from random configurations drawn
    from `rng`, and returns up to `max_solutions` distinct solutions (that `accept`, for
    instance a collision check, lets through), nearest to `reference` first. An empty list
    means none was found within `settings.restarts` random starts.
    """
    target = check_transform(target, "target")
    if isinstance(max_solutions, bool) or not isinstance(max_solutions, (int, np.integer)) or max_solutions < 1:
        raise InvalidArgumentError("max_solutions", "must be an integer >= 1", value=max_solutions)
    if not isinstance(rng, np.random.Generator):
        raise InvalidArgumentError("rng", "must be a numpy.random.Generator", value=type(rng).__name__)
    ref = robot.q_default if reference is None else robot.check_vector(reference, "reference", limits=False)
    ik = compiled_ik(robot)
    starts = [robot.check_vector(s, "seeds", limits=False) for s in seeds] + [np.clip(ref, robot.lower, robot.upper)]
    found: list[np.ndarray] = []
    attempt = 0
    while len(found) < max_solutions and attempt < len(starts) + settings.restarts:
        q0 = starts[attempt] if attempt < len(starts) else rng.uniform(robot.lower, robot.upper)
        attempt += 1
        q = _solve_from(ik, target, q0, settings)
        if q is None or (accept is not None and not accept(q)):
            continue
        if all(np.max(np.abs(q - f)) >= settings.min_separation for f in found):
            found.append(q)
    found.sort(key=lambda q: float(np.linalg.norm(q - ref)))
    return found


def cartesian_path(robot: RobotModel, data: pin.Data, q_start: Sequence[float], displacement: Transform, *,
                   world_frame: bool = True, step_m: float = 0.005, step_rad: float = 0.05,
                   max_joint_step: float = 0.05, settings: IkSettings = IkSettings()) -> np.ndarray:
    """Joint path that moves the grasp frame along a straight line (and a uniform rotation).

    `displacement` is the rigid motion of the grasp frame, applied in the world frame
    (`T_goal = displacement @ T_start`) or, with `world_frame=False`, in the grasp frame
    (`T_goal = T_start @ displacement`). Waypoints are at most `step_m` / `step_rad` apart
    in the task space and `max_joint_step` (rad or m) in every joint; the path fails with
    `KinematicsError` on a joint jump or a joint limit, never silently.
    """
    q = robot.check_vector(q_start, "q_start")
    D = check_transform(displacement, "displacement")
    for name, value in (("step_m", step_m), ("step_rad", step_rad), ("max_joint_step", max_joint_step)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (1e-6 <= value < math.inf):
            raise InvalidArgumentError(name, "must be a finite number >= 1e-6", value=value)
    ik = compiled_ik(robot)
    T0 = ik.frame(q)
    T1 = D @ T0 if world_frame else T0 @ D
    status, path, where, k, n = ik.cartesian(q, T1, step_m, step_rad, max_joint_step, settings.tolerance_m,
                                             settings.tolerance_rad, settings.damping, settings.max_step,
                                             settings.max_iterations)
    # Where the joints move more than `max_joint_step` between two solved poses, the core
    # solves the pose halfway too (up to 4 halvings), so that every waypoint lies on the
    # line; only what is left after that is interpolated in joint space.
    if status == "no_ik":
        raise KinematicsError(f"Cartesian path: no IK solution at {where:.3f} of the way (joint limit or singularity)")
    if status == "jump":
        raise KinematicsError(f"Cartesian path: joint jump of {where:.3f} at step {k}/{n}")
    return densify(path, max_joint_step)


def densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """Insert linearly interpolated waypoints so no joint moves more than `max_step` per step."""
    path = real_array(path, "path")
    if isinstance(max_step, bool) or not isinstance(max_step, numbers.Real) or not 1e-6 <= max_step < math.inf:
        raise InvalidArgumentError("max_step", "must be a finite number >= 1e-6", value=max_step)
    if not np.all(np.isfinite(path)):
        raise InvalidArgumentError("path", "contains NaN or infinity")
    if len(path) < 2:
        return path.copy()
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(np.max(np.abs(b - a)) / max_step - 1e-12)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * (k / n))
    return np.array(out)


def translation(dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> Transform:
    """A pure translation, for `cartesian_path` displacements."""
    return make_transform((dx, dy, dz))
