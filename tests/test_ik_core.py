"""The compiled IK (`_lazyprm.PoseIk`, `_core/ik.hpp`), the finger-width slab test and the
shared checker worlds: each against the Python / Pinocchio computation it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import uniform_configs
from regrasp import _lazyprm
from regrasp.collision import CollisionChecker, built_checker
from regrasp.errors import InvalidArgumentError
from regrasp.foliation.constraints import object_width_along, object_widths_along
from regrasp.geometry import make_transform, rotation_angle
from regrasp.kinematics import compiled_ik, grasp_pose
from regrasp.robots import RobotModel, load_robot
from regrasp.specs import Box, Part, RobotSpec, TableSpec, TriangleMesh
from regrasp.stages import STAGES, StageClock

FETCH_REACH = np.array([0.3, 0.3, -0.2, 1.5, 1.4, -1.5, 1.5, 0.0])


@pytest.mark.parametrize("name", ["fetch", "panda"])
def test_the_compiled_frame_is_pinocchios_grasp_frame(request: pytest.FixtureRequest, name: str) -> None:
    robot: RobotModel = request.getfixturevalue(name)
    data = robot.model.createData()
    ik = compiled_ik(robot)
    assert ik is compiled_ik(robot)  # built once per robot
    Q = uniform_configs(robot, 20, seed=3)
    for q, batch in zip(Q, ik.frames(Q)):
        np.testing.assert_allclose(ik.frame(q), grasp_pose(robot, data, q), atol=1e-12)
        np.testing.assert_array_equal(batch, ik.frame(q))


def test_a_built_in_robot_is_loaded_once_per_spec() -> None:
    a, b = load_robot(RobotSpec(name="fetch")), load_robot(RobotSpec(name="fetch"))
    assert a is b
    other = load_robot(RobotSpec(name="fetch", grasp_frame=make_transform((0.01, 0.0, 0.0))))
    assert other is not a and not np.allclose(other.T_ee_grasp, a.T_ee_grasp)


@pytest.mark.parametrize("name", ["fetch", "panda"])
def test_solve_reaches_a_reachable_pose_within_the_limits(request: pytest.FixtureRequest, name: str) -> None:
    robot: RobotModel = request.getfixturevalue(name)
    data = robot.model.createData()
    ik = compiled_ik(robot)
    rng = np.random.default_rng(5)
    solved = 0
    for q_true in uniform_configs(robot, 15, seed=7):
        target = grasp_pose(robot, data, q_true)
        for _ in range(10):
            q = ik.solve(target, rng.uniform(robot.lower, robot.upper), 1e-6, 1e-6, 1e-6, 0.5, 200)
            if q is not None:
                break
        if q is None:
            continue
        solved += 1
        reached = grasp_pose(robot, data, q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-6
        assert rotation_angle(reached[:3, :3].T @ target[:3, :3]) < 1e-6
        assert np.all(q >= robot.lower - 1e-12) and np.all(q <= robot.upper + 1e-12)
    assert solved >= 12


def test_follow_holds_the_pose_and_leans_toward_the_reference(fetch: RobotModel) -> None:
    data = fetch.model.createData()
    ik = compiled_ik(fetch)
    target = grasp_pose(fetch, data, FETCH_REACH)
    target[:3, 3] += (0.01, -0.005, 0.0)
    q = ik.follow(target, FETCH_REACH, FETCH_REACH, 30, 1e-6, 0.5, 4, 1e-5, 1e-4, 0.1, 0.0125)
    assert q is not None
    reached = grasp_pose(fetch, data, q)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-4
    assert np.max(np.abs(q - FETCH_REACH)) < 0.2
    far = make_transform((3.0, 0.0, 0.8))  # out of reach: no configuration holds it
    assert ik.follow(far, FETCH_REACH, FETCH_REACH, 30, 1e-6, 0.5, 4, 1e-5, 1e-4, 0.1, 0.0125) is None


def test_bad_arguments_name_the_field(fetch: RobotModel) -> None:
    ik = compiled_ik(fetch)
    with pytest.raises(InvalidArgumentError, match="q0"):
        ik.solve(np.eye(4), FETCH_REACH[:3], 1e-4, 1e-3, 1e-6, 0.5, 100)
    with pytest.raises(InvalidArgumentError, match="max_iterations"):
        ik.solve(np.eye(4), FETCH_REACH, 1e-4, 1e-3, 1e-6, 0.5, 0)
    with pytest.raises(InvalidArgumentError, match="target"):
        ik.solve(np.full((4, 4), np.nan), FETCH_REACH, 1e-4, 1e-3, 1e-6, 0.5, 100)
    with pytest.raises(InvalidArgumentError, match="vertices"):
        _lazyprm.slab_extents(np.zeros((3, 2)), np.eye(4)[None], 0.03, 0.01)


def test_slab_extents_match_a_numpy_reference() -> None:
    rng = np.random.default_rng(11)
    V = rng.normal(size=(500, 3)) * 0.05
    G = np.tile(np.eye(4), (40, 1, 1))
    G[:, :3, :3] = _rotations(rng, 40)
    G[:, :3, 3] = rng.normal(size=(40, 3)) * 0.02
    lo, hi = _lazyprm.slab_extents(V, G, 0.03, 0.0135)
    for k, g in enumerate(G):
        d = V - g[:3, 3]
        inside = (np.abs(d @ g[:3, 0]) <= 0.03) & (np.abs(d @ g[:3, 2]) <= 0.0135)
        if inside.any():
            proj = V[inside] @ g[:3, 1]
            assert lo[k] == pytest.approx(proj.min(), abs=1e-12) and hi[k] == pytest.approx(proj.max(), abs=1e-12)
        else:
            assert lo[k] == np.inf and hi[k] == -np.inf


def _rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    Q[np.linalg.det(Q) < 0, :, 0] *= -1
    return Q


def test_batched_widths_equal_the_single_grasp_widths() -> None:
    rng = np.random.default_rng(2)
    grid = np.stack(np.meshgrid(*[np.linspace(-0.04, 0.04, 9)] * 3), axis=-1).reshape(-1, 3)
    mesh = Part(shape=TriangleMesh(vertices=grid, faces=np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])), pose=np.eye(4), mass=0.2)
    box = Part(shape=Box(size=(0.2, 0.03, 0.03)), pose=make_transform((0.1, 0.0, 0.0)), mass=0.2)
    G = np.tile(np.eye(4), (25, 1, 1))
    G[:, :3, :3] = _rotations(rng, 25)
    G[:, :3, 3] = rng.normal(size=(25, 3)) * 0.03
    for parts in ((mesh,), (box,), (mesh, box)):
        batch = object_widths_along(parts, G)
        single = [object_width_along(parts, g) for g in G]
        np.testing.assert_allclose(batch, single, atol=1e-12)


def test_a_built_checker_answers_as_a_fresh_one(fetch: RobotModel) -> None:
    table = TableSpec(pose=make_transform((0.8, 0.0, 0.35)), size=(0.8, 1.2, 0.7))
    fresh = CollisionChecker(fetch, table, ())
    shared = built_checker(fetch, table, ())
    assert shared is not built_checker(fetch, table, ())  # a clone each time
    Q = uniform_configs(fetch, 400, seed=9)
    np.testing.assert_array_equal(fresh.world.is_valid_batch(Q), shared.world.is_valid_batch(Q))


def test_the_stage_clock_adds_up() -> None:
    clock = StageClock()
    with clock("motion"):
        pass
    with pytest.raises(KeyError):
        with clock("lunch"):
            pass
    out = clock.breakdown(1.0)
    assert set(out) == {*STAGES, "overhead"}
    assert sum(out.values()) == pytest.approx(1.0, abs=1e-3)
