"""The whole Fetch in MuJoCo (`regrasp.sim.fetch`) and timed plans executed on it (`regrasp.sim.execute`).

Model tests are quick; the executions are `slow` (a planner run of ~40 s, simulations of
~10 s). The slide is built by hand — IK to a pre-grasp above the shared can, Cartesian
lines down, sideways and up — so it tests the physics, not the planner.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("toppra")

from regrasp.errors import KinematicsError  # noqa: E402
from regrasp.geometry import pose_from_xyz_rpy, rotation_angle  # noqa: E402
from regrasp.io import load_scene  # noqa: E402
from regrasp.kinematics import cartesian_path, frame_pose, solve_ik, translation  # noqa: E402
from regrasp.robots import load_robot  # noqa: E402
from regrasp.sim.execute import simulate_plan  # noqa: E402
from regrasp.sim.fetch import build_fetch_model  # noqa: E402
from regrasp.timing import time_plan  # noqa: E402
from regrasp.trajectory import Plan, PlanStatus, Segment  # noqa: E402

from conftest import shared_path  # noqa: E402

TOP_GRASP = pose_from_xyz_rpy([0.0, 0.0, 0.10], [0.0, np.pi / 2, 0.0])
"""Fingers pointing down onto the can's upper part, closing across it."""


@pytest.fixture(scope="module")
def can():
    return load_scene(shared_path("scenes", "direct-can.json"))


def test_mujoco_fetch_has_the_planners_kinematics(can):
    """The URDF-compiled model puts gripper_link exactly where Pinocchio does."""
    import mujoco

    robot = load_robot(can.robot)
    fm = build_fetch_model(can, q=robot.q_default)
    data = mujoco.MjData(fm.model)
    pdata = robot.model.createData()
    for q in [robot.q_default, *np.random.default_rng(0).uniform(robot.lower, robot.upper, size=(3, robot.nq))]:
        data.qpos[fm.arm_qpos] = q
        mujoco.mj_forward(fm.model, data)
        T = frame_pose(robot, pdata, q)
        assert np.allclose(data.xpos[fm.gripper_body], T[:3, 3], atol=1e-9)
        assert np.allclose(data.xmat[fm.gripper_body].reshape(3, 3), T[:3, :3], atol=1e-9)
    assert np.all(fm.gains.kp > 0) and np.all(fm.gains.kv > 0)
    assert fm.model.body_subtreemass[fm.object_body] == pytest.approx(sum(p.mass for p in can.object.parts))
    lo, hi = fm.model.actuator_ctrlrange[fm.finger_act[0]]
    assert (lo, hi) == (-can.gripper.force, can.gripper.force)


def _slide_plan(spec, robot, shift_xy: tuple[float, float]) -> Plan:
    """Approach the can from above, slide it by `shift_xy` on the table, let go and back off."""
    data = robot.model.createData()
    grasp_world = spec.object.start @ TOP_GRASP
    pregrasp = translation(dz=0.08) @ grasp_world
    # the first seeded IK start whose straight moves all exist (some valid arms reach the
    # grasp with a joint so near its limit that the slide runs into it)
    for seed in range(10):
        q_pre = solve_ik(robot, data, pregrasp, rng=np.random.default_rng(seed), reference=robot.q_default)[0]
        try:
            down = cartesian_path(robot, data, q_pre, translation(dz=-0.08))
            slide = cartesian_path(robot, data, down[-1], translation(*shift_xy))
            up = cartesian_path(robot, data, slide[-1], translation(dz=0.08))
            break
        except KinematicsError:
            continue
    else:
        raise AssertionError("no IK start of the first 10 seeds makes the approach, slide and release")
    moved = translation(*shift_xy) @ spec.object.start
    return Plan(scene=spec.name, status=PlanStatus.SOLVED, joint_names=robot.planning_joints, segments=(
        Segment(mode="regrasp", action="approach", holding=False, path=down, object_pose=spec.object.start,
                grasp=TOP_GRASP),
        Segment(mode="slide", action="slide", holding=True, path=slide, grasp=TOP_GRASP),
        Segment(mode="regrasp", action="release", holding=False, path=up, object_pose=moved, grasp=TOP_GRASP),
    ))


@pytest.mark.slow
def test_a_slide_drags_the_object_across_the_table(can):
    robot = load_robot(can.robot)
    shift = (-0.08, 0.06)
    plan = time_plan(_slide_plan(can, robot, shift), robot)
    result = simulate_plan(can, plan)
    start, final = can.object.start, result.object_final
    moved = final[:3, 3] - start[:3, 3]
    assert np.linalg.norm(moved[:2] - np.array(shift)) < 0.01, moved  # it went where the hand took it
    assert abs(moved[2]) < 2e-3 and rotation_angle(start[:3, :3].T @ final[:3, :3]) < 0.05  # upright, on the table
    assert not result.dropped
    slide = result.segments[1]
    assert slide.action == "slide" and slide.max_slip_m < 5e-3 and slide.pad_patches[0] is not None
    assert result.max_tracking_error < 0.02


@pytest.mark.slow
def test_a_planned_direct_plan_places_the_object_at_its_goal(can, tmp_path):
    """`regrasp plan --timed --com oracle` on direct-can, the file read back and executed: the object
    ends at its goal, upright, never dropped, hardly turning in the hand."""
    from regrasp.check import check_plan
    from regrasp.cli import main
    from regrasp.io import read_plan

    out = tmp_path / "can.plan.json"
    assert main(["-q", "plan", str(shared_path("scenes", "direct-can.json")), "-o", str(out), "--com", "oracle",
                 "--seed", "0", "--time-limit", "120", "--timed"]) == 0
    plan = read_plan(out)
    assert all(s.time_from_start is not None for s in plan.segments) and plan.stats["duration_s"] > 0
    assert check_plan(can, plan).ok  # the limits included
    result = simulate_plan(can, plan)
    assert not result.dropped
    assert result.goal_error_m < 0.02 and result.goal_yaw_rad < 0.1
    assert result.max_tilt_in_hand_rad < 0.05
    assert [s.action for s in result.segments] == [s.action for s in plan.segments]


def test_an_untimed_plan_is_refused(can):
    from regrasp.errors import InvalidArgumentError

    robot = load_robot(can.robot)
    plan = Plan(scene=can.name, status=PlanStatus.SOLVED, joint_names=robot.planning_joints, segments=(
        Segment(mode="regrasp", action="transit", holding=False, path=robot.q_default[None],
                object_pose=can.object.start),))
    with pytest.raises(InvalidArgumentError, match="time_from_start"):
        simulate_plan(can, plan)


@pytest.mark.slow
def test_pads_hold_what_their_patch_predicts_and_more_with_more_force(can):
    """The measured holding limit is Σ μ·torsion_arm·F (to 15 %) and grows with the grip force."""
    from regrasp.sim.holding import com_grasp, measure_holding_limit, rig_scene

    weak, strong = (measure_holding_limit(rig_scene(can, force_n=f), com_grasp(can, 0.10)) for f in (25.0, 50.0))
    for m in (weak, strong):
        assert m.limit_nm is not None and not m.dropped
        assert m.patches[0] is not None and m.patches[0].torsion_arm_m > 0
        assert m.predicted_nm == pytest.approx(sum(can.object.friction * p.torsion_arm_m * m.force_n
                                                   for p in m.patches))
        assert 0.95 < m.limit_nm / m.predicted_nm < 1.15
    assert strong.limit_nm == pytest.approx(2 * weak.limit_nm, rel=0.1)
