"""Intersection sampling on the shared scenes, with grasps from the real perception.

Every returned configuration and path is re-checked here with fresh checkers and FK,
not with the sampler's own workspaces; the cheap tests that prune pairs are checked for
soundness against the full collision checker and random configurations.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from _intersection_fixtures import SCENE_PARAMS, SCENES, SETTINGS, intersections, perceived, start_intersections
from regrasp.collision import Situation
from regrasp.errors import InvalidArgumentError
from regrasp.foliation.constraints import object_width_along
from regrasp.foliation.intersections import IntersectionSettings, sample_intersections
from regrasp.foliation.pruning import HandCheck, ReachModel, fits_between_fingers, select_grasps
from regrasp.geometry import rotation_angle
from regrasp.kinematics import IkSettings, grasp_pose, solve_ik
from regrasp.geometry import make_transform
from regrasp.perception import Grasps, flipped
from regrasp.specs import Box, Part

IK = IkSettings()
PATH_STEP = 0.05 + 1e-9


_CHECKERS: dict = {}


def checker(scene, situation: Situation, *, placed=None, grasp=None):
    """A checker of the scene in `situation`, built once per scene and situation (a
    build costs far more than a check) and set up anew on every call."""
    key = (id(scene), situation)
    if key not in _CHECKERS:
        _CHECKERS[key] = scene.make_checker()
    c = _CHECKERS[key]
    if placed is not None:
        c.place_object(placed)
    else:
        c.remove_object()
    if grasp is not None:
        c.attach_object(grasp)
        c.set_gripper_opening(min(object_width_along(scene.object.parts, grasp), scene.robot.gripper.max_opening_m))
    else:
        c.set_gripper_opening(None)
    c.set_situation(situation)
    return c


def path_steps_ok(path: np.ndarray) -> bool:
    return len(path) >= 2 and bool(np.all(np.abs(np.diff(path, axis=0)) <= PATH_STEP))


# ----------------------------------------------------------------------------- settings


@pytest.mark.parametrize("field, value", [("approach_distance_m", 0.0), ("lift_height_m", -0.1),
                                          ("ik_solutions_per_pair", 0), ("max_grasps", 1.5), ("max_pairs", 0),
                                          ("time_limit_s", math.nan), ("max_joint_step", 0.06),
                                          ("ik_restarts", -1), ("max_upward_approach", 2.0),
                                          ("reach_margin_m", -0.01), ("cartesian_step_m", 0.0)])
def test_settings_are_validated(field, value):
    with pytest.raises(InvalidArgumentError) as err:
        IntersectionSettings(**{field: value})
    assert err.value.name == field


def test_bad_inputs_name_the_argument():
    p = perceived("direct-can")
    g, hq, tau = p.grasps.poses[:4], p.high_quality[:4], p.torques[:4]
    rng = np.random.default_rng(0)
    cases = {"grasps": (g[:, :3], hq, tau, p.placements), "high_quality": (g, hq.astype(int), tau, p.placements),
             "torques": (g, hq, tau[:2], p.placements), "placements": (g, hq, tau, []),
             "placements[1]": (g, hq, tau, [p.placements[0], np.eye(3)])}
    for name, args in cases.items():
        with pytest.raises(InvalidArgumentError) as err:
            sample_intersections(p.scene, *args, rng=rng)
        assert err.value.name == name
    with pytest.raises(InvalidArgumentError) as err:
        sample_intersections(p.scene, g, hq, tau, p.placements, rng=0)  # type: ignore[arg-type]
    assert err.value.name == "rng"


# ----------------------------------------------------------------------------- every pair


@pytest.mark.parametrize("name", SCENE_PARAMS)
def test_grasp_and_pregrasp_configurations(name):
    p, res = perceived(name), intersections(name)
    scene, robot, data = p.scene, p.scene.robot, p.scene.make_data()
    assert res.items, "no reachable pair at all"
    for item in res.items:
        P = res.placements[item.placement_id]
        T = P @ res.grasps[item.grasp_id]
        reached = grasp_pose(robot, data, item.q_grasp)
        assert np.linalg.norm(reached[:3, 3] - T[:3, 3]) <= 1.5 * IK.tolerance_m
        assert rotation_angle(reached[:3, :3].T @ T[:3, :3]) <= 1.5 * IK.tolerance_rad
        robot.check_vector(item.q_grasp, limits=True)
        assert object_width_along(scene.object.parts, res.grasps[item.grasp_id]) <= robot.gripper.max_opening_m
        assert checker(scene, Situation.GRASPING, placed=P).is_valid(item.q_grasp)
        assert checker(scene, Situation.FREE, placed=P).is_valid(item.q_pregrasp)
        # the fingers closed on the object are clear too: every slide and lift starts here
        assert checker(scene, Situation.HOLDING_ON_TABLE, grasp=res.grasps[item.grasp_id]).is_valid(item.q_grasp)
        assert res.at(item.grasp_id, item.placement_id) is item
    assert len({(it.grasp_id, it.placement_id) for it in res.items}) == len(res.items)


@pytest.mark.parametrize("name", SCENE_PARAMS)
def test_approach_paths(name):
    p, res = perceived(name), intersections(name)
    scene, robot, data = p.scene, p.scene.robot, p.scene.make_data()
    d = SETTINGS.approach_distance_m
    for item in res.items:
        P = res.placements[item.placement_id]
        path = item.approach
        assert np.array_equal(path[0], item.q_pregrasp) and np.array_equal(path[-1], item.q_grasp)
        assert path_steps_ok(path)
        assert checker(scene, Situation.GRASPING, placed=P).is_path_valid(path)
        frames = np.array([grasp_pose(robot, data, q) for q in path])
        T = frames[-1]
        start = T[:3, 3] - d * T[:3, 0]
        assert np.linalg.norm(frames[0, :3, 3] - start) <= 1e-3
        # on the segment pre-grasp → grasp, the orientation fixed, moving forward
        rel = frames[:, :3, 3] - start
        along = rel @ T[:3, 0]
        off_line = np.linalg.norm(rel - along[:, None] * T[:3, 0], axis=1)
        assert off_line.max() <= 1e-3
        assert np.all(np.diff(along) >= -1e-4) and along[-1] == pytest.approx(d, abs=1e-3)
        assert max(rotation_angle(f[:3, :3].T @ T[:3, :3]) for f in frames) <= math.radians(1.0)


@pytest.mark.parametrize("name", SCENE_PARAMS)
def test_lift_paths(name):
    p, res = perceived(name), intersections(name)
    scene, robot, data = p.scene, p.scene.robot, p.scene.make_data()
    h = SETTINGS.lift_height_m
    lifted = [it for it in res.items if it.liftable]
    assert lifted
    for item in res.items:
        assert item.liftable == (item.lift is not None)
        if item.liftable:
            assert res.high_quality[item.grasp_id], "only high-quality grasps are lifted"
    for item in lifted:
        grasp = res.grasps[item.grasp_id]
        path = item.lift
        assert np.array_equal(path[0], item.q_grasp) and np.array_equal(path[-1], item.q_lifted)
        assert path_steps_ok(path)
        assert checker(scene, Situation.HOLDING_ON_TABLE, grasp=grasp).is_valid(path[0])
        up = checker(scene, Situation.HOLDING_LIFTED, grasp=grasp)
        assert up.is_edge_valid(path[0], path[1], check_ends=False) and up.is_path_valid(path[1:])
        frames = np.array([grasp_pose(robot, data, q) for q in path])
        z = frames[:, 2, 3]
        assert np.all(np.diff(z) >= -1e-4) and z[-1] - z[0] == pytest.approx(h, abs=1e-3)
        assert np.abs(frames[:, :2, 3] - frames[0, :2, 3]).max() <= 1e-3
        # the object's roll and pitch (= the grasp frame's tilt) stay fixed
        assert max(rotation_angle(f[:3, :3].T @ frames[0, :3, :3]) for f in frames) <= math.radians(1.0)


@pytest.mark.parametrize("name", SCENE_PARAMS)
def test_flipped_grasps_are_their_own_ids(name):
    res = intersections(name)
    n = len(res.grasps) // 2
    assert len(res.grasps) == 2 * n and n <= SETTINGS.max_grasps
    again = flipped(Grasps(res.grasps[:n], np.zeros(n), np.zeros(n)))
    assert np.allclose(res.grasps[n:], again.poses)
    assert np.array_equal(res.high_quality[n:], res.high_quality[:n])
    assert np.allclose(res.torques[n:], res.torques[:n])


# ----------------------------------------------------------------------------- scene facts


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in SCENES if n.startswith("rearrange-")])
def test_rearrange_scenes_cannot_lift_at_the_start(name):
    p = perceived(name)
    hq = p.high_quality
    assert hq.any()
    # every high-quality grasp the perception found (and its flip), at the start
    high = sample_intersections(p.scene, p.grasps.poses[hq], hq[hq], p.torques[hq], p.placements[:1],
                                rng=np.random.default_rng(0),
                                settings=IntersectionSettings(max_grasps=int(hq.sum()), time_limit_s=600.0))
    assert not high.stats.budget_exhausted
    assert high.items == ()
    res = start_intersections(name)
    assert not any(res.high_quality[it.grasp_id] for it in res.items)
    assert any(not res.high_quality[it.grasp_id] for it in res.items), "no low-quality grasp reachable at the start"


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in SCENES if n.startswith("direct-")])
def test_direct_scenes_can_lift_at_the_start(name):
    res = start_intersections(name)
    assert any(it.liftable for it in res.items)


@pytest.mark.parametrize("name", SCENE_PARAMS)
def test_every_goal_has_a_liftable_high_quality_grasp(name):
    res = intersections(name)
    assert res.goal_placement == 1
    assert any(it.liftable and it.placement_id == res.goal_placement for it in res.items)


# ----------------------------------------------------------------------------- budgets, determinism


def _same(a, b) -> bool:
    if len(a.items) != len(b.items) or not np.array_equal(a.grasps, b.grasps):
        return False
    for x, y in zip(a.items, b.items):
        if (x.grasp_id, x.placement_id, x.liftable) != (y.grasp_id, y.placement_id, y.liftable):
            return False
        if not (np.array_equal(x.q_grasp, y.q_grasp) and np.array_equal(x.approach, y.approach)):
            return False
        if x.liftable and not np.array_equal(x.lift, y.lift):
            return False
    return True


@pytest.mark.slow
def test_same_seed_same_intersections():
    p = perceived("rearrange-hammer-far")
    settings = IntersectionSettings(max_grasps=6, time_limit_s=600.0)
    runs = [sample_intersections(p.scene, p.grasps.poses, p.high_quality, p.torques, p.placements[:3],
                                 rng=np.random.default_rng(5), settings=settings) for _ in range(2)]
    assert runs[0].items and _same(*runs)
    assert runs[0].stats.pairs_tried == runs[1].stats.pairs_tried


def test_pair_budget_is_respected_and_reported():
    p = perceived("direct-can")
    settings = IntersectionSettings(max_grasps=8, max_pairs=3, ik_solutions_per_pair=1, time_limit_s=600.0)
    seen = []
    res = sample_intersections(p.scene, p.grasps.poses, p.high_quality, p.torques, p.placements,
                               rng=np.random.default_rng(0), settings=settings,
                               progress=lambda done, total: seen.append((done, total)))
    assert res.stats.budget_exhausted
    assert len(res.items) <= 3 and res.stats.ik_attempts <= 3
    assert seen and all(d <= t for d, t in seen) and [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_time_budget_is_reported(caplog):
    p = perceived("direct-can")
    settings = IntersectionSettings(max_grasps=8, time_limit_s=1e-6)
    with caplog.at_level(logging.INFO, logger="regrasp.foliation.intersections"):
        res = sample_intersections(p.scene, p.grasps.poses, p.high_quality, p.torques, p.placements,
                                   rng=np.random.default_rng(0), settings=settings)
    assert res.stats.budget_exhausted and res.items == ()
    assert "budget exhausted" in caplog.text


@pytest.mark.slow  # direct-cereal: the costliest perception of the four
def test_generous_budget_is_not_exhausted():
    res = intersections("direct-cereal")
    assert not res.stats.budget_exhausted
    s = res.stats
    assert s.pairs_tried >= s.ik_solutions >= 0 and s.ik_attempts > 0 and s.time_s > 0


def test_no_grasps_gives_an_empty_set():
    p = perceived("direct-can")
    res = sample_intersections(p.scene, np.zeros((0, 4, 4)), np.zeros(0, dtype=bool), np.zeros(0), p.placements,
                               rng=np.random.default_rng(0))
    assert res.items == () and res.grasps.shape == (0, 4, 4) and len(res.placements) == len(p.placements)


# ----------------------------------------------------------------------------- pruning is sound


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rearrange-bar-box", "direct-cereal"])
def test_hand_check_agrees_with_the_full_checker(name):
    """The hand test rejects exactly what the full checker finds for the hand links."""
    p = perceived(name)
    scene, robot, data = p.scene, p.scene.robot, p.scene.make_data()
    hand = HandCheck(robot, data, scene.table, scene.obstacles, scene.object.parts)
    hand_links = hand.links
    assert {"gripper_link", "l_gripper_finger_link", "r_gripper_finger_link"} <= hand_links
    assert not hand_links & {"forearm_roll_link", "wrist_flex_link"}, "only links the grasp pose fixes"
    P = p.placements[0]
    full = {s: checker(scene, s, placed=P) for s in (Situation.FREE, Situation.GRASPING)}
    # configurations whose hand is near the object: IK to jittered grasp poses
    rng = np.random.default_rng(3)
    qs = []
    for g in p.grasps.poses[rng.choice(len(p.grasps), 80, replace=False)]:
        T = P @ g
        T[:3, 3] += rng.normal(0, 0.01, 3)
        qs += solve_ik(robot, data, T, rng=rng, max_solutions=1, settings=IkSettings(restarts=2))
    assert len(qs) >= 10
    both = 0
    for q in qs:
        T = grasp_pose(robot, data, q)
        for situation, touch in ((Situation.FREE, False), (Situation.GRASPING, True)):
            expected = any(c.first in hand_links and c.kind in ("robot-env", "robot-object")
                           for c in full[situation].contacts(q))
            assert bool(hand.blocked(T, P, fingers_may_touch=touch)[0]) == expected
            both += expected
    assert both > 0, "the sample never touched anything: the test proves nothing"


def test_reach_bound_holds_everywhere():
    p = perceived("direct-can")
    robot, data = p.scene.robot, p.scene.make_data()
    reach = ReachModel.of(robot, data)
    assert reach.enabled
    qs = np.random.default_rng(0).uniform(robot.lower, robot.upper, size=(3000, robot.nq))
    slack = reach.slack_m(np.array([grasp_pose(robot, data, q) for q in qs]))
    assert slack.min() >= -1e-9
    assert slack.min() < 0.05, "the bound is far from tight"


def test_select_grasps_quota_and_preference():
    rng = np.random.default_rng(0)
    n = 60
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, 3] = rng.uniform(-0.1, 0.1, (n, 3))
    high = np.arange(n) < 10
    torques = rng.uniform(0, 1, n)
    usable = np.ones(n, dtype=bool)
    usable[5] = False
    preferred = np.zeros(n, dtype=bool)
    preferred[[20, 21, 22]] = True
    out = select_grasps(poses, high, torques, usable, 12, preferred=preferred)
    assert len(out) == 12 and len(set(out.tolist())) == 12 and 5 not in out
    assert high[out[:6]].all() and not high[out[6:]].any()
    assert {20, 21, 22} <= set(out.tolist())
    assert np.array_equal(out, select_grasps(poses, high, torques, usable, 12, preferred=preferred))
    # a class short of its half cedes the rest
    out = select_grasps(poses, high, torques, usable, 40)
    assert high[out].sum() == 9 and len(out) == 40


def test_an_object_wider_than_the_open_gripper_does_not_fit():
    bar = (Part(shape=Box(size=(0.2, 0.04, 0.04)), mass=0.2, pose=make_transform((0.0, 0.0, 0.02))),)

    def top_down(closing) -> np.ndarray:
        x, y = np.array([0.0, 0.0, -1.0]), np.asarray(closing, dtype=float)
        return make_transform((0.0, 0.0, 0.04), np.column_stack([x, y, np.cross(x, y)]))

    fits = fits_between_fingers(bar, np.array([top_down((0, 1, 0)), top_down((1, 0, 0))]), 0.0994)
    assert fits.tolist() == [True, False]  # across the 4 cm bar, along its 20 cm
