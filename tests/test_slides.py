"""Slides a table can carry: the support rule in the compiled core, straight object motions,
the checker's support check, and the shared scenes where slides used to leave the table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import shared_path
from regrasp import _lazyprm
from regrasp.analysis import AnalysisSettings
from regrasp.check import VIOLATION_CODES, check_plan
from regrasp.collision import Situation
from regrasp.foliation.constraints import ConstraintKind, ManifoldConstraint, SupportRegion, object_pose
from regrasp.geometry import invert
from regrasp.io import load_query, load_scene
from regrasp.kinematics import grasp_pose, solve_ik
from regrasp.motion import MotionPlanner, check_path
from regrasp.planner import RegraspPlanner, RegraspSettings
from regrasp.scene import Scene
from regrasp.straight import object_travel_xy, plan_held_motion, straight_held_path
from regrasp.trajectory import PathStatus, Plan, PlanStatus, Segment


# ----------------------------------------------------------------------------- helpers


def _slide_query():
    query = load_query(shared_path("queries", "peer", "slide.json"))
    scene = Scene.from_query(query)
    planner = MotionPlanner(scene)
    start = scene.joint_vector(query.start)
    goal = scene.joint_vector(query.goal)
    return planner, query, start, goal


def _com_object(query) -> np.ndarray:
    """Any object-frame point stands in for the predicted centre of mass: its middle."""
    return np.array([0.0, 0.0, 0.02])


def _region_with_slack(planner, query, q, slack_m: float, half_m: float = 0.3) -> SupportRegion:
    """A support rectangle whose +x side passes `slack_m` beyond the COM at `q` (inside when > 0)."""
    com = _com_object(query)
    T = object_pose(planner.scene.robot, planner.data, q, query.constraint.grasp)
    c = T[:3, :3] @ com + T[:3, 3]
    return SupportRegion(com_object=tuple(com), centre_xy=(float(c[0]) + slack_m - half_m, float(c[1])),
                         axis_xy=(1.0, 0.0), half_xy=(half_m, half_m), margin_m=0.0)


def _slide_manifold(planner, query, start, support: SupportRegion | None):
    robot = planner.scene.robot
    c = ManifoldConstraint.at(ConstraintKind.SLIDE, robot, planner.data, start, query.constraint.grasp, support=support)
    return c


# ----------------------------------------------------------------------------- the core's support rule


@pytest.mark.parametrize("slack_m", [1e-3, -1e-3])
def test_core_and_pinocchio_agree_on_the_support_rule_at_its_boundary(slack_m: float) -> None:
    planner, query, start, goal = _slide_query()
    support = _region_with_slack(planner, query, start, slack_m)
    c = _slide_manifold(planner, query, start, support)
    result = planner.plan(start, goal, constraint=c, held_object=query.constraint.object, time_limit_s=2.0, seed=0)
    (manifold,) = planner._manifolds.values()
    prm = manifold.prm
    assert prm.support_slack(start) == pytest.approx(slack_m, abs=1e-9)
    assert c.support_slack(planner.scene.robot, planner.data, start) == pytest.approx(slack_m, abs=1e-9)
    projected = prm.project(start)
    if slack_m > 0:
        assert projected is not None  # on the manifold and supported: kept as it is
        np.testing.assert_allclose(projected, start, atol=1e-9)
    else:
        # a state a millimetre past the edge is refused wherever the core checks states
        assert projected is None
        assert result.status is PathStatus.INVALID_START
        assert "unsupported" in (result.reason or "")
        core = prm.plan(start, goal, 2.0, 0)
        assert core.status is PathStatus.INVALID_START and len(core.path) == 0


def test_every_planned_slide_state_keeps_the_predicted_com_inside_the_support() -> None:
    planner, query, start, goal = _slide_query()
    robot = planner.scene.robot
    grasp = query.constraint.grasp
    com = _com_object(query)
    ends = []
    for q in (start, goal):
        T = object_pose(robot, planner.data, q, grasp)
        ends.append((T[:3, :3] @ com + T[:3, 3])[:2])
    lo, hi = np.min(ends, axis=0) - 0.15, np.max(ends, axis=0) + 0.15
    support = SupportRegion(com_object=tuple(com), centre_xy=tuple(0.5 * (lo + hi)), axis_xy=(1.0, 0.0),
                            half_xy=tuple(0.5 * (hi - lo)), margin_m=0.0)
    c = _slide_manifold(planner, query, start, support)
    result = planner.plan(start, goal, constraint=c, held_object=query.constraint.object, time_limit_s=20.0, seed=0)
    assert result.solved, result.reason
    slack = [c.support_slack(robot, planner.data, q) for q in result.path]
    assert min(slack) >= 0.0
    (manifold,) = planner._manifolds.values()
    assert check_path(planner.scene, result.path, constraint=c, checker=manifold.checker) == []


def test_set_constraint_checks_every_argument_before_changing_anything() -> None:
    planner, query, start, goal = _slide_query()
    c = _slide_manifold(planner, query, start, _region_with_slack(planner, query, start, 0.05))
    result = planner.plan(start, goal, constraint=c, held_object=query.constraint.object, time_limit_s=5.0, seed=0)
    (manifold,) = planner._manifolds.values()
    prm = manifold.prm
    nodes, slack, residual = prm.roadmap_nodes, prm.support_slack(start), prm.residual(goal)
    assert result.solved and nodes > 0
    T = np.eye(4)
    bad_calls = [
        (IndexError, dict(kind=_lazyprm.UPRIGHT, body=999, T_body_object=T)),
        (ValueError, dict(kind=_lazyprm.SLIDE, body=1, T_body_object=np.eye(3))),
        (ValueError, dict(kind=_lazyprm.SLIDE, body=1, T_body_object=T, z0=math.nan)),
        (ValueError, dict(kind=_lazyprm.SLIDE, body=1, T_body_object=T, up_in_object=(0, 0, 0))),
        (ValueError, dict(kind=_lazyprm.SLIDE, body=1, T_body_object=T, support=((0, 0), (0, 0), (1, 0), (1, 1)))),
        (ValueError, dict(kind=_lazyprm.SLIDE, body=1, T_body_object=T, support=((0, 0, 0), (0, 0), (2, 0), (1, 1)))),
        (ValueError, dict(kind=_lazyprm.SLIDE, body=1, T_body_object=T, support=((0, 0, 0), (0, 0), (1, 0), (0, 1)))),
        (ValueError, dict(kind=_lazyprm.UPRIGHT, body=1, T_body_object=T, support=((0, 0, 0), (0, 0), (1, 0), (1, 1)))),
        (ValueError, dict(kind=_lazyprm.USER, user=None)),
        (ValueError, dict(kind=7)),
    ]
    for error, kwargs in bad_calls:
        kind = kwargs.pop("kind")
        with pytest.raises(error):
            prm.set_constraint(kind, **kwargs)
        # nothing changed: same manifold, same support rule, same roadmap
        assert prm.roadmap_nodes == nodes
        assert prm.support_slack(start) == slack
        assert prm.residual(goal) == residual


def test_support_region_refuses_a_margin_the_table_cannot_hold() -> None:
    spec = load_scene(shared_path("scenes", "rearrange-bar-box.json"))
    with pytest.raises(Exception, match="support_margin_m"):
        SupportRegion.on_table(spec.table, (0, 0, 0), margin_m=1.0)
    region = SupportRegion.on_table(spec.table, (0, 0, 0), margin_m=0.03)
    assert region.half_xy == pytest.approx((0.4 - 0.03, 0.7 - 0.03))
    with pytest.raises(Exception, match="support"):
        ManifoldConstraint(kind=ConstraintKind.UPRIGHT, grasp=np.eye(4), support=region)


# ----------------------------------------------------------------------------- straight object motions


def _shifted_goal(planner, query, start, dx: float, dy: float, dyaw: float) -> np.ndarray:
    robot = planner.scene.robot
    grasp = query.constraint.grasp
    T0 = object_pose(robot, planner.data, start, grasp)
    c, s = math.cos(dyaw), math.sin(dyaw)
    T1 = T0.copy()
    T1[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ T0[:3, :3]
    T1[:2, 3] += (dx, dy)
    (q1, *_) = solve_ik(robot, planner.data, T1 @ grasp, rng=np.random.default_rng(0), seeds=[start])
    return q1


def test_a_straight_slide_moves_the_object_on_the_line_between_its_ends() -> None:
    planner, query, start, _ = _slide_query()
    robot = planner.scene.robot
    grasp = query.constraint.grasp
    goal = _shifted_goal(planner, query, start, 0.08, -0.05, 0.3)
    path = straight_held_path(robot, planner.data, start, goal, grasp)
    assert path is not None
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.05 + 1e-12
    poses = np.array([object_pose(robot, planner.data, q, grasp) for q in path])
    distance = float(np.linalg.norm(poses[-1, :2, 3] - poses[0, :2, 3]))
    assert distance == pytest.approx(math.hypot(0.08, 0.05), abs=1e-4)
    assert object_travel_xy(poses) <= distance * 1.001
    # height, roll and pitch are those at the start
    c = ManifoldConstraint.at(ConstraintKind.SLIDE, robot, planner.data, start, grasp)
    assert max(c.deviation(robot, planner.data, q)[0] for q in path) < 1e-4
    assert max(c.deviation(robot, planner.data, q)[1] for q in path) < 1e-3


def test_plan_held_motion_takes_the_straight_slide_when_it_is_free() -> None:
    planner, query, start, _ = _slide_query()
    robot = planner.scene.robot
    grasp = query.constraint.grasp
    goal = _shifted_goal(planner, query, start, -0.06, 0.06, -0.2)
    c = ManifoldConstraint.at(ConstraintKind.SLIDE, robot, planner.data, start, grasp)
    result = plan_held_motion(planner, start, goal, c, held_object=query.constraint.object,
                              situation=Situation.HOLDING_ON_TABLE, time_limit_s=10.0, seed=0)
    assert result.solved
    poses = np.array([object_pose(robot, planner.data, q, grasp) for q in result.path])
    distance = float(np.linalg.norm(poses[-1, :2, 3] - poses[0, :2, 3]))
    assert object_travel_xy(poses) <= distance * 1.001
    (manifold,) = planner._manifolds.values()
    assert check_path(planner.scene, result.path, constraint=c, checker=manifold.checker) == []


def test_a_slide_the_planner_answers_is_short() -> None:
    """The peer query's own start and goal: whichever way it takes, straight or around."""
    planner, query, start, goal = _slide_query()
    robot = planner.scene.robot
    grasp = query.constraint.grasp
    c = ManifoldConstraint.at(ConstraintKind.SLIDE, robot, planner.data, start, grasp)
    result = plan_held_motion(planner, start, goal, c, held_object=query.constraint.object,
                              situation=Situation.HOLDING_ON_TABLE, time_limit_s=20.0, seed=0)
    assert result.solved, result.reason
    poses = np.array([object_pose(robot, planner.data, q, grasp) for q in result.path])
    distance = float(np.linalg.norm(poses[-1, :2, 3] - poses[0, :2, 3]))
    assert object_travel_xy(poses) <= 3.0 * (distance + 0.05)  # a box stands between: a detour
    (manifold,) = planner._manifolds.values()
    assert check_path(planner.scene, result.path, constraint=c, checker=manifold.checker) == []


# ----------------------------------------------------------------------------- the checker


def _off_edge_plan(spec, robot, n: int) -> Plan:
    """A slide that swings the object about the shoulder's vertical axis, off the table's
    front edge: height, roll and pitch stay, the centre of mass leaves the top."""
    data = robot.model.createData()
    q0 = robot.q_default.copy()
    grasp = invert(spec.object.start) @ grasp_pose(robot, data, q0)
    pan = list(robot.planning_joints).index("shoulder_pan_joint")
    path = np.repeat(q0[None], n, axis=0)
    path[:, pan] = q0[pan] - 0.04 * np.arange(n)
    seg = Segment(mode="slide", action="slide", holding=True, path=path, object_pose=None, grasp=grasp)
    return Plan(scene=spec.name, status=PlanStatus.SOLVED, joint_names=robot.planning_joints, segments=(seg,),
                stats={})


def test_check_refuses_a_slide_that_pushes_the_object_over_the_edge() -> None:
    spec = load_scene(shared_path("scenes", "rearrange-bar-box.json"))
    scene = Scene.from_spec(spec)
    robot = scene.robot
    assert "slide_unsupported" in VIOLATION_CODES
    plan = _off_edge_plan(spec, robot, 30)
    report = check_plan(spec, plan, robot=robot)
    assert not report.ok
    (found,) = report.by_code("slide_unsupported")
    # the first waypoint where the true centre of mass is past the table's edge, found here
    data = robot.model.createData()
    com = np.array([0.0, 0.0, 0.02])  # the bar's one part: its centroid
    half = 0.5 * np.asarray(spec.table.size[:2])
    off = []
    for k, q in enumerate(plan.segments[0].path):
        c = object_pose(robot, data, q, plan.segments[0].grasp)
        p = c[:3, :3] @ com + c[:3, 3] - spec.table.pose[:3, 3]
        off.append(bool(np.any(np.abs(p[:2]) > half)))
    assert any(off) and not off[0]
    assert found.waypoint_index == off.index(True)
    assert found.count == sum(off)
    (summary,) = report.segments
    assert summary.unsupported_waypoints == sum(off)
    assert summary.travel_xy_m > summary.start_to_end_xy_m > 0
    # the same swing kept short stays on the table: no support violation
    short = check_plan(spec, _off_edge_plan(spec, robot, off.index(True)), robot=robot)
    assert "slide_unsupported" not in short.codes
    assert "travel" in short.format()


# ----------------------------------------------------------------------------- the shared scenes


def _slide_metrics(spec, plan: Plan, report) -> list[tuple[float, float, int]]:
    return [(s.travel_xy_m, s.start_to_end_xy_m, s.unsupported_waypoints or 0)
            for s in report.segments if s.action == "slide"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rearrange-bar-box", "rearrange-hammer-far"])
@pytest.mark.parametrize("com", ["oracle", "geometric"])
def test_shared_scene_slides_stay_on_the_table_and_go_straight(name: str, com: str) -> None:
    """The issue's scenes: slides left the table (35 and 167 waypoints off it) and travelled
    0.74 m for 0.057 m, 4.66 m for 0.28 m. The time limit is generous because the
    intersection sampling gets a share of it, and a loaded machine starves that share
    (the plan then reports no reachable grasp at the goal); a solved plan ends early."""
    spec = load_scene(shared_path("scenes", f"{name}.json"))
    scene = Scene.from_spec(spec)
    settings = RegraspSettings(analysis=AnalysisSettings(com=com))
    plan = RegraspPlanner(scene, settings=settings).plan(seed=0, time_limit_s=300.0)
    assert plan.status is PlanStatus.SOLVED, plan.reason
    report = check_plan(spec, plan, robot=scene.robot)
    assert report.ok, report.format()
    for travel, ends, off in _slide_metrics(spec, plan, report):
        assert off == 0
        assert travel <= 1.5 * (ends + 0.05), (travel, ends)


def test_placements_keep_the_slides_support_margin() -> None:
    """One margin: the placements the analysis samples keep the predicted COM as far inside
    the table as the slides' support rule does, whatever `support_margin_m` is."""
    from regrasp.planner import RegraspSettings

    settings = RegraspSettings(support_margin_m=0.15)
    assert settings.analysis.placements.com_margin_m != 0.15
    assert settings.perception().placements.com_margin_m == 0.15
    assert RegraspSettings().perception().placements.com_margin_m == RegraspSettings().support_margin_m
