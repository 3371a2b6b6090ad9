"""The constrained LazyPRM through `MotionPlanner`: solutions that pass an independent
path check, determinism, roadmap reuse, endpoint validation, user constraints, and the
Cython boundary."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from conftest import shared_path
from regrasp import _lazyprm
from regrasp.cli import main
from regrasp.errors import InvalidArgumentError
from regrasp.foliation.constraints import ConstraintKind, ManifoldConstraint
from regrasp.io import load_query, read_path
from regrasp.motion import MotionPlanner, PlannerSettings, check_path
from regrasp.scene import Scene
from regrasp.trajectory import PathStatus

PEER = shared_path("queries", "peer")


def _planner_for(name: str) -> tuple[MotionPlanner, object]:
    query = load_query(PEER / f"{name}.json")
    return MotionPlanner(Scene.from_query(query)), query


def _only_manifold(planner: MotionPlanner):
    (manifold,) = planner._manifolds.values()
    return manifold


@pytest.mark.parametrize("name", ["unconstrained", "slide", "transfer"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_peer_queries_solve_and_pass_the_path_check(name: str, seed: int) -> None:
    planner, query = _planner_for(name)
    result = planner.plan(query.start, query.goal, constraint=query.constraint, time_limit_s=10.0, seed=seed)
    assert result.status is PathStatus.SOLVED, result.reason
    manifold = _only_manifold(planner)
    constraint = manifold.constraint if isinstance(manifold.constraint, ManifoldConstraint) else None
    assert check_path(planner.scene, result.path, constraint=constraint, checker=manifold.checker) == []
    start = planner.scene.joint_vector(query.start)
    goal = planner.scene.joint_vector(query.goal)
    np.testing.assert_allclose(result.path[0], start, atol=1e-9)
    np.testing.assert_allclose(result.path[-1], goal, atol=1e-9)
    assert result.stats.collision_checks > 0


def test_slide_keeps_the_object_height_and_tilt_at_every_waypoint() -> None:
    planner, query = _planner_for("slide")
    result = planner.plan(query.start, query.goal, constraint=query.constraint, time_limit_s=10.0, seed=3)
    assert result.solved
    c = _only_manifold(planner).constraint
    assert c.kind is ConstraintKind.SLIDE
    data = planner.scene.make_data()
    worst = max(c.deviation(planner.scene.robot, data, q) for q in result.path)
    assert worst[0] <= 2e-3 and worst[1] <= np.radians(1.0)
    # the object really moves on the table plane: its xy changes
    from regrasp.foliation.constraints import object_pose

    a = object_pose(planner.scene.robot, data, result.path[0], c.grasp)
    b = object_pose(planner.scene.robot, data, result.path[-1], c.grasp)
    assert np.linalg.norm(a[:2, 3] - b[:2, 3]) > 0.1


@pytest.mark.parametrize("name", ["unconstrained", "slide"])
def test_same_seed_gives_the_same_path(name: str) -> None:
    paths = []
    for _ in range(2):
        planner, query = _planner_for(name)
        result = planner.plan(query.start, query.goal, constraint=query.constraint, time_limit_s=20.0, seed=7)
        assert result.solved
        paths.append(result.path)
    np.testing.assert_array_equal(paths[0], paths[1])


def test_a_second_query_on_the_same_manifold_reuses_the_roadmap() -> None:
    planner, query = _planner_for("transfer")
    first = planner.plan(query.start, query.goal, constraint=query.constraint, time_limit_s=10.0, seed=0)
    second = planner.plan(query.start, query.goal, constraint=query.constraint, time_limit_s=10.0, seed=1)
    assert first.solved and second.solved
    assert planner.manifold_count == 1
    assert not first.stats.roadmap_reused and second.stats.roadmap_reused
    assert second.stats.roadmap_nodes >= first.stats.roadmap_nodes
    # a different manifold (free motion) gets its own roadmap
    planner.plan(query.start, query.start, time_limit_s=5.0, seed=0)
    assert planner.manifold_count == 2


def test_endpoints_outside_limits_in_collision_or_off_the_manifold_are_reported() -> None:
    planner, query = _planner_for("slide")
    robot = planner.scene.robot
    start = planner.scene.joint_vector(query.start)
    goal = planner.scene.joint_vector(query.goal)

    outside = start.copy()
    outside[0] = robot.upper[0] + 0.1
    r = planner.plan(outside, goal, constraint=query.constraint, seed=0)
    assert r.status is PathStatus.INVALID_START and "torso_lift_joint" in r.reason

    off = goal.copy()
    off[2] += 0.2  # shoulder lift: the held box leaves the slide plane
    r = planner.plan(start, off, constraint=query.constraint, seed=0)
    assert r.status is PathStatus.INVALID_GOAL and "off the slide manifold" in r.reason

    free, free_query = _planner_for("unconstrained")
    folded = free.scene.joint_vector(free_query.start).copy()
    folded[2] = 1.5  # shoulder lift down onto the table
    folded[4] = 0.0
    folded[1] = 0.0
    assert not free.fresh_checker().is_valid(folded), "the folded arm should be in collision with the table"
    r = free.plan(free_query.start, folded, seed=0)
    assert r.status is PathStatus.INVALID_GOAL and "collision" in r.reason


def test_bad_arguments_raise_at_entry() -> None:
    planner, query = _planner_for("unconstrained")
    good = planner.scene.joint_vector(query.start)
    with pytest.raises(InvalidArgumentError, match="start"):
        planner.plan(np.full(8, np.nan), good)
    with pytest.raises(InvalidArgumentError, match="goal"):
        planner.plan(good, good[:5])
    with pytest.raises(InvalidArgumentError, match="unknown joint"):
        planner.plan({"elbow": 0.1}, good)
    with pytest.raises(InvalidArgumentError, match="time_limit_s"):
        planner.plan(good, good, time_limit_s=-1.0)
    with pytest.raises(InvalidArgumentError, match="seed"):
        planner.plan(good, good, seed=-3)
    with pytest.raises(InvalidArgumentError, match="max_step"):
        PlannerSettings(max_step=0.2)
    with pytest.raises(InvalidArgumentError, match="k_neighbors"):
        PlannerSettings(k_neighbors=0)


def test_a_tiny_time_limit_is_honoured_with_a_timeout() -> None:
    planner, query = _planner_for("slide")
    result = planner.plan(query.start, query.goal, constraint=query.constraint, time_limit_s=1e-6, seed=0)
    assert result.status is PathStatus.TIMEOUT
    assert len(result.path) == 0 and result.reason


class TorsoFixed:
    """A user constraint in Python: the torso stays at its start height."""

    def __init__(self, nq: int, height: float) -> None:
        self.nq, self.dim, self.height = nq, 1, height

    def residual(self, q: np.ndarray) -> np.ndarray:
        return np.array([q[0] - self.height])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        J = np.zeros((1, self.nq))
        J[0, 0] = 1.0
        return J


def test_a_python_user_constraint_is_held_along_the_path() -> None:
    planner, query = _planner_for("unconstrained")
    goal = planner.scene.joint_vector(query.goal)
    start = planner.scene.joint_vector(query.start).copy()
    start[0] = goal[0]  # the tuck with the torso at the goal's height
    constraint = TorsoFixed(planner.scene.robot.nq, float(goal[0]))
    result = planner.plan(start, goal, constraint=constraint, time_limit_s=20.0, seed=0)
    assert result.solved, result.reason
    assert np.max(np.abs(result.path[:, 0] - start[0])) < 1e-4
    assert np.max(np.abs(np.diff(result.path, axis=0))) <= 0.05 + 1e-9

    class Broken(TorsoFixed):
        def residual(self, q: np.ndarray) -> np.ndarray:
            return np.zeros(3)  # wrong shape

    with pytest.raises(ValueError, match="user constraint returned"):
        planner.plan(start, goal, constraint=Broken(planner.scene.robot.nq, float(start[0])), time_limit_s=2.0)


def test_the_compiled_planner_checks_its_arguments() -> None:
    planner, query = _planner_for("unconstrained")
    world = planner.fresh_checker().world
    robot = planner.scene.robot
    with pytest.raises(ValueError, match="lower: expected 8"):
        _lazyprm.LazyPRM(world, robot.lower[:3], robot.upper, PlannerSettings())
    with pytest.raises(ValueError, match="lower: must be <= upper"):
        _lazyprm.LazyPRM(world, robot.upper, robot.lower, PlannerSettings())
    prm = _lazyprm.LazyPRM(world, robot.lower, robot.upper, PlannerSettings())
    q = planner.scene.joint_vector(query.start)
    with pytest.raises(ValueError, match="NaN"):
        prm.plan(np.full(8, np.nan), q, 1.0, 0)
    with pytest.raises(ValueError, match="expected 8"):
        prm.plan(q[:4], q, 1.0, 0)
    with pytest.raises(ValueError, match="time_limit_s"):
        prm.plan(q, q, 0.0, 0)
    with pytest.raises(InvalidArgumentError, match="^kind: "):
        prm.set_constraint(9)
    with pytest.raises(IndexError, match="body"):
        prm.set_constraint(_lazyprm.SLIDE, body=999, T_body_object=np.eye(4))
    with pytest.raises(ValueError, match="4x4"):
        prm.set_constraint(_lazyprm.SLIDE, body=1, T_body_object=np.eye(3))
    with pytest.raises(ValueError, match="user constraint needs"):
        prm.set_constraint(_lazyprm.USER, user=None)
    # an unchecked start in collision is reported by the core, not planned through
    core = prm.plan(q, q, 1.0, 0)
    assert core.status is PathStatus.SOLVED and core.solved and len(core.path) >= 1
    assert core.stats.searches >= 1 and core.stats.roadmap_nodes >= 1


def test_the_core_plans_with_exactly_the_settings_it_is_given() -> None:
    """`PlannerSettings` is the one definition of the defaults: the core has none of its own
    and receives every field, as given, in one struct (read back here)."""
    planner, _ = _planner_for("unconstrained")
    robot = planner.scene.robot
    world = planner.fresh_checker().world
    for settings in (PlannerSettings(), PlannerSettings(shortcut_rounds=3, unknown_edge_factor=1.5, local_fraction=0.0)):
        prm = _lazyprm.LazyPRM(world, robot.lower, robot.upper, settings)
        assert prm.settings == pytest.approx(asdict(settings)) and set(prm.settings) == set(asdict(settings))
    with pytest.raises(TypeError):
        _lazyprm.LazyPRM(world, robot.lower, robot.upper)  # type: ignore[call-arg]
    planner.plan(planner.scene.q_init, planner.scene.q_init, time_limit_s=5.0, seed=0)
    (manifold,) = planner._manifolds.values()
    assert manifold.prm.settings == pytest.approx(asdict(planner.settings))


def test_the_core_answers_a_typed_status_for_each_way_a_query_ends() -> None:
    """The core's own end checks (a caller may skip them) answer INVALID_START / INVALID_GOAL
    with an empty path, a solved query answers SOLVED with a path from start to goal, and
    every answer carries its stats; no answer is a bare string."""
    planner, query = _planner_for("unconstrained")
    robot = planner.scene.robot
    checker = planner.fresh_checker()
    prm = _lazyprm.LazyPRM(checker.world, robot.lower, robot.upper, PlannerSettings())
    q0, q1 = planner.scene.joint_vector(query.start), planner.scene.joint_vector(query.goal)
    rng = np.random.default_rng(0)
    bad = next(q for q in (rng.uniform(robot.lower, robot.upper) for _ in range(1000)) if not checker.is_valid(q))
    for start, goal, status in ((bad, q1, PathStatus.INVALID_START), (q0, bad, PathStatus.INVALID_GOAL)):
        core = prm.plan(start, goal, 5.0, 0)
        assert core.status is status and not core.solved
        assert core.path.shape == (0, robot.nq) and core.stats.searches == 0
    core = prm.plan(q0, q1, 30.0, 0)
    assert core.status is PathStatus.SOLVED and core.solved
    np.testing.assert_allclose(core.path[[0, -1]], [q0, q1], atol=1e-9)
    assert check_path(planner.scene, core.path, checker=checker) == []
    assert core.stats.collision_checks > 0 and core.stats.planning_time_s > 0


def test_cli_motion_writes_a_path_file(tmp_path: Path) -> None:
    out = tmp_path / "slide.path.json"
    assert main(["-q", "motion", str(PEER / "slide.json"), "-o", str(out), "--time-limit", "10"]) == 0
    result = read_path(out)
    assert result.status is PathStatus.SOLVED
    assert result.joint_names[0] == "torso_lift_joint"
    assert np.max(np.abs(np.diff(result.path, axis=0))) <= 0.05 + 1e-9
