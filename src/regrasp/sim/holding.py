"""Measure the holding limit the simulated Fetch pads really give.

FORMATS.md's `gripper.max_holding_torque` is a number a scene states; the pads of
`regrasp.sim.fetch` have a contact model of their own (patch size, μ). This module
measures what those pads hold: the Fetch grasps the object from above with its closing
axis horizontal, lifts it 5 cm off the table, and then an external couple about the
closing axis grows at `rate` N·m/s on top of gravity's own torque (equivalently:
gravity's torque about the closing axis is increased) until the object turns in the
hand by `TURN_RAD`. The limit is the total torque about the closing axis at that
moment. Deterministic: no random choice is made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InvalidArgumentError, KinematicsError
from ..geometry import Transform, pose_from_xyz_rpy, rotation_angle
from ..grasps import GRAVITY_M_S2
from ..specs import SceneSpec
from ..trajectory import Plan, PlanStatus, Segment
from .pads import PadPatch

TURN_RAD = 0.02
"""The object has turned (the grip slips) once it rotates this far in the hand."""
LIFT_M = 0.05
RAMP_S = 4.0
"""The couple grows from 0 to `ramp_to_nm` over this time."""
TOP_DOWN = (0.0, math.pi / 2, 0.0)
"""Grasp-frame rpy in the object frame for fingers pointing down (x along −z)."""


@dataclass(frozen=True, kw_only=True)
class HoldingMeasurement:
    """What one holding-limit measurement found.

    `limit_nm` is the torque about the closing axis (gravity's plus the applied couple)
    at which the object turned by `TURN_RAD` (None: it did not turn up to `ramp_to_nm`);
    `predicted_nm` the contact model's nominal limit Σ μ·torsion_arm·F over the two pads
    (`pads.PadPatch`); `gravity_nm` gravity's own torque about the axis at the start.
    """

    force_n: float
    limit_nm: float | None
    predicted_nm: float
    gravity_nm: float
    ramp_to_nm: float
    patches: tuple[PadPatch | None, PadPatch | None]
    dropped: bool


def rig_scene(spec: SceneSpec, *, xy: tuple[float, float] = (0.72, 0.0), force_n: float | None = None) -> SceneSpec:
    """`spec` with its object resting upright at `xy` (yaw 0), no obstacles and grip force `force_n`."""
    start = np.asarray(spec.object.start, dtype=float)
    pose = pose_from_xyz_rpy([xy[0], xy[1], start[2, 3]], [0.0, 0.0, 0.0])
    gripper = spec.gripper if force_n is None else replace(spec.gripper, force=float(force_n))
    return replace(spec, obstacles=(), object=replace(spec.object, start=pose, goal=pose), gripper=gripper)


def lift_plan(spec: SceneSpec, grasp: Transform) -> Plan:
    """Approach `grasp` from 8 cm above, close, lift `LIFT_M` straight up (timed)."""
    from ..kinematics import cartesian_path, solve_ik, translation  # noqa: PLC0415
    from ..robots import load_robot  # noqa: PLC0415
    from ..timing import time_plan  # noqa: PLC0415

    robot = load_robot(spec.robot)
    data = robot.model.createData()
    target = spec.object.start @ grasp
    found = solve_ik(robot, data, translation(dz=0.08) @ target, rng=np.random.default_rng(0),
                     reference=robot.q_default)
    if not found:
        raise KinematicsError("no IK solution above the grasp: move the object (rig_scene xy)")
    down = cartesian_path(robot, data, found[0], translation(dz=-0.08))
    up = cartesian_path(robot, data, down[-1], translation(dz=LIFT_M))
    plan = Plan(scene=spec.name, status=PlanStatus.SOLVED, joint_names=robot.planning_joints, segments=(
        Segment(mode="regrasp", action="approach", holding=False, path=down, object_pose=spec.object.start,
                grasp=grasp),
        Segment(mode="transfer", action="lift", holding=True, path=up, grasp=grasp)))
    return time_plan(plan, robot)


def measure_holding_limit(spec: SceneSpec, grasp: Transform, *, ramp_to_nm: float | None = None) -> HoldingMeasurement:
    """Grasp, lift and twist (module docstring); `ramp_to_nm` defaults to 3× the predicted limit."""
    from ..perception import true_center_of_mass  # noqa: PLC0415
    from .execute import PhysicsRun  # noqa: PLC0415
    from .fetch import build_fetch_model  # noqa: PLC0415

    plan = lift_plan(spec, grasp)
    fm = build_fetch_model(spec, q=plan.segments[0].path[0])
    run = PhysicsRun(spec, plan, fm)
    run.start()
    approach, lift = plan.segments
    run.track(np.asarray(approach.path), np.asarray(approach.time_from_start))
    patches = run.close()
    mu, force = float(spec.object.friction), float(spec.gripper.force)
    predicted = sum(mu * p.torsion_arm_m * force for p in patches if p is not None)
    run.track(np.asarray(lift.path), np.asarray(lift.time_from_start))
    run.hold(0.3)
    top = ramp_to_nm if ramp_to_nm is not None else 3.0 * max(predicted, 1e-3)
    if not (math.isfinite(top) and top > 0):
        raise InvalidArgumentError("ramp_to_nm", "must be a positive torque (N·m)", value=ramp_to_nm)
    axis = run.gripper_pose()[:3, 1]
    com_local = true_center_of_mass(spec.object)
    mass = float(spec.object.mass)

    def gravity_about_axis() -> float:
        T_o, T_g = run.object_pose(), run.gripper_pose()
        lever = T_o[:3, :3] @ com_local + T_o[:3, 3] - T_g[:3, 3]
        return float(np.cross(lever, np.array([0.0, 0.0, -GRAVITY_M_S2 * mass])) @ axis)

    reference = run.in_hand()
    gravity0 = gravity_about_axis()
    sign = 1.0 if gravity0 >= 0 else -1.0  # the couple adds to gravity's torque
    n = int(round(RAMP_S / run.dt))
    limit = None
    for k in range(1, n + 1):
        couple = sign * top * k / n
        run.data.xfrc_applied[fm.object_body, 3:6] = couple * axis
        run.step()
        if k % run.observe_every == 0:
            turned = rotation_angle(reference[:3, :3].T @ run.in_hand()[:3, :3])
            if turned > TURN_RAD:
                limit = abs(couple + gravity_about_axis())
                break
    run.data.xfrc_applied[fm.object_body] = 0.0
    slip = np.linalg.norm(run.in_hand()[:3, 3] - reference[:3, 3])
    return HoldingMeasurement(force_n=force, limit_nm=limit, predicted_nm=float(predicted), gravity_nm=abs(gravity0),
                              ramp_to_nm=float(top), patches=patches, dropped=bool(slip > 0.03))


def com_grasp(spec: SceneSpec, height_m: float) -> Transform:
    """A top-down grasp over the true centre of mass (x, y), its origin `height_m` above the object frame."""
    from ..perception import true_center_of_mass  # noqa: PLC0415

    c = true_center_of_mass(spec.object)
    return pose_from_xyz_rpy([c[0], c[1], height_m], TOP_DOWN)


__all__ = ["HoldingMeasurement", "com_grasp", "lift_plan", "measure_holding_limit", "rig_scene"]
