"""Where a query's collision checks go (`CoreStats.checks_by_purpose`), and the midpoint
probes of a route's unchecked edges: the accounts add up, a probed plan keeps every path
rule and its seed's determinism, and probing can be turned off."""

from __future__ import annotations

import pytest

from regrasp.errors import InvalidArgumentError
from regrasp.motion import PlannerSettings, check_path
from regrasp.trajectory import PathStatus
from test_clearance import _plan as plan_mbm  # one MotionBenchMaker query on a fresh planner

PURPOSES = {"ends", "route_used", "route_free", "route_blocked", "tree_states", "grow", "escape", "shortcut"}


def _solve(family: str, name: str, settings: PlannerSettings, seed: int):
    planner, manifold, result = plan_mbm(family, name, settings, seed)
    return result, check_path(planner.scene, result.path, checker=manifold.checker)


@pytest.mark.parametrize("probe", [True, False])
@pytest.mark.parametrize(("family", "name"), [("table_pick", "0001"), ("box", "0002"), ("bookshelf_small", "0004")])
def test_checks_by_purpose_add_up_and_the_path_passes_the_check(family: str, name: str, probe: bool) -> None:
    result, problems = _solve(family, name, PlannerSettings(probe_midpoints=probe), seed=1)
    assert result.status is PathStatus.SOLVED, result.reason
    assert problems == []
    core = result.core_stats
    assert set(core.checks_by_purpose) == PURPOSES
    assert all(n >= 0 for n in core.checks_by_purpose.values())
    assert sum(core.checks_by_purpose.values()) == core.collision_checks == result.stats.collision_checks
    assert core.checks_by_purpose["ends"] == 2
    assert core.checks_by_purpose["route_used"] > 0  # the path's own edges were checked


def test_same_seed_same_path_with_probes() -> None:
    first, _ = _solve("bookshelf_small", "0002", PlannerSettings(), seed=3)
    second, _ = _solve("bookshelf_small", "0002", PlannerSettings(), seed=3)
    assert first.solved and second.solved
    assert first.path.tobytes() == second.path.tobytes()


def test_probe_midpoints_must_be_a_bool() -> None:
    with pytest.raises(InvalidArgumentError, match="probe_midpoints"):
        PlannerSettings(probe_midpoints=1)
