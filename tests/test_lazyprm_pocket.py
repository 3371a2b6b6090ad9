"""The LazyPRM on goals in a narrow pocket (MotionBenchMaker bookshelf pre-grasps): the
Cartesian escape out of the shelf, local tree growth, seeded determinism, the time limit,
and a repeated query answered from the roadmap without new vertices."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import shared_path
from regrasp import _lazyprm
from regrasp.errors import InvalidArgumentError
from regrasp.io import load_query
from regrasp.motion import MotionPlanner, PlannerSettings, check_path
from regrasp.scene import Scene
from regrasp.trajectory import PathStatus

SHELF = shared_path("queries", "mbm", "bookshelf_small")
PEER = shared_path("queries", "peer")


def _shelf(name: str, settings: PlannerSettings = PlannerSettings()):
    query = load_query(SHELF / f"{name}.json")
    return MotionPlanner(Scene.from_query(query), settings), query


def _plan(planner: MotionPlanner, query, seed: int, time_limit_s: float = 30.0):
    return planner.plan(query.start, query.goal, constraint=query.constraint, gripper_opening_m=query.gripper_opening,
                        time_limit_s=time_limit_s, seed=seed)


def _checked(planner: MotionPlanner, query, result) -> list[str]:
    (manifold,) = planner._manifolds.values()
    return check_path(planner.scene, result.path, checker=manifold.checker)


@pytest.mark.parametrize("name", ["0011", "0016"])
def test_a_goal_deep_in_the_shelf_is_reached_and_the_path_passes_the_check(name: str) -> None:
    # both goals sit with the forearm inside the shelf: the approach-axis escape (joints at
    # a limit held, roll about the approach axis free) carries the goal tree out
    planner, query = _shelf(name)
    result = _plan(planner, query, seed=0)
    assert result.status is PathStatus.SOLVED, result.reason
    assert _checked(planner, query, result) == []
    np.testing.assert_allclose(result.path[0], planner.scene.joint_vector(query.start), atol=1e-9)
    np.testing.assert_allclose(result.path[-1], planner.scene.joint_vector(query.goal), atol=1e-9)


def test_the_escape_and_local_growth_can_be_turned_off_and_the_planner_still_answers() -> None:
    planner, query = _shelf("0003", PlannerSettings(escape_distance_m=0.0, local_fraction=0.0))
    result = _plan(planner, query, seed=1)
    assert result.status is PathStatus.SOLVED, result.reason
    assert _checked(planner, query, result) == []


def test_same_seed_same_path_in_the_shelf() -> None:
    paths = []
    for _ in range(2):
        planner, query = _shelf("0010")
        result = _plan(planner, query, seed=5)
        assert result.solved, result.reason
        paths.append(result.path)
    np.testing.assert_array_equal(paths[0], paths[1])


def test_a_tiny_time_limit_in_the_shelf_times_out_without_a_path() -> None:
    planner, query = _shelf("0013")
    result = _plan(planner, query, seed=0, time_limit_s=1e-3)
    assert result.status is PathStatus.TIMEOUT
    assert len(result.path) == 0


@pytest.mark.parametrize("name", ["unconstrained", "slide", "transfer"])
def test_a_repeated_query_reuses_its_ends_and_its_proven_route(name: str) -> None:
    # the ends of the first query are roadmap vertices now: the same query again adds no
    # vertex and follows the absorbed (already checked, shortcut) path
    query = load_query(PEER / f"{name}.json")
    planner = MotionPlanner(Scene.from_query(query))
    first = _plan(planner, query, seed=0, time_limit_s=10.0)
    second = _plan(planner, query, seed=1, time_limit_s=10.0)
    assert first.solved and second.solved
    assert second.stats.roadmap_nodes == first.stats.roadmap_nodes
    assert second.stats.samples == 0
    assert first.path.shape == second.path.shape
    np.testing.assert_allclose(first.path, second.path, rtol=0, atol=1e-12)
    assert _checked(planner, query, second) == []


def test_a_second_query_between_other_ends_on_the_same_manifold_still_solves() -> None:
    query = load_query(PEER / "unconstrained.json")
    planner = MotionPlanner(Scene.from_query(query))
    first = _plan(planner, query, seed=0, time_limit_s=10.0)
    assert first.solved
    middle = first.path[len(first.path) // 2]
    back = planner.plan(middle, query.start, gripper_opening_m=query.gripper_opening, time_limit_s=10.0, seed=2)
    assert back.solved and back.stats.roadmap_reused
    assert _checked(planner, query, back) == []
    np.testing.assert_allclose(back.path[0], middle, atol=1e-9)


def test_local_fraction_is_validated() -> None:
    with pytest.raises(InvalidArgumentError, match="local_fraction"):
        PlannerSettings(local_fraction=1.5)
    with pytest.raises(InvalidArgumentError, match="local_fraction"):
        PlannerSettings(local_fraction=float("nan"))


def test_the_compiled_planner_rejects_a_bad_local_fraction() -> None:
    query = load_query(PEER / "unconstrained.json")
    planner = MotionPlanner(Scene.from_query(query))
    robot = planner.scene.robot
    from dataclasses import asdict
    from types import SimpleNamespace

    values = SimpleNamespace(**asdict(PlannerSettings()) | {"local_fraction": -0.1})
    with pytest.raises(ValueError, match="local_fraction"):
        _lazyprm.LazyPRM(planner.fresh_checker().world, robot.lower, robot.upper, values)


def test_a_cleared_roadmap_drops_the_links_a_solved_query_left_for_the_next() -> None:
    # a solved query leaves its trees' vertices for the next query to link; once the
    # roadmap is cleared, those vertex ids name nothing, and the next query must not use them
    planner, query = _shelf("0010")
    first = _plan(planner, query, seed=0)
    assert first.solved and first.core_stats.tree_nodes > 2
    (manifold,) = planner._manifolds.values()
    manifold.prm.clear()
    assert manifold.prm.roadmap_nodes == 0
    again = _plan(planner, query, seed=1)
    assert again.status is PathStatus.SOLVED, again.reason
    assert _checked(planner, query, again) == []


def test_domain_factor_is_validated() -> None:
    with pytest.raises(InvalidArgumentError, match="domain_factor"):
        PlannerSettings(domain_factor=-1.0)
    with pytest.raises(InvalidArgumentError, match="domain_factor"):
        PlannerSettings(domain_factor=float("nan"))


def test_the_dynamic_domain_drops_samples_without_checking_them() -> None:
    # in the shelf, tree vertices facing a board get a dynamic domain: uniform samples far
    # from them are dropped unchecked, so the trees draw more samples per tree-state check
    # than without it; both paths pass the check
    per_check = {}
    for factor in (0.0, 4.0):
        planner, query = _shelf("0007", PlannerSettings(domain_factor=factor))
        result = _plan(planner, query, seed=0)
        assert result.status is PathStatus.SOLVED, result.reason
        assert _checked(planner, query, result) == []
        core = result.core_stats
        per_check[factor] = core.samples / core.checks_by_purpose["tree_states"]
    assert per_check[4.0] > per_check[0.0]


def test_same_seed_same_path_with_the_dynamic_domain_off() -> None:
    paths = []
    for _ in range(2):
        planner, query = _shelf("0010", PlannerSettings(domain_factor=0.0))
        result = _plan(planner, query, seed=5)
        assert result.solved, result.reason
        paths.append(result.path)
    np.testing.assert_array_equal(paths[0], paths[1])
