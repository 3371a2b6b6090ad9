"""The closed loop on the whole Fetch in MuJoCo (`regrasp.sim.robot.PhysicsSimulation`).

The executions are `slow`: the placing test plans and executes a shared scene (~1–2 min on a loaded
machine); the others build their motions by hand (IK and Cartesian lines, as
test_sim_fetch does) so they test the physics, not the planner.

Why the low-quality lift squeezes with 10 N: at the scenes' 100 N the physical pads
hold almost any grasp (benchmarks/results/holding.json measures 1.81 N·m on the can,
more than any benchmark object's gravity torque), so a test at 100 N could not fail:
measured, the bar below turns by 8e-5 rad there. The limit scales with the force, so
at 10 N the pads resist ~0.18 N·m about the closing axis, while the bar, held 12 cm
from its centre of mass, pulls with 0.35 kg · 9.81 · 0.12 m ≈ 0.41 N·m: it must swing
(measured: 0.39 rad during the lift). The same force at the centre of mass holds it
(the control case), so the test tells the two apart.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("toppra")

from regrasp.errors import KinematicsError  # noqa: E402
from regrasp.geometry import pose_from_xyz_rpy, rotation_angle  # noqa: E402
from regrasp.io import load_scene, parse_scene  # noqa: E402
from regrasp.kinematics import cartesian_path, solve_ik, translation  # noqa: E402
from regrasp.robots import load_robot  # noqa: E402
from regrasp.sim.robot import PhysicsSimulation  # noqa: E402
from regrasp.trajectory import Segment  # noqa: E402

from conftest import shared_path  # noqa: E402

TOP_GRASP = pose_from_xyz_rpy([0.0, 0.0, 0.10], [0.0, np.pi / 2, 0.0])
"""Fingers pointing down onto the can's upper part, closing across it."""
WEAK_GRIP_N = 10.0


@pytest.fixture(scope="module")
def can():
    return load_scene(shared_path("scenes", "direct-can.json"))


@pytest.fixture(scope="module")
def bar():
    """direct-can's scene with a 30 cm bar (0.35 kg, 4 cm wide, 8 cm tall) in place of the can."""
    doc = json.loads(shared_path("scenes", "direct-can.json").read_text())
    doc["name"] = "bar-on-table"
    doc["object"]["parts"] = [{"shape": "box", "size": [0.30, 0.04, 0.08], "mass": 0.35,
                               "pose": {"xyz": [0.0, 0.0, 0.04], "rpy": [0.0, 0.0, 0.0]}}]
    return parse_scene(doc)


def _down(spec, robot, data, grasp, *, then=()):
    """From above the grasp straight down to it, then the straight moves `then` (world-frame
    displacements), from the first IK start whose whole chain of straight moves exists.

    An IK start is one of many equally valid arms; some reach the grasp with a joint so
    near its limit that a straight move from there runs into it, so the fixture tries
    seeded starts in order rather than depend on which solution the solver finds first.
    """
    grasp_world = spec.object.start @ grasp
    last: KinematicsError | None = None
    for seed in range(10):
        q_pre = solve_ik(robot, data, translation(dz=0.08) @ grasp_world, rng=np.random.default_rng(seed),
                         reference=robot.q_default)[0]
        try:
            paths = [cartesian_path(robot, data, q_pre, translation(dz=-0.08))]
            for move in then:
                paths.append(cartesian_path(robot, data, paths[-1][-1], move))
            return paths
        except KinematicsError as exc:
            last = exc
    raise AssertionError(f"no IK start of the first 10 seeds makes these straight moves: {last}")


def _from(spec, path):
    """`spec` with the robot starting where `path` starts (the robot cannot jump there)."""
    q = dict(spec.robot.q_init or {})
    q.update(zip(load_robot(spec.robot).planning_joints, (float(v) for v in path[0])))
    return replace(spec, robot=replace(spec.robot, q_init=q))


def _slide_segments(spec, shift_xy):
    robot = load_robot(spec.robot)
    data = robot.model.createData()
    down, slide, up = _down(spec, robot, data, TOP_GRASP, then=(translation(*shift_xy), translation(dz=0.08)))
    moved = translation(*shift_xy) @ spec.object.start
    return [Segment(mode="regrasp", action="approach", holding=False, path=down, object_pose=spec.object.start,
                    grasp=TOP_GRASP),
            Segment(mode="slide", action="slide", holding=True, path=slide, grasp=TOP_GRASP),
            Segment(mode="regrasp", action="release", holding=False, path=up, object_pose=moved, grasp=TOP_GRASP)]


def _lift_segments(spec, grasp):
    robot = load_robot(spec.robot)
    data = robot.model.createData()
    down, up = _down(spec, robot, data, grasp, then=(translation(dz=0.10),))
    return [Segment(mode="regrasp", action="approach", holding=False, path=down, object_pose=spec.object.start,
                    grasp=grasp),
            Segment(mode="transfer", action="lift", holding=True, path=up, grasp=grasp)]


@pytest.mark.slow
def test_the_executor_places_a_shared_direct_scene(can, tmp_path):
    """`regrasp execute --physics --com oracle` on direct-can: placed, and the run's plan passes the checker."""
    from regrasp.check import check_plan
    from regrasp.cli import main
    from regrasp.io import read_executed_plan, read_plan

    out, replay = tmp_path / "run.json", tmp_path / "replay.json"
    code = main(["-q", "execute", str(shared_path("scenes", "direct-can.json")), "--physics", "--com", "oracle",
                 "-o", str(out), "--replay", str(replay)])
    doc = json.loads(out.read_text())
    assert code == 0 and doc["status"] == "placed" and doc["physics"] is True
    assert doc["goal_error"]["xyz_m"] <= 0.02 and doc["goal_error"]["yaw_rad"] <= 0.1
    assert doc["dropped"] is False and doc["max_tilt_in_hand_rad"] <= 0.05
    assert check_plan(can, read_executed_plan(out)).ok
    timed = read_plan(replay)  # what `regrasp view` shows: the same segments, on the simulation's clock
    assert len(timed.segments) == len(doc["executed"]["segments"])
    starts = [float(s.time_from_start[0]) for s in timed.segments]
    assert all(b >= a for a, b in zip(starts, starts[1:])) and starts[-1] > 1.0


@pytest.mark.slow
def test_a_low_quality_lift_swings_in_the_hand(bar):
    """Held 12 cm from its centre of mass with a weak grip, the bar turns in the hand (or falls);
    held at its centre of mass with the same grip, it does not."""
    off_com = _lift_segments(bar, pose_from_xyz_rpy([-0.12, 0.0, 0.06], [0.0, np.pi / 2, 0.0]))
    far = PhysicsSimulation(_from(bar, off_com[0].path), gripper_force_n=WEAK_GRIP_N, hold_test_s=2.0)
    for seg in off_com:
        far.execute(seg)
    assert far.dropped() or far.in_hand_tilt_rad() > 0.05, far.in_hand_tilt_rad()
    assert far.hold_test["delta_r_rad"] > 0.05 or far.hold_test["dropped"]

    at_com = _lift_segments(bar, pose_from_xyz_rpy([0.0, 0.0, 0.06], [0.0, np.pi / 2, 0.0]))
    centred = PhysicsSimulation(_from(bar, at_com[0].path), gripper_force_n=WEAK_GRIP_N, hold_test_s=2.0)
    for seg in at_com:
        centred.execute(seg)
    assert not centred.dropped() and centred.in_hand_tilt_rad() < 0.05
    assert centred.hold_test["delta_r_rad"] < 0.05
    assert 0.0 <= centred.hold_test["noise_floor_rad"] < far.hold_test["delta_r_rad"]


@pytest.mark.slow
def test_a_slide_really_moves_the_object_and_the_camera_sees_it(can):
    shift = np.array([-0.08, 0.06])
    segments = _slide_segments(can, tuple(shift))
    robot = PhysicsSimulation(_from(can, segments[0].path), seed=0)
    before = robot.observe(segments[0].path[0]).points.mean(axis=0)
    for seg in segments:
        robot.execute(seg)
    start, final = can.object.start, robot.true_object_pose()
    moved = final[:3, 3] - start[:3, 3]
    assert np.linalg.norm(moved[:2] - shift) < 0.01, moved  # the table's friction did not stop it, the hand moved it
    assert abs(moved[2]) < 2e-3 and rotation_angle(start[:3, :3].T @ final[:3, :3]) < 0.05
    assert not robot.dropped() and robot.in_hand_tilt_rad() == 0.0  # it never left the table
    after = robot.observe(segments[-1].path[-1]).points.mean(axis=0)
    assert np.linalg.norm((after - before)[:2] - shift) < 0.015  # the new view shows it where it really is


@pytest.mark.slow
def test_the_same_seed_gives_the_same_run(can):
    segments = _slide_segments(can, (-0.05, 0.04))
    runs = []
    for _ in range(2):
        robot = PhysicsSimulation(_from(can, segments[0].path), seed=7)
        for seg in segments:
            robot.execute(seg)
        runs.append((robot.true_object_pose(), robot.trace_object, robot.observe(segments[-1].path[-1]).points,
                     [s.time_from_start for s in robot.executed]))
    a, b = runs
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    assert all(np.array_equal(x, y) for x, y in zip(a[3], b[3]))


def test_bad_arguments_are_refused_where_they_enter(can):
    from regrasp.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="gripper_force_n"):
        PhysicsSimulation(can, gripper_force_n=can.gripper.force + 1)
    with pytest.raises(InvalidArgumentError, match="hold_test_s"):
        PhysicsSimulation(can, hold_test_s=-1.0)
    robot = PhysicsSimulation(can)
    far = load_robot(can.robot).q_default.copy()
    far[1] += 0.5
    with pytest.raises(InvalidArgumentError, match="segment.path"):  # a robot cannot jump to where a path starts
        robot.execute(Segment(mode="regrasp", action="transit", holding=False, path=far[None, :],
                              object_pose=can.object.start))


# ---- the flat pads turn an object they do not meet flush (hammer-far's miss)

HAMMER_24 = pose_from_xyz_rpy([0.1546, -0.0105, 0.0358], [np.pi / 2, 1.5523, 0.4183])
"""The lift grasp hammer-far's plan took before the pads were judged: top-down across the
head, its closing axis 24° from the head's face normal."""
HAMMER_FLUSH = pose_from_xyz_rpy([0.12, 0.0, 0.03], [0.0, np.pi / 2, 0.0])
"""Top-down across the handle next to the head: both pads flush on the handle's sides."""


def _hammer_surface(spec):
    """The table-completed surface (points, normals; object frame) the planner grasps from."""
    from regrasp.analysis import analyze
    from regrasp.scene import Scene

    a = analyze(Scene.from_spec(spec), np.random.default_rng(0))
    start = spec.object.start
    points, normals = a.object_model.completed.surface()
    return (points - start[:3, 3]) @ start[:3, :3], normals @ start[:3, :3]


def test_the_hammer_grasp_that_turned_in_the_fingers_is_judged_unseated():
    from regrasp.perception import pads_seat

    spec = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    points, normals = _hammer_surface(spec)
    seated = pads_seat(np.stack([HAMMER_24, HAMMER_FLUSH]), points, normals, spec.object.friction)
    assert seated.tolist() == [False, True]


@pytest.mark.slow
def test_closing_the_fingers_at_24_degrees_turns_the_hammer_and_flush_does_not():
    """The physics behind `pads_seat`: on the whole Fetch the squeeze turns the head it meets
    at 24° (hammer-far missed its goal by 0.24 rad so), and leaves a flush grasp's hammer be.
    The hammer lies where that plan's slide left it (its start is out of reach)."""
    far = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    lifted_at = pose_from_xyz_rpy([0.7145, 0.2320, far.object.start[2, 3]], [0.0, 0.0, -np.pi / 2])
    spec = replace(far, object=replace(far.object, start=lifted_at))
    turns = []
    for grasp in (HAMMER_24, HAMMER_FLUSH):
        segments = _lift_segments(spec, grasp)
        robot = PhysicsSimulation(_from(spec, segments[0].path))
        robot.execute(segments[0])
        before = robot.true_object_pose()
        robot.execute(segments[1])  # the fingers close, then the lift
        after = robot.true_object_pose()
        turns.append(rotation_angle(before[:3, :3].T @ after[:3, :3]))
        assert not robot.dropped()
    assert turns[0] > 0.1 and turns[1] < 0.02, turns



HAMMER_FAR_S1 = (Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "physics_execute" / "b6dded6"
                 / "rearrange-hammer-far-s1.run.json")
"""The run in which hammer-far (seed 1) was lost: its executed plan, as commanded."""


@pytest.mark.slow
def test_replayed_hammer_far_seed_1_keeps_the_hammer_in_the_hand_through_the_carry():
    """With a contact sphere at each patch's own centre (2–3 mm apart on the handle's two
    sides), the squeeze was a couple that rocked the hammer out of the grip at the start of
    the place: it turned 0.43 rad and slipped 7 cm (the physics is deterministic, so replaying
    the commanded segments reproduces the run). Both spheres on one line: it stays put."""
    from regrasp.io import read_executed_plan

    spec = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    plan = read_executed_plan(HAMMER_FAR_S1)
    actions = [s.action for s in plan.segments]
    last_place = actions.index("place")  # the second plan's carry ends in the first place
    robot = PhysicsSimulation(spec, seed=1)
    for seg in plan.segments[:last_place + 2]:  # up to its release
        robot.execute(seg)
    run = robot._run
    pads = [np.array(run.model.geom_pos[g]) for g in run.fm.pads]
    assert np.allclose(pads[0][[0, 2]], pads[1][[0, 2]], atol=1e-9)  # the finger frames are parallel
    assert not robot.dropped() and robot.in_hand_tilt_rad() < 0.02, robot.in_hand_tilt_rad()
    final = robot.true_object_pose()
    assert np.linalg.norm(final[:2, 3] - spec.object.goal[:2, 3]) < 0.01  # where the plan set it down


@pytest.mark.slow
def test_a_place_lets_go_where_the_object_meets_the_table(can):
    """A place commanded 2 cm lower than the can rests (as if it hung lower in the hand than
    planned): the guarded place opens the fingers at the first touch, so the can is set down
    upright where it touched, not pushed 2 cm through the grip."""
    robot_model = load_robot(can.robot)
    data = robot_model.model.createData()
    down, up, place, away = _down(can, robot_model, data, TOP_GRASP,
                                  then=(translation(dz=0.10), translation(dz=-0.12), translation(dz=0.08)))
    segments = [Segment(mode="regrasp", action="approach", holding=False, path=down, object_pose=can.object.start,
                        grasp=TOP_GRASP),
                Segment(mode="transfer", action="lift", holding=True, path=up, grasp=TOP_GRASP),
                Segment(mode="transfer", action="place", holding=True, path=place, grasp=TOP_GRASP),
                Segment(mode="regrasp", action="release", holding=False, path=away, object_pose=can.object.start,
                        grasp=TOP_GRASP)]
    robot = PhysicsSimulation(_from(can, down))
    for seg in segments:
        robot.execute(seg)
    final, start = robot.true_object_pose(), can.object.start
    assert robot.max_slip_in_hand_m() < 0.005, robot.max_slip_in_hand_m()
    assert not robot.dropped() and np.linalg.norm(final[:3, 3] - start[:3, 3]) < 0.005
    assert rotation_angle(start[:3, :3].T @ final[:3, :3]) < 0.02
