"""regrasp.timing: TOPP-RA timing of plans within the Fetch's velocity and acceleration limits.

The plans are built by hand on the Fetch (no planner run): straight joint-space lines
cut into steps of at most 0.05, the FORMATS.md path rule, with the oddities a planner's
output can hold — a repeated waypoint, a one-waypoint segment.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("toppra")

from regrasp.errors import InvalidArgumentError, SceneError  # noqa: E402
from regrasp.geometry import pose_from_xyz_rpy  # noqa: E402
from regrasp.io import parse_plan, plan_to_dict, read_plan, write_plan  # noqa: E402
from regrasp.timing import TimingLimits, measure_limits, time_path, time_plan, timing_problems  # noqa: E402
from regrasp.trajectory import Plan, PlanStatus, Segment  # noqa: E402

GRASP = pose_from_xyz_rpy([0.0, 0.0, 0.05], [0.0, np.pi / 2, 0.0])
OBJECT = pose_from_xyz_rpy([0.8, 0.0, 0.72], [0.0, 0.0, 0.0])


def line(a: np.ndarray, b: np.ndarray, step: float = 0.05) -> np.ndarray:
    n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
    return np.linspace(a, b, n + 1)


@pytest.fixture(scope="module")
def limits(fetch) -> TimingLimits:
    return TimingLimits.for_robot(fetch)


@pytest.fixture(scope="module")
def plan(fetch) -> Plan:
    q0 = fetch.q_default.copy()
    q1 = q0 + np.array([0.05, -0.6, -0.5, 0.3, -0.4, 0.2, -0.3, 0.5])
    q2 = q1 + np.array([0.0, 0.3, 0.1, 0.0, 0.2, 0.0, 0.1, -0.4])
    curve = np.array([q1 + np.array([0, 0.2 * np.sin(t), 0.2 * (1 - np.cos(t)), 0, 0, 0, 0, 0])
                      for t in np.linspace(0, np.pi, 40)])
    transit = line(q0, q1)
    transit = np.insert(transit, 5, transit[5], axis=0)  # a repeated waypoint
    return Plan(scene="hand-made", status=PlanStatus.SOLVED, joint_names=fetch.planning_joints, segments=(
        Segment(mode="regrasp", action="transit", holding=False, path=transit, object_pose=OBJECT),
        Segment(mode="regrasp", action="approach", holding=False, path=q1[None], object_pose=OBJECT, grasp=GRASP),
        Segment(mode="transfer", action="lift", holding=True, path=curve, grasp=GRASP),
        Segment(mode="transfer", action="transfer", holding=True, path=line(curve[-1], q2), grasp=GRASP),
    ))


def finite_difference(path: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean velocities of the moving intervals and the accelerations between them, rest at both ends
    (written out here again, apart from `measure_limits`)."""
    dt = np.diff(times)
    dq = np.diff(path, axis=0)
    moving = dt > 0
    v = dq[moving] / dt[moving, None]
    mids = 0.5 * (times[:-1] + times[1:])[moving]
    t = np.concatenate([[times[0]], mids, [times[-1]]])
    vel = np.vstack([np.zeros(path.shape[1]), v, np.zeros(path.shape[1])])
    return v, np.diff(vel, axis=0) / np.diff(t)[:, None]


def test_timed_plan_keeps_every_limit_and_times_only_grow(plan, fetch, limits):
    timed = time_plan(plan, fetch)
    assert timed.stats["duration_s"] > 0 and 1.0 <= timed.stats["time_scaling"] < 1.2
    everything = np.concatenate([s.time_from_start for s in timed.segments])
    assert np.all(np.diff(everything) >= 0)  # non-decreasing, across segments too
    for orig, seg in zip(plan.segments, timed.segments):
        assert np.array_equal(orig.path, seg.path) and seg.time_from_start.shape == (len(seg.path),)
        if len(seg.path) > 1:
            v, a = finite_difference(seg.path, seg.time_from_start)
            assert np.all(np.abs(v) <= limits.velocity * (1 + 1e-6))
            assert np.all(np.abs(a) <= limits.acceleration * (1 + 1e-6))
    assert timing_problems(timed, limits) == []


def test_some_joint_reaches_its_limit(plan, fetch, limits):
    """Time-optimal: each moving segment runs some joint at its velocity or acceleration limit."""
    timed = time_plan(plan, fetch)
    for seg in timed.segments:
        if len(seg.path) > 2:
            r = measure_limits(seg.path, seg.time_from_start, limits)
            assert max(r.velocity, r.acceleration) > 0.97, seg.action


def test_single_joint_line_takes_the_trapezoid_time(fetch, limits):
    """One joint moving D from rest to rest: T = D/v + v/a (trapezoid), or 2·sqrt(D/a) (triangle)."""
    for joint, distance in ((6, 2.0), (1, 0.3)):
        q0 = fetch.q_default.copy()
        q1 = q0.copy()
        q1[joint] += distance
        times, _ = time_path(line(q0, q1), limits)
        v, a = limits.velocity[joint], limits.acceleration[joint]
        best = distance / v + v / a if distance > v * v / a else 2 * np.sqrt(distance / a)
        assert best <= times[-1] <= 1.06 * best, (joint, times[-1], best)


def test_segments_continue_and_gripper_time_is_added(plan, fetch):
    timed = time_plan(plan, fetch, gripper_s=0.5)
    segs = timed.segments
    assert segs[1].time_from_start[0] == pytest.approx(segs[0].time_from_start[-1])  # transit -> approach: no grasp change
    assert segs[2].time_from_start[0] == pytest.approx(segs[1].time_from_start[-1] + 0.5)  # the gripper closes
    assert segs[3].time_from_start[0] == pytest.approx(segs[2].time_from_start[-1])


def test_duplicate_and_lone_waypoints_share_a_time(plan, fetch):
    timed = time_plan(plan, fetch)
    transit, approach = timed.segments[0], timed.segments[1]
    assert transit.time_from_start[5] == transit.time_from_start[6]  # the repeated waypoint
    assert np.all(np.diff(np.delete(transit.time_from_start, 6)) > 0)
    assert approach.time_from_start.tolist() == [transit.time_from_start[-1]]
    still = np.repeat(fetch.q_default[None], 4, axis=0)  # a path that does not move at all
    times, scale = time_path(still, TimingLimits.for_robot(fetch), t0=2.0)
    assert times.tolist() == [2.0] * 4 and scale == 1.0


def test_timed_plan_round_trips_through_its_file(plan, fetch, tmp_path):
    timed = time_plan(plan, fetch)
    write_plan(timed, tmp_path / "timed.plan.json")
    back = read_plan(tmp_path / "timed.plan.json")
    assert back == timed
    for a, b in zip(back.segments, timed.segments):
        assert np.array_equal(a.time_from_start, b.time_from_start)
    assert read_plan_untimed_equal(plan, tmp_path)


def read_plan_untimed_equal(plan: Plan, tmp_path) -> bool:
    """An untimed plan stays untimed: no time_from_start key is written."""
    write_plan(plan, tmp_path / "plain.plan.json")
    assert "time_from_start" not in (tmp_path / "plain.plan.json").read_text()
    return read_plan(tmp_path / "plain.plan.json") == plan


def test_files_with_bad_times_are_refused(plan, fetch):
    doc = plan_to_dict(time_plan(plan, fetch))
    bad = {**doc, "segments": [dict(s) for s in doc["segments"]]}
    bad["segments"][2]["time_from_start"] = list(reversed(bad["segments"][2]["time_from_start"]))
    with pytest.raises(SceneError, match="/segments/2/time_from_start"):
        parse_plan(bad)
    bad["segments"][2]["time_from_start"] = doc["segments"][2]["time_from_start"][:-1]
    with pytest.raises(SceneError, match="/segments/2/time_from_start"):
        parse_plan(bad)
    early = {**doc, "segments": [dict(s) for s in doc["segments"]]}
    early["segments"][3]["time_from_start"] = [t - 100.0 for t in doc["segments"][3]["time_from_start"]]
    with pytest.raises(SceneError):
        parse_plan(early)


def test_a_too_fast_plan_is_flagged(plan, fetch, limits):
    timed = time_plan(plan, fetch)
    fast = Plan(scene=timed.scene, status=timed.status, joint_names=timed.joint_names, segments=tuple(
        Segment(mode=s.mode, action=s.action, holding=s.holding, path=s.path, object_pose=s.object_pose,
                grasp=s.grasp, time_from_start=0.4 * s.time_from_start) for s in timed.segments))
    codes = {code for _, code, _ in timing_problems(fast, limits)}
    assert codes == {"velocity_limit", "acceleration_limit"}
    jump = Plan(scene=timed.scene, status=timed.status, joint_names=timed.joint_names, segments=(
        Segment(mode="regrasp", action="transit", holding=False, path=plan.segments[0].path, object_pose=OBJECT,
                time_from_start=np.zeros(len(plan.segments[0].path))),))
    assert {code for _, code, _ in timing_problems(jump, limits)} == {"time_from_start"}


def test_bad_arguments_name_themselves(plan, fetch):
    with pytest.raises(InvalidArgumentError, match="gripper_s"):
        time_plan(plan, fetch, gripper_s=-1.0)
    with pytest.raises(InvalidArgumentError, match="velocity_scale"):
        TimingLimits.for_robot(fetch, velocity_scale=0.0)
    with pytest.raises(InvalidArgumentError, match="plan"):
        time_plan(Plan(scene="x", status=PlanStatus.TIMEOUT, joint_names=fetch.planning_joints), fetch)
    with pytest.raises(InvalidArgumentError, match="time_from_start"):
        Segment(mode="regrasp", action="transit", holding=False, path=plan.segments[0].path, object_pose=OBJECT,
                time_from_start=[0.0, 1.0])


def test_regrasp_check_verifies_the_limits_of_a_timed_plan(plan, fetch):
    """`check_plan` reports the timing codes for a plan that runs too fast, and none for a timed one
    (the hand-made plan breaks other promises, which this test does not look at)."""
    from conftest import shared_path
    from regrasp.check import check_plan
    from regrasp.io import load_scene

    spec = load_scene(shared_path("scenes", "direct-can.json"))
    timed = time_plan(plan, fetch)
    timing_codes = {"time_from_start", "velocity_limit", "acceleration_limit"}
    assert not check_plan(spec, timed, true_com=False).codes & timing_codes
    fast = Plan(scene=timed.scene, status=timed.status, joint_names=timed.joint_names, segments=tuple(
        Segment(mode=s.mode, action=s.action, holding=s.holding, path=s.path, object_pose=s.object_pose,
                grasp=s.grasp, time_from_start=0.4 * s.time_from_start) for s in timed.segments))
    assert check_plan(spec, fast, true_com=False).codes & timing_codes == {"velocity_limit", "acceleration_limit"}


def test_a_joint_is_timed_no_faster_than_its_effort_holds_against_its_damping(fetch, limits):
    """The Fetch's wrist roll (7.36 N·m, 5 N·m·s/rad) cannot reach the URDF's 2.268 rad/s:
    its limit is the share of effort over damping; joints that can reach theirs keep them."""
    from regrasp.timing import SUSTAINED_EFFORT_SHARE

    model = fetch.model
    for jid, name, v in zip(fetch.joint_ids(), fetch.planning_joints, limits.velocity):
        idx = model.joints[jid].idx_v
        urdf, sustained = model.velocityLimit[idx], SUSTAINED_EFFORT_SHARE * model.effortLimit[idx] / model.damping[idx]
        assert v == pytest.approx(min(urdf, sustained)), name
    wrist = limits.velocity[list(fetch.planning_joints).index("wrist_roll_joint")]
    assert wrist == pytest.approx(SUSTAINED_EFFORT_SHARE * 7.36 / 5.0) and wrist < 2.268
    assert limits.velocity[list(fetch.planning_joints).index("shoulder_pan_joint")] == pytest.approx(1.256)
