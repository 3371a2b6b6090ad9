"""Clearance certificates (`_core/clearance.hpp`): the states a distance certificate spares
from a collision check must still be free, so every path the planner returns passes the
independent path check (which checks every state, without certificates), on every
MotionBenchMaker family and with every tree mode that steers straight segments."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import shared_path
from regrasp.io import load_query
from regrasp.motion import MotionPlanner, PlannerSettings, check_path
from regrasp.scene import Scene
from regrasp.trajectory import PathStatus

MBM = shared_path("queries", "mbm")
CASES = [("table_pick", "0002"), ("box", "0004"), ("bookshelf_small", "0004")]
# lazy trees (the default: edges checked when a route needs them), eager trees, and eager
# trees that keep the free start of a blocked extension
MODES = {
    "lazy": PlannerSettings(),
    "eager": PlannerSettings(lazy_trees=False),
    "partial": PlannerSettings(lazy_trees=False, partial_extension=True),
}


def _plan(family: str, name: str, settings: PlannerSettings, seed: int):
    query = load_query(MBM / family / f"{name}.json")
    planner = MotionPlanner(Scene.from_query(query), settings)
    result = planner.plan(query.start, query.goal, constraint=query.constraint,
                          gripper_opening_m=query.gripper_opening, time_limit_s=30.0, seed=seed)
    (manifold,) = planner._manifolds.values()
    return planner, manifold, result


@pytest.mark.parametrize("mode", sorted(MODES))
@pytest.mark.parametrize("family,name", CASES)
def test_paths_planned_with_certificates_pass_the_full_path_check(family: str, name: str, mode: str) -> None:
    planner, manifold, result = _plan(family, name, MODES[mode], seed=0)
    assert result.status is PathStatus.SOLVED, result.reason
    assert check_path(planner.scene, result.path, checker=manifold.checker) == []
    # the certificates did spare checks on the way (they are what this file tests)
    assert result.stats.clearance_certificates > 0


@pytest.mark.parametrize("mode", ["lazy", "partial"])
def test_same_seed_same_path_with_certificates(mode: str) -> None:
    first = _plan("box", "0002", MODES[mode], seed=3)[2]
    second = _plan("box", "0002", MODES[mode], seed=3)[2]
    assert first.solved and second.solved
    np.testing.assert_array_equal(first.path, second.path)
    assert first.stats.clearance_certificates == second.stats.clearance_certificates
