"""regrasp.kinematics: FK against Pinocchio, Jacobians against finite differences, the
seeded multi-solution IK and straight-line Cartesian paths (Fetch, and the Panda whose
grasp frame is offset from its end effector)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from conftest import uniform_configs
from regrasp.collision import CollisionChecker
from regrasp.errors import InvalidArgumentError, KinematicsError
from regrasp.geometry import make_transform, rotation_angle
from regrasp.kinematics import (
    IkSettings,
    cartesian_path,
    densify,
    frame_jacobian,
    frame_pose,
    grasp_pose,
    solve_ik,
    translation,
)
from regrasp.robots import RobotModel

# The Fetch reaching over a table, gripper pointing (almost) straight down, no joint at a limit.
FETCH_REACH = np.array([0.3, 0.3, -0.2, 1.5, 1.4, -1.5, 1.5, 0.0])


def _robot(request: pytest.FixtureRequest, name: str) -> RobotModel:
    return request.getfixturevalue(name)


def _rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    return rotation_angle(a[:3, :3].T @ b[:3, :3])


# --------------------------------------------------------------------------- FK


@pytest.mark.parametrize("name", ["fetch", "panda"])
def test_frame_pose_matches_pinocchio(request: pytest.FixtureRequest, name: str) -> None:
    robot = _robot(request, name)
    data, ref = robot.model.createData(), robot.model.createData()
    for q in uniform_configs(robot, 10, seed=1):
        pin.framesForwardKinematics(robot.model, ref, robot.configuration(q))
        for frame in (robot.end_effector, robot.model.frames[-1].name):
            np.testing.assert_allclose(frame_pose(robot, data, q, frame),
                                       ref.oMf[robot.model.getFrameId(frame)].homogeneous, atol=1e-12)
        np.testing.assert_allclose(grasp_pose(robot, data, q),
                                   ref.oMf[robot.ee_frame_id].homogeneous @ robot.T_ee_grasp, atol=1e-12)


def test_frame_pose_follows_the_gripper_opening(fetch: RobotModel) -> None:
    data = fetch.model.createData()
    closed = frame_pose(fetch, data, fetch.q_default, "l_gripper_finger_link", opening_m=0.0)
    opened = frame_pose(fetch, data, fetch.q_default, "l_gripper_finger_link", opening_m=None)
    grasp = grasp_pose(fetch, data, fetch.q_default)
    # the left finger moves 5 cm along the grasp frame's -y (away from the centre)
    np.testing.assert_allclose(grasp[:3, :3].T @ (opened[:3, 3] - closed[:3, 3]), [0.0, -0.0497, 0.0], atol=1e-9)


def test_frame_pose_rejects_bad_input(fetch: RobotModel) -> None:
    data = fetch.model.createData()
    with pytest.raises(InvalidArgumentError, match="expected 8 values"):
        frame_pose(fetch, data, fetch.q_default[:7])
    with pytest.raises(InvalidArgumentError, match="NaN"):
        frame_pose(fetch, data, [math.nan] * 8)
    with pytest.raises(InvalidArgumentError, match="no frame named 'nope'"):
        frame_pose(fetch, data, fetch.q_default, "nope")


# --------------------------------------------------------------------------- Jacobian


@pytest.mark.parametrize("name", ["fetch", "panda"])
@pytest.mark.parametrize("local", [False, True], ids=["world-aligned", "local"])
def test_frame_jacobian_matches_finite_differences(request: pytest.FixtureRequest, name: str, local: bool) -> None:
    robot = _robot(request, name)
    data = robot.model.createData()
    h = 1e-6
    for q in uniform_configs(robot, 5, seed=2):
        J = frame_jacobian(robot, data, q, local=local)
        assert J.shape == (6, robot.nq)
        T = frame_pose(robot, data, q)
        numeric = np.zeros((6, robot.nq))
        for i in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[i] = h
            Tp, Tm = frame_pose(robot, data, q + dq), frame_pose(robot, data, q - dq)
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)  # world velocity of the origin
            w = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)  # world angular velocity
            numeric[:3, i], numeric[3:, i] = (T[:3, :3].T @ v, T[:3, :3].T @ w) if local else (v, w)
        np.testing.assert_allclose(J[:3], numeric[:3], atol=1e-6)  # position rows
        np.testing.assert_allclose(J[3:], numeric[3:], atol=1e-6)  # orientation rows


# --------------------------------------------------------------------------- IK


def _reachable_target(robot: RobotModel, seed: int) -> tuple[np.ndarray, np.ndarray]:
    q = uniform_configs(robot, 1, seed)[0]
    return q, grasp_pose(robot, robot.model.createData(), q)


@pytest.mark.parametrize("name", ["fetch", "panda"])
def test_solve_ik_solutions_reach_the_target_within_limits(request: pytest.FixtureRequest, name: str) -> None:
    robot = _robot(request, name)
    data = robot.model.createData()
    settings = IkSettings()
    for seed in (10, 11, 12):
        _, target = _reachable_target(robot, seed)
        reference = robot.q_default
        sols = solve_ik(robot, data, target, rng=np.random.default_rng(0), reference=reference, max_solutions=4)
        assert 1 <= len(sols) <= 4
        for q in sols:
            assert q.shape == (robot.nq,)
            assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
            reached = grasp_pose(robot, data, q)
            assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < settings.tolerance_m * 1.01
            assert _rotation_error(reached, target) < settings.tolerance_rad * 1.01
        for i in range(len(sols)):
            for j in range(i + 1, len(sols)):
                assert np.max(np.abs(sols[i] - sols[j])) >= settings.min_separation  # distinct
        distances = [np.linalg.norm(q - reference) for q in sols]
        assert distances == sorted(distances)  # nearest to the reference first


def test_solve_ik_is_deterministic_for_a_seed(fetch: RobotModel) -> None:
    _, target = _reachable_target(fetch, 20)
    runs = [solve_ik(fetch, fetch.model.createData(), target, rng=np.random.default_rng(5), max_solutions=4)
            for _ in range(2)]
    assert len(runs[0]) == len(runs[1]) >= 2
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_solve_ik_nearest_first_with_the_reference(fetch: RobotModel) -> None:
    q_true, target = _reachable_target(fetch, 21)
    sols = solve_ik(fetch, fetch.model.createData(), target, rng=np.random.default_rng(0),
                    reference=q_true, max_solutions=3)
    # starting from the reference itself finds it again, and it is the nearest
    assert np.max(np.abs(sols[0] - q_true)) < 1e-3


def test_solve_ik_accept_filters_solutions(fetch: RobotModel) -> None:
    checker = CollisionChecker(fetch, None, [])
    _, target = _reachable_target(fetch, 22)
    seen: list[np.ndarray] = []

    def accept(q: np.ndarray) -> bool:
        seen.append(q)
        return checker.is_valid(q) and q[0] > 0.2  # only solutions with the torso up

    sols = solve_ik(fetch, fetch.model.createData(), target, rng=np.random.default_rng(0), accept=accept)
    assert seen and sols
    assert all(q[0] > 0.2 and checker.is_valid(q) for q in sols)


def test_solve_ik_unreachable_target_gives_no_solution(fetch: RobotModel) -> None:
    target = make_transform((3.0, 0.0, 0.8))
    settings = IkSettings(restarts=5)
    assert solve_ik(fetch, fetch.model.createData(), target, rng=np.random.default_rng(0), settings=settings) == []


def test_solve_ik_rejects_bad_input(fetch: RobotModel) -> None:
    data, rng = fetch.model.createData(), np.random.default_rng(0)
    nan_target = make_transform((0.7, 0.0, math.nan))
    with pytest.raises(InvalidArgumentError, match="target"):
        solve_ik(fetch, data, nan_target, rng=rng)
    with pytest.raises(InvalidArgumentError, match="target"):
        solve_ik(fetch, data, np.eye(3), rng=rng)
    with pytest.raises(InvalidArgumentError, match="target"):
        solve_ik(fetch, data, [1.0, 2.0], rng=rng)
    with pytest.raises(InvalidArgumentError, match="max_solutions"):
        solve_ik(fetch, data, np.eye(4), rng=rng, max_solutions=0)
    with pytest.raises(InvalidArgumentError, match="reference"):
        solve_ik(fetch, data, np.eye(4), rng=rng, reference=[0.0] * 7)
    with pytest.raises(InvalidArgumentError, match="seeds"):
        solve_ik(fetch, data, np.eye(4), rng=rng, seeds=[[math.nan] * 8])


def test_ik_settings_validate_on_construction() -> None:
    for bad in ({"tolerance_m": 0.0}, {"tolerance_rad": math.nan}, {"max_step": -1.0}, {"min_separation": math.inf},
                {"max_iterations": 0}, {"restarts": -1}, {"damping": -1.0}):
        with pytest.raises(InvalidArgumentError):
            IkSettings(**bad)


# --------------------------------------------------------------------------- Cartesian paths


def _check_line(robot: RobotModel, path: np.ndarray, T0: np.ndarray, T1: np.ndarray) -> None:
    data = robot.model.createData()
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.05 + 1e-12  # every joint, every step
    a, b = T0[:3, 3], T1[:3, 3]
    u = (b - a) / np.linalg.norm(b - a)
    along = []
    for q in path:
        assert np.all(q >= robot.lower - 1e-12) and np.all(q <= robot.upper + 1e-12)
        p = grasp_pose(robot, data, q)[:3, 3]
        off_line = (p - a) - np.dot(p - a, u) * u
        assert np.linalg.norm(off_line) < 1e-3  # on the straight line within 1 mm
        along.append(np.dot(p - a, u))
    assert np.all(np.diff(along) > -1e-4)  # forward along it, never back
    T_end = grasp_pose(robot, data, path[-1])
    assert np.linalg.norm(T_end[:3, 3] - b) < 1e-4
    assert _rotation_error(T_end, T1) < 1e-3


@pytest.mark.parametrize("displacement", [(0.0, 0.0, -0.1), (0.1, 0.1, 0.0), (0.05, -0.08, 0.12)],
                         ids=["down-10cm", "diagonal", "up-and-over"])
def test_cartesian_path_moves_the_grasp_frame_on_a_straight_line(fetch: RobotModel, displacement: tuple) -> None:
    data = fetch.model.createData()
    T0 = grasp_pose(fetch, data, FETCH_REACH)
    D = translation(*displacement)
    path = cartesian_path(fetch, data, FETCH_REACH, D)
    np.testing.assert_array_equal(path[0], FETCH_REACH)
    assert len(path) >= math.ceil(np.linalg.norm(displacement) / 0.005)
    _check_line(fetch, path, T0, D @ T0)
    for q in path:  # a pure translation keeps the orientation
        assert _rotation_error(grasp_pose(fetch, data, q), T0) < 1e-3


def test_cartesian_path_in_the_grasp_frame_approaches_along_x(fetch: RobotModel) -> None:
    data = fetch.model.createData()
    T0 = grasp_pose(fetch, data, FETCH_REACH)
    path = cartesian_path(fetch, data, FETCH_REACH, translation(dx=0.08), world_frame=False)
    T1 = T0 @ translation(dx=0.08)
    _check_line(fetch, path, T0, T1)
    assert T1[2, 3] < T0[2, 3] - 0.07  # the gripper points down, so approaching is going down


def test_cartesian_path_leaving_the_workspace_raises(fetch: RobotModel) -> None:
    data = fetch.model.createData()
    with pytest.raises(KinematicsError, match="Cartesian path"):
        cartesian_path(fetch, data, FETCH_REACH, translation(dx=2.0))
    with pytest.raises(InvalidArgumentError):
        cartesian_path(fetch, data, FETCH_REACH[:5], translation(dz=0.1))


def test_densify_bounds_every_joint_step() -> None:
    path = np.array([[0.0, 0.0], [0.3, -0.01], [0.3, 0.2]])
    dense = densify(path, 0.05)
    assert np.max(np.abs(np.diff(dense, axis=0))) <= 0.05 + 1e-12
    np.testing.assert_array_equal(dense[0], path[0])
    np.testing.assert_array_equal(dense[-1], path[-1])
    assert any(np.allclose(row, path[1]) for row in dense)  # original waypoints kept
