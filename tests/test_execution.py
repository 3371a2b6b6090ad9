"""The closed loop: observe, plan, move, look again after every slide.

`RigidSimulation` is the robot: it moves the object rigidly with the hand, renders the
head camera on the true parts, and can slip the object at the end of a slide. The
planner only ever gets the clouds; the checks use the full scene."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from regrasp.analysis import AnalysisSettings
from regrasp.check import check_plan
from regrasp.errors import InvalidArgumentError
from regrasp.execution import GOAL_TOLERANCE_M, RigidSimulation, RunStatus, run
from regrasp.io import load_scene, run_to_dict
from regrasp.planner import RegraspSettings
from regrasp.specs import ObjectObservation

from conftest import shared_path

pytestmark = pytest.mark.slow  # every test here plans the demo scene end to end

ORACLE = RegraspSettings(analysis=AnalysisSettings(com="oracle"))
HIDDEN = shared_path("hidden", "board-mallet.json")


class _Recorder:
    """Wraps a robot and records what the loop asked of it."""

    physics = False

    def __init__(self, inner: RigidSimulation) -> None:
        self.inner = inner
        self.looks: list[np.ndarray] = []
        self.moves: list[str] = []

    def observe(self, q):
        self.looks.append(np.asarray(q).copy())
        return self.inner.observe(q)

    def execute(self, segment):
        self.moves.append(segment.action)
        self.inner.execute(segment)

    def true_object_pose(self):
        return self.inner.true_object_pose()


@pytest.mark.slow
def test_rearrange_scene_is_placed_and_the_executed_plan_checks():
    spec = load_scene(shared_path("scenes", "rearrange-bar-box.json"))
    robot = _Recorder(RigidSimulation(spec, seed=0))
    report = run(spec, robot, settings=ORACLE, seed=0, time_limit_s=300.0)
    assert report.status == RunStatus.PLACED, report.reason
    assert report.goal_error["xyz_m"] <= GOAL_TOLERANCE_M
    # the robot looked at the start and again after the slide
    assert report.observations == len(robot.looks) >= 2
    assert "slide" in robot.moves
    assert check_plan(spec, report.executed).ok, check_plan(spec, report.executed).format()
    doc = run_to_dict(report)
    assert doc["format"] == "regrasp.run/1" and doc["executed"]["format"] == "regrasp.plan/1"
    assert doc["physics"] is False and doc["dropped"] is False
    json.dumps(doc)


@pytest.mark.slow
def test_same_seed_gives_the_same_run():
    spec = load_scene(shared_path("scenes", "direct-can.json"))
    a = run(spec, RigidSimulation(spec, seed=3), settings=ORACLE, seed=3, time_limit_s=300.0)
    b = run(spec, RigidSimulation(spec, seed=3), settings=ORACLE, seed=3, time_limit_s=300.0)
    assert a.status == b.status == RunStatus.PLACED
    assert a.executed.segments == b.executed.segments


@pytest.mark.slow
def test_a_slip_in_the_slide_is_seen_and_the_object_still_reaches_the_goal():
    spec = load_scene(shared_path("scenes", "rearrange-bar-box.json"))
    robot = RigidSimulation(spec, seed=1, slip_m=0.015, slip_rad=math.radians(4.0))
    report = run(spec, robot, settings=ORACLE, seed=1, time_limit_s=400.0)
    assert report.status == RunStatus.PLACED, report.reason
    assert report.observations >= 2
    final = robot.true_object_pose()
    assert np.linalg.norm(final[:2, 3] - spec.object.goal[:2, 3]) <= GOAL_TOLERANCE_M


@pytest.mark.slow
def test_an_object_hidden_behind_a_board_is_slid_out_seen_and_placed():
    spec = load_scene(HIDDEN)
    robot = _Recorder(RigidSimulation(spec, seed=0))
    report = run(spec, robot, settings=ORACLE, seed=0, time_limit_s=400.0)
    assert report.status == RunStatus.PLACED, report.reason
    assert report.observations >= 2
    # the first plan was the reveal: a slide with a grasp on the visible handle
    assert report.plans[0].stats["purpose"] == "reveal"
    assert [s.action for s in report.plans[0].segments] == ["transit", "approach", "slide", "release"]
    assert check_plan(spec, report.executed).ok, check_plan(spec, report.executed).format()


def test_bad_robots_and_limits_are_refused():
    spec = load_scene(shared_path("scenes", "direct-can.json"))
    with pytest.raises(InvalidArgumentError, match="robot"):
        run(spec, object())  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="max_replans"):
        run(spec, RigidSimulation(spec), max_replans=-1)
    with pytest.raises(InvalidArgumentError, match="time_limit_s"):
        run(spec, RigidSimulation(spec), time_limit_s=float("nan"))
    with pytest.raises(InvalidArgumentError, match="slip_m"):
        RigidSimulation(spec, slip_m=-0.01)


def test_an_observer_that_returns_no_cloud_is_refused():
    spec = load_scene(shared_path("scenes", "direct-can.json"))

    class Blind:
        def observe(self, q):
            return np.zeros((4, 4))

        def execute(self, segment):
            raise AssertionError("nothing should move")

    with pytest.raises(InvalidArgumentError, match="observe"):
        run(spec, Blind())


def test_a_simulation_needs_the_true_parts():
    observed = load_scene(shared_path("scenes", "observed", "direct-can-observed.json"))
    with pytest.raises(InvalidArgumentError, match="parts"):
        RigidSimulation(observed)


def test_the_simulated_camera_follows_the_object():
    spec = load_scene(shared_path("scenes", "direct-can.json"))
    sim = RigidSimulation(spec, seed=0)
    view = sim.observe(np.zeros(8) + sim.scene.q_init)
    assert isinstance(view, ObjectObservation)
    centre = np.asarray(view.points).mean(axis=0)
    assert np.linalg.norm(centre[:2] - spec.object.start[:2, 3]) < 0.05


class _TurnsInTheFingers(RigidSimulation):
    """A rigid robot whose fingers turn the object `turn_rad` about the vertical through the
    grasp as they close for the first lift (as flat pads do on a face they meet at an angle)."""

    def __init__(self, spec, turn_rad: float, **kw) -> None:
        super().__init__(spec, **kw)
        self._turn = turn_rad

    def execute(self, segment):
        from regrasp.kinematics import grasp_pose

        if segment.action == "lift" and self._turn:
            at = grasp_pose(self.scene.robot, self._data, segment.path[0])[:3, 3]
            c, s = math.cos(self._turn), math.sin(self._turn)
            turn = np.eye(4)
            turn[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
            turn[:2, 3] = at[:2] - turn[:2, :2] @ at[:2]
            self._pose = turn @ self._pose
            self._turn = 0.0
        super().execute(segment)


def test_an_object_turned_by_the_closing_fingers_is_seen_where_it_lands_and_replanned():
    spec = load_scene(shared_path("scenes", "direct-cereal.json"))
    robot = _Recorder(_TurnsInTheFingers(spec, math.radians(8.0), seed=0))
    report = run(spec, robot, settings=ORACLE, seed=0, time_limit_s=400.0)
    assert report.status == RunStatus.PLACED, report.reason
    actions = [s.action for s in report.executed.segments]
    first_release = actions.index("place") + 1
    assert actions[first_release] == "release" and len(actions) > first_release + 1  # a second plan followed
    assert report.replans >= 1 and report.observations == len(robot.looks) >= 4  # start, hand, landing, ...
    final = robot.true_object_pose()
    assert np.linalg.norm(final[:2, 3] - spec.object.goal[:2, 3]) <= GOAL_TOLERANCE_M
    jumps = report.stats["observed_jumps"]
    assert jumps == [first_release]  # the release carries the pose the camera saw, 8° off the goal
    checked = check_plan(spec, report.executed)  # the seen slip is reported as such, not as a violation
    assert checked.ok and checked.observed_jumps == tuple(jumps), checked.format()


@pytest.mark.slow
def test_the_robots_own_time_does_not_count_against_the_planning_budget(monkeypatch):
    """A robot whose every motion takes 1000 s on the clock (slow physics, or a real arm)
    still gets the whole budget for its plans: the re-plan after the turn it saw in the
    hand runs, and the cereal is placed within 300 s of planning."""
    import regrasp.execution as execution

    real = execution.time.perf_counter
    offset = [0.0]

    class Clock:
        @staticmethod
        def perf_counter() -> float:
            return real() + offset[0]

    class Slow(_TurnsInTheFingers):
        def execute(self, segment):
            offset[0] += 1000.0
            super().execute(segment)

    monkeypatch.setattr(execution, "time", Clock)
    spec = load_scene(shared_path("scenes", "direct-cereal.json"))
    report = run(spec, Slow(spec, math.radians(8.0), seed=0), settings=ORACLE, seed=0, time_limit_s=300.0)
    assert offset[0] >= 1000.0 * len(report.executed.segments)
    assert report.replans >= 1 and report.status == RunStatus.PLACED, report.reason


def _turned(pose: np.ndarray, yaw_rad: float, shift_xy: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    out = pose.copy()
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ pose[:3, :3]
    out[:2, 3] += shift_xy
    return out


@pytest.mark.slow
def test_a_look_at_an_object_turned_far_from_the_plan_finds_where_it_is():
    """A slip that turns the hammer 170° (the slide lost it in the hand) is beyond the
    registration's near search, which fits it half off the model; the wide search finds it."""
    from regrasp.execution import _model, _offset, _register_on_table
    from regrasp.perception import table_plane_from_spec
    from regrasp.perception.registration import register_planar

    spec = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    robot = RigidSimulation(spec, seed=0)
    q = robot.scene.q_init.copy()
    expected = spec.object.start.copy()
    model = _model(spec, robot.observe(q), expected, table_plane_from_spec(spec.table), ORACLE)
    truth = _turned(expected, math.radians(170.0), (0.0, -0.04))
    robot._pose = truth
    view = robot.observe(q)
    near = register_planar(model, view.points, expected)
    assert near.inlier_fraction < 0.9 and _offset(near.pose, truth)[0] > 0.01
    fit = _register_on_table(model, view, expected)
    shift, turn = _offset(fit.pose, truth)
    assert shift < 0.005 and turn < math.radians(2.0) and fit.inlier_fraction > 0.95


def test_the_goal_error_is_the_yaw_from_the_goal_not_a_roll_about_the_objects_axis():
    """FORMATS: `goal_error` is the distance and the yaw from the goal. A microphone that
    rolled 0.2 rad about its own axis as it was set down lies at the goal all the same."""
    from regrasp.execution import _report

    spec = load_scene(shared_path("scenes", "direct-can.json"))

    class Rolled:
        def true_object_pose(self):
            c, s = math.cos(0.2), math.sin(0.2)
            pose = spec.object.goal.copy()
            pose[:3, :3] = pose[:3, :3] @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
            return pose

    names = RigidSimulation(spec).scene.robot.planning_joints
    report = _report(spec, Rolled(), None, [], [], 1, spec.object.goal, None, None, names, [])
    assert report.goal_error["yaw_rad"] == pytest.approx(0.0, abs=1e-9)
    assert report.goal_error["xyz_m"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.slow
def test_the_look_where_the_object_landed_keeps_the_plans_pose_unless_the_landing_fits_clearly_better():
    """A can fits at every yaw: a landing predicted 7° turned (a look in the hand cannot see
    a can's yaw either) must not make the can look placed off its goal. A hammer that
    really turned 20° in the hand is seen where it landed."""
    from regrasp.execution import _landing_fit, _model, _offset
    from regrasp.perception import table_plane_from_spec

    for name, truth_turn, landing_turn, planned_is_right in (("direct-can", 0.0, 7.0, True),
                                                              ("rearrange-hammer-far", 20.0, 20.0, False)):
        spec = load_scene(shared_path("scenes", f"{name}.json"))
        robot = RigidSimulation(spec, seed=0)
        q = robot.scene.q_init.copy()
        planned = spec.object.start.copy()
        model = _model(spec, robot.observe(q), planned, table_plane_from_spec(spec.table), ORACLE)
        truth = _turned(planned, math.radians(truth_turn), (0.0, 0.0))
        landing = _turned(planned, math.radians(landing_turn), (0.0, 0.0))
        robot._pose = truth
        fit = _landing_fit(model, robot.observe(q), planned, landing)
        shift, turn = _offset(fit, planned if planned_is_right else truth)
        assert shift < 0.005 and turn < math.radians(2.0), (name, shift, math.degrees(turn))


@pytest.mark.slow
def test_a_landing_held_on_a_level_grasp_keeps_the_plans_yaw_and_finds_the_shift():
    """A hand that held the object as planned on a level closing line cannot have turned it
    about the vertical: the look where it landed reads only where it lies (random-can and
    random-dispenser, Table I: fits 6° and 103° off re-planned objects placed on their goals)."""
    from regrasp.execution import _landing_shift, _level_grasp, _model, _offset
    from regrasp.perception import table_plane_from_spec

    spec = load_scene(shared_path("scenes", "direct-can.json"))
    robot = RigidSimulation(spec, seed=0)
    q = robot.scene.q_init.copy()
    planned = spec.object.start.copy()
    model = _model(spec, robot.observe(q), planned, table_plane_from_spec(spec.table), ORACLE)
    for shift_xy in ((0.0, 0.0), (0.015, -0.01)):
        truth = _turned(planned, 0.0, shift_xy)
        robot._pose = truth
        fit = _landing_shift(model, robot.observe(q), planned)
        shift, turn = _offset(fit, truth)
        assert shift < 0.003 and turn == pytest.approx(0.0, abs=1e-9), (shift_xy, shift)
    side, top = np.eye(4), np.eye(4)
    top[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])   # closing axis (y) made vertical
    assert _level_grasp(planned, side) and not _level_grasp(planned, top) and not _level_grasp(planned, None)
