"""regrasp.check: plans built by hand with regrasp's own kinematics, then broken one
promise at a time, so each violation code is shown to fire alone.

Two scenes: the shared `direct-can` as it is (a transit plan from the tuck), and a
variant whose `q_init` is a pre-grasp above the can and whose goal is the can's start,
where a whole pick-and-place (approach, lift, place, release) fits in a few Cartesian
paths. Every IK call is seeded.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import shared_path
from regrasp.check import VIOLATION_CODES, CheckReport, check_files, check_plan
from regrasp.errors import InvalidArgumentError, SceneError
from regrasp.foliation.constraints import object_pose
from regrasp.geometry import Transform, make_transform, rpy_to_matrix
from regrasp.io import load_scene, plan_to_dict, write_plan
from regrasp.kinematics import cartesian_path, frame_pose, solve_ik, translation
from regrasp.robots import RobotModel, load_robot
from regrasp.scene import Scene
from regrasp.specs import Obstacle, Part, SceneSpec, Sphere
from regrasp.trajectory import Plan, Segment

GRASP = make_transform((0.0, 0.0, 0.10), rpy_to_matrix((0.0, math.pi / 2, 0.0)))
"""Top-down grasp of the can, 10 cm above its bottom: fingers down, closing along y."""
STATS = {"com_estimate": [0.0, 0.0, 0.061], "mass": 0.35}
"""The can's true centre of mass and mass, as a perfect predictor would record them."""
WRIST_ROLL = 7


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def can() -> SceneSpec:
    return load_scene(shared_path("scenes", "direct-can.json"))


@pytest.fixture(scope="module")
def tuck_robot(can: SceneSpec) -> RobotModel:
    return load_robot(can.robot)


@dataclasses.dataclass(frozen=True)
class Pick:
    """The pick-and-place scene: its spec, its robot (q_init = the pre-grasp) and a data workspace."""

    spec: SceneSpec
    robot: RobotModel

    def path(self, q: np.ndarray, displacement: Transform, *, world: bool = True) -> np.ndarray:
        return cartesian_path(self.robot, self.robot.model.createData(), q, displacement, world_frame=world)

    def held_pose(self, q: np.ndarray, grasp: Transform = GRASP) -> Transform:
        return object_pose(self.robot, self.robot.model.createData(), q, grasp)

    def check(self, plan: Plan, spec: SceneSpec | None = None, **kw) -> CheckReport:
        return check_plan(spec or self.spec, plan, robot=self.robot, **kw)


@pytest.fixture(scope="module")
def pick(can: SceneSpec, tuck_robot: RobotModel) -> Pick:
    """`direct-can` with q_init 10 cm above the top-down grasp and the goal at the start."""
    start = can.object.start
    pre_grasp = translation(dz=0.10) @ start @ GRASP
    checker = Scene.from_spec(can, robot=tuck_robot).make_checker()
    margin = np.full(tuck_robot.nq, 0.2)
    margin[0] = 0.02  # the torso travels 0.386 m in all

    def roomy(q: np.ndarray) -> bool:
        """Collision-free and clear of the limits, so Cartesian paths from it do not stall."""
        inside = np.all(q - tuck_robot.lower > margin) and np.all(tuck_robot.upper - q > margin)
        return bool(inside) and checker.is_valid(q)

    solutions = solve_ik(tuck_robot, tuck_robot.model.createData(), pre_grasp, rng=np.random.default_rng(0),
                         reference=tuck_robot.q_default, accept=roomy, max_solutions=1)
    assert solutions, "no collision-free pre-grasp above the can"
    q_init = dict(zip(tuck_robot.planning_joints, solutions[0].tolist()))
    spec = dataclasses.replace(can, robot=dataclasses.replace(can.robot, q_init=q_init),
                               object=dataclasses.replace(can.object, goal=start))
    return Pick(spec, load_robot(spec.robot))


def _plan(spec: SceneSpec, segments: list[Segment], stats: dict | None = None) -> Plan:
    return Plan(scene=spec.name, status="solved", joint_names=spec.robot.planning_joints,
                segments=tuple(segments), stats=stats if stats is not None else {})


def _seg(action: str, path: np.ndarray, *, object_pose: Transform | None = None,
         grasp: Transform | None = GRASP, mode: str | None = None) -> Segment:
    modes = {"transit": "regrasp", "approach": "regrasp", "release": "regrasp", "slide": "slide"}
    holding = action not in ("transit", "approach", "release")
    return Segment(mode=mode or modes.get(action, "transfer"), action=action, holding=holding, path=path,
                   object_pose=None if holding else object_pose, grasp=grasp)


def _pick_segments(pick: Pick, lift: Transform = translation(dz=0.05), place: Transform | None = None, *,
                   world: bool = True) -> list[Segment]:
    """approach (down 10 cm), lift, place (the inverse of the lift by default), release (up 10 cm)."""
    start = pick.spec.object.start
    approach = pick.path(pick.robot.q_default, translation(dz=-0.10))
    up = pick.path(approach[-1], lift, world=world)
    down = pick.path(up[-1], np.linalg.inv(lift) if place is None else place, world=world)
    release = pick.path(down[-1], translation(dz=0.10))
    return [_seg("approach", approach, object_pose=start), _seg("lift", up), _seg("place", down),
            _seg("release", release, object_pose=pick.held_pose(down[-1]))]


def _transit_path(robot: RobotModel, joint: int = 1, delta: float = -0.3, steps: int = 10) -> np.ndarray:
    """From q_init, one joint moved by `delta` in equal steps (shoulder pan by default)."""
    path = np.repeat(robot.q_default[None], steps + 1, axis=0)
    path[:, joint] += np.linspace(0.0, delta, steps + 1)
    return path


def _transit_plan(can: SceneSpec, path: np.ndarray, **kw) -> Plan:
    return _plan(can, [_seg("transit", path, object_pose=can.object.start, grasp=None, **kw)])


# ----------------------------------------------------------------------------- transit plans


def test_transit_from_tuck_only_misses_the_goal(can, tuck_robot):
    report = check_plan(can, _transit_plan(can, _transit_path(tuck_robot)), robot=tuck_robot)
    assert report.codes == {"goal_not_reached"}
    assert report.checked and not report.ok
    (v,) = report.violations
    assert (v.segment_index, v.waypoint_index) == (0, 10)
    assert "goal_not_reached" in report.format() and len(report.segments) == 1


def test_a_joint_jump_is_a_step_size_violation(can, tuck_robot):
    path = _transit_path(tuck_robot)
    path[5, WRIST_ROLL] += 0.06
    report = check_plan(can, _transit_plan(can, path), robot=tuck_robot)
    assert report.codes == {"step_size", "goal_not_reached"}
    (v,) = report.by_code("step_size")
    assert (v.segment_index, v.waypoint_index, v.count) == (0, 5, 2)


def test_the_first_waypoint_must_be_q_init(can, tuck_robot):
    path = _transit_path(tuck_robot)
    path[:, WRIST_ROLL] += 0.01
    report = check_plan(can, _transit_plan(can, path), robot=tuck_robot)
    assert report.codes == {"first_waypoint", "goal_not_reached"}


def test_segments_must_join(can, tuck_robot):
    path = _transit_path(tuck_robot)
    second = path[5:].copy()
    second[:, WRIST_ROLL] += 1e-3
    start = can.object.start
    plan = _plan(can, [_seg("transit", path[:6], object_pose=start, grasp=None),
                       _seg("transit", second, object_pose=start, grasp=None)])
    report = check_plan(can, plan, robot=tuck_robot)
    assert report.codes == {"continuity", "goal_not_reached"}
    assert report.by_code("continuity")[0].segment_index == 1


def test_a_waypoint_in_collision(can, tuck_robot):
    path = _transit_path(tuck_robot)
    hand = frame_pose(tuck_robot, tuck_robot.model.createData(), path[-1])
    blocked = dataclasses.replace(can, obstacles=can.obstacles + (
        Obstacle(name="ball", shape=Sphere(radius=0.03), pose=make_transform(hand[:3, 3])),))
    report = check_plan(blocked, _transit_plan(can, path), robot=tuck_robot)
    assert report.codes == {"collision", "goal_not_reached"}
    (v,) = report.by_code("collision")
    assert v.segment_index == 0 and v.waypoint_index is not None and v.waypoint_index <= 10
    assert "ball" in v.message


def test_a_collision_between_waypoints(pick):
    """A 3 mm pin where the left finger passes halfway between two waypoints, touching neither."""
    path = _transit_path(pick.robot, delta=0.2, steps=4)  # the reaching arm swings: 0.05 rad a step
    between = 0.5 * (path[1] + path[2])
    finger = frame_pose(pick.robot, pick.robot.model.createData(), between, "l_gripper_finger_link")
    pinned = dataclasses.replace(pick.spec, obstacles=pick.spec.obstacles + (
        Obstacle(name="pin", shape=Sphere(radius=0.003), pose=make_transform(finger[:3, 3])),))
    checker = Scene.from_spec(pinned, robot=pick.robot).make_checker()
    assert all(checker.is_valid(q) for q in path) and not checker.is_valid(between)
    plan = _plan(pinned, [_seg("transit", path, object_pose=pinned.object.start, grasp=None)])
    assert pick.check(plan, pinned).codes == {"collision"}
    (v,) = pick.check(plan, pinned).violations
    assert (v.waypoint_index, "between waypoints 1 and 2" in v.message) == (1, True)
    assert pick.check(plan).ok  # without the pin the swing is free, and goal == start


def test_joint_limits(can, tuck_robot):
    path = _transit_path(tuck_robot, joint=0, delta=0.1)  # torso 0.3 -> 0.4, above its 0.386 limit
    report = check_plan(can, _transit_plan(can, path), robot=tuck_robot)
    assert report.codes == {"joint_limits", "goal_not_reached"}
    assert "torso_lift_joint" in report.by_code("joint_limits")[0].message


def test_joint_names_must_match_and_nothing_else_is_checked(can, tuck_robot):
    plan = _transit_plan(can, _transit_path(tuck_robot))
    plan = dataclasses.replace(plan, joint_names=tuple(reversed(plan.joint_names)))
    report = check_plan(can, plan, robot=tuck_robot)
    assert report.codes == {"joint_names"} and not report.checked
    assert [i.code for i in report.infos] == ["not_checked"]


def test_object_pose_must_start_at_the_object_start(can, tuck_robot):
    moved = translation(dx=0.01) @ can.object.start
    plan = _plan(can, [_seg("transit", _transit_path(tuck_robot), object_pose=moved, grasp=None)])
    report = check_plan(can, plan, robot=tuck_robot)
    assert report.codes == {"object_pose_mismatch", "goal_not_reached"}


def test_an_action_outside_its_mode(can, tuck_robot):
    report = check_plan(can, _transit_plan(can, _transit_path(tuck_robot), mode="slide"), robot=tuck_robot)
    assert report.codes == {"mode_action", "goal_not_reached"}


def test_an_approach_needs_a_grasp(can, tuck_robot):
    plan = _plan(can, [_seg("approach", _transit_path(tuck_robot), object_pose=can.object.start, grasp=None)])
    report = check_plan(can, plan, robot=tuck_robot)
    assert report.codes == {"missing_grasp", "goal_not_reached"}


def test_another_scene_name_is_reported_not_refused(can, tuck_robot):
    # a plan made from a camera's view of a scene names the observed file; its geometry
    # is checked against this scene all the same
    plan = dataclasses.replace(_transit_plan(can, _transit_path(tuck_robot)), scene="another")
    report = check_plan(can, plan, robot=tuck_robot)
    assert report.codes == {"goal_not_reached"}
    assert [i.code for i in report.infos if i.code == "scene_name"] == ["scene_name"]


def test_an_unsolved_plan_is_checked_for_structure_only(can, tuck_robot):
    plan = Plan(scene=can.name, status="infeasible", joint_names=can.robot.planning_joints, reason="no grasp")
    report = check_plan(can, plan, robot=tuck_robot)
    assert report.ok and not report.checked
    assert [i.code for i in report.infos] == ["not_checked"] and "no grasp" in report.infos[0].message
    jumpy = _transit_path(tuck_robot) * 3.0  # nonsense waypoints: a timed-out plan promises nothing about them
    timeout = Plan(scene=can.name, status="timeout", joint_names=can.robot.planning_joints,
                   segments=(_seg("transit", jumpy, object_pose=can.object.start, grasp=None),))
    assert check_plan(can, timeout, robot=tuck_robot).ok


def test_files_in_files_out(can, tuck_robot, tmp_path):
    plan = _transit_plan(can, _transit_path(tuck_robot))
    write_plan(plan, tmp_path / "plan.json")
    report = check_files(shared_path("scenes", "direct-can.json"), tmp_path / "plan.json")
    assert report.codes == {"goal_not_reached"}
    assert check_plan(can, plan_to_dict(plan), robot=tuck_robot).codes == {"goal_not_reached"}


def test_malformed_input_is_a_scene_error(can, tuck_robot):
    with pytest.raises(SceneError, match="/joint_names"):
        check_plan(can, {"format": "regrasp.plan/1", "scene": can.name, "status": "solved", "segments": []})
    with pytest.raises(SceneError):
        check_plan(can, 42)  # type: ignore[arg-type]
    with pytest.raises(SceneError):
        check_plan("direct-can.json", _transit_plan(can, _transit_path(tuck_robot)))  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="robot"):
        check_plan(can, _transit_plan(can, _transit_path(tuck_robot)), robot=load_robot(dataclasses.replace(
            can.robot, q_init={"torso_lift_joint": 0.1})))
    no_goal = dataclasses.replace(can, object=dataclasses.replace(can.object, goal=None))
    with pytest.raises(SceneError, match="/object/goal"):
        check_plan(no_goal, _transit_plan(can, _transit_path(tuck_robot)), robot=tuck_robot)


# ----------------------------------------------------------------------------- pick and place


def test_a_pick_and_place_passes(pick):
    report = pick.check(_plan(pick.spec, _pick_segments(pick), STATS))
    assert report.ok, report.format()
    assert [s.action for s in report.segments] == ["approach", "lift", "place", "release"]
    assert [i.code for i in report.infos] == ["true_torque"]  # one grasp episode: lift through place
    assert report.segments[1].torque_estimate_nm == pytest.approx(0.0, abs=1e-9)
    assert report.segments[1].object_end[2, 3] == pytest.approx(pick.spec.object.start[2, 3] + 0.05, abs=1e-3)


def test_a_tilting_lift_and_place(pick):
    tilt = make_transform((-0.05, 0.0, 0.0), rpy_to_matrix((0.0, math.radians(3.0), 0.0)))  # up, about the closing axis
    report = pick.check(_plan(pick.spec, _pick_segments(pick, tilt, world=False), STATS))
    assert report.codes == {"lift_tilt"}
    assert [v.segment_index for v in report.violations] == [1, 2]


def test_a_lift_that_drifts_sideways(pick):
    segments = _pick_segments(pick, translation(dx=0.03, dz=0.05), translation(dx=-0.03, dz=-0.05))
    report = pick.check(_plan(pick.spec, segments, STATS))
    assert report.codes == {"lift_not_vertical", "place_not_vertical"}


def test_a_low_quality_grasp_off_the_table(pick):
    report = pick.check(_plan(pick.spec, _pick_segments(pick), {"com_estimate": [0.05, 0.0, 0.061], "mass": 0.35}))
    assert report.codes == {"low_quality_grasp"}
    (v,) = report.violations
    assert v.segment_index == 1  # once per grasp episode, at the lift


def test_com_estimate_and_mass_are_required_off_the_table(pick):
    segments = _pick_segments(pick)
    assert pick.check(_plan(pick.spec, segments, {"mass": 0.35})).codes == {"missing_com_estimate"}
    assert pick.check(_plan(pick.spec, segments, {})).codes == {"missing_com_estimate", "missing_mass"}
    with pytest.raises(SceneError, match="/stats/com_estimate"):
        pick.check(_plan(pick.spec, segments, {"com_estimate": [0.0, "x", 0.0], "mass": 0.35}))


def test_the_true_com_shows_as_info_not_violation(pick):
    """A hidden weight off the can's axis: the predicted COM says the grasp holds, the true one not."""
    weight = Part(shape=Sphere(radius=0.004), mass=0.35, pose=make_transform((0.028, 0.0, 0.03)))
    loaded = dataclasses.replace(pick.spec, object=dataclasses.replace(
        pick.spec.object, parts=pick.spec.object.parts + (weight,)))
    plan = _plan(loaded, _pick_segments(pick), STATS)
    report = pick.check(plan, loaded)
    assert report.ok, report.format()
    over = [i for i in report.infos if i.code == "true_torque_over_limit"]
    assert len(over) == 1 and over[0].value > loaded.gripper.max_holding_torque
    quiet = pick.check(plan, loaded, true_com=False)
    assert quiet.ok and not quiet.infos


def test_a_resting_object_sunk_into_the_table(pick):
    segments = _pick_segments(pick)
    sunk = translation(dz=-0.004) @ pick.spec.object.start  # within the 5 mm bookkeeping, past the 3 mm contact
    segments[0] = dataclasses.replace(segments[0], object_pose=sunk)
    report = pick.check(_plan(pick.spec, segments, STATS))
    assert report.codes == {"table_contact"}
    assert report.violations[0].segment_index == 0


def test_a_transfer_may_not_start_on_the_table(pick):
    segments = _pick_segments(pick)
    segments[1] = dataclasses.replace(segments[1], action="transfer")
    report = pick.check(_plan(pick.spec, segments, STATS))
    assert report.codes == {"sequence", "table_contact"}
    assert report.by_code("table_contact")[0].waypoint_index == 0


def test_releasing_in_the_air(pick):
    approach, lift, *_ = _pick_segments(pick)
    release = pick.path(lift.path[-1], translation(dz=0.10))
    plan = _plan(pick.spec, [approach, lift, _seg("release", release, object_pose=pick.held_pose(lift.path[-1]))],
                 STATS)
    assert pick.check(plan).codes == {"sequence", "released_off_table", "goal_not_reached"}


def test_a_grasp_wider_than_the_gripper(pick):
    across_the_axis = make_transform((0.0, 0.0, 0.061), rpy_to_matrix((math.pi / 2, 0.0, 0.0)))  # closes along z
    segments = _pick_segments(pick)
    segments[1] = dataclasses.replace(segments[1], grasp=across_the_axis)
    report = pick.check(_plan(pick.spec, segments, STATS))
    assert "grasp_width" in report.codes and "12" in report.by_code("grasp_width")[0].message  # 122 mm


def test_releasing_with_another_grasp(pick):
    segments = _pick_segments(pick)
    flipped = GRASP @ make_transform(rot=rpy_to_matrix((0.3, 0.0, 0.0)))
    segments[3] = dataclasses.replace(segments[3], grasp=flipped)
    assert pick.check(_plan(pick.spec, segments, STATS)).codes == {"grasp_mismatch", "grasp_not_reached"}


# ----------------------------------------------------------------------------- slides


def _slide_plan(pick: Pick, *moves: Transform, world: bool = True, spec: SceneSpec | None = None
                ) -> tuple[Plan, SceneSpec]:
    """approach, a slide through `moves` (chained Cartesian paths), release; the goal set
    where the slide leaves the can, so that only the slide's own promises are in question."""
    spec = spec or pick.spec
    approach = pick.path(pick.robot.q_default, translation(dz=-0.10))
    pieces = [approach[-1:]]
    for move in moves:
        pieces.append(pick.path(pieces[-1][-1], move, world=world)[1:])
    slide = np.concatenate(pieces)
    end = pick.held_pose(slide[-1])
    release = pick.path(slide[-1], translation(dz=0.10))
    spec = dataclasses.replace(spec, object=dataclasses.replace(spec.object, goal=end))
    segments = [_seg("approach", approach, object_pose=spec.object.start), _seg("slide", slide),
                _seg("release", release, object_pose=end)]
    return _plan(spec, segments), spec


def test_a_slide_passes(pick):
    plan, spec = _slide_plan(pick, translation(dx=0.03))
    report = pick.check(plan, spec)
    assert report.ok, report.format()
    assert not report.infos  # nothing left the table: no torque to report


def test_a_slide_that_rises(pick):
    plan, spec = _slide_plan(pick, translation(dx=0.015, dz=0.004), translation(dx=0.015, dz=-0.004))
    assert pick.check(plan, spec).codes == {"slide_height"}


def test_a_slide_that_tilts(pick):
    tilt = math.radians(3.0)
    plan, spec = _slide_plan(pick, make_transform((0.0, 0.0, 0.015), rpy_to_matrix((0.0, tilt, 0.0))),
                             make_transform((0.0, 0.0, 0.015), rpy_to_matrix((0.0, -tilt, 0.0))), world=False)
    assert pick.check(plan, spec).codes == {"slide_tilt"}


def test_released_with_the_com_off_the_table(pick):
    """The table's near edge 2.3 cm behind the can; a 3 cm slide towards the robot leaves its COM in the air
    (the slide that takes it there is refused too: the table stops carrying it on the way)."""
    table = pick.spec.table
    edge = pick.spec.object.start[0, 3] - 0.023
    moved = dataclasses.replace(table, pose=make_transform((edge + 0.5 * table.size[0], 0.0, table.pose[2, 3])))
    plan, spec = _slide_plan(pick, translation(dx=-0.03), spec=dataclasses.replace(pick.spec, table=moved))
    assert pick.check(plan, spec).codes == {"com_not_over_table", "slide_unsupported"}


def test_every_code_is_documented():
    import regrasp.check as check

    for code in VIOLATION_CODES:
        assert f"``{code}``" in check.__doc__


# ----------------------------------------------------------------------------- observed jumps


def _jumped_release(pick: Pick, shift: Transform = translation(dx=0.008)) -> list[Segment]:
    """The pick and place, with the release's object pose where a look saw the object after
    the place: 8 mm off where the hand left it (beyond the 5 mm bookkeeping, inside the goal)."""
    segments = _pick_segments(pick)
    release = segments[-1]
    return segments[:-1] + [dataclasses.replace(release, object_pose=shift @ release.object_pose)]


def test_an_unexplained_jump_of_the_object_is_a_violation(pick):
    report = pick.check(_plan(pick.spec, _jumped_release(pick), STATS))
    assert report.codes == {"object_pose_mismatch", "grasp_not_reached"}
    assert {v.segment_index for v in report.violations} == {3} and report.observed_jumps == ()


def test_a_jump_the_plan_lists_as_observed_is_reported_not_a_violation(pick):
    report = pick.check(_plan(pick.spec, _jumped_release(pick), {**STATS, "observed_jumps": [3]}))
    assert report.ok, report.format()
    assert report.observed_jumps == (3,)
    (jump,) = [i for i in report.infos if i.code == "observed_jump"]
    assert jump.segment_index == 3 and jump.value == pytest.approx(0.008, abs=5e-4)
    assert "1 observed jump(s) at segment(s) 3, allowed" in report.format()


def test_a_listed_jump_on_the_wrong_segment_explains_nothing(pick):
    report = pick.check(_plan(pick.spec, _jumped_release(pick), {**STATS, "observed_jumps": [2]}))  # the place
    assert report.codes == {"object_pose_mismatch", "grasp_not_reached"} and report.observed_jumps == ()


def test_a_listed_jump_does_not_excuse_a_hand_that_moved(pick):
    """At an observed jump the hand must still hold the grasp where the previous segment left
    the object: here the release's grasp is another one, so the hand is off both poses."""
    segments = _jumped_release(pick)
    other = translation(dx=0.02) @ GRASP
    segments[-1] = dataclasses.replace(segments[-1], grasp=other)
    report = pick.check(_plan(pick.spec, segments, {**STATS, "observed_jumps": [3]}))
    assert "grasp_not_reached" in report.codes and report.observed_jumps == (3,)
    assert "an observed jump moved object_pose" in report.by_code("grasp_not_reached")[0].message


@pytest.mark.parametrize("bad", ["3", [4], [-1], [True], [1.0], {"3": 1}])
def test_malformed_observed_jumps_are_refused(pick, bad):
    with pytest.raises(SceneError, match="/stats/observed_jumps"):
        pick.check(_plan(pick.spec, _jumped_release(pick), {**STATS, "observed_jumps": bad}))
