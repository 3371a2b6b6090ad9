"""Sampling the intersections of the foliations: where the robot can take, leave and lift.

For each (grasp, placement) pair, with T = placement · grasp the grasp frame in the world:

1. `q_grasp`: IK for T, collision-free with the object resting at the placement and the
   open fingers allowed to touch it (`Situation.GRASPING`); the object must fit between
   the open fingers (`object_width_along` at most the gripper's opening), since the
   checker lets the fingers pass through it;
2. the release: a Cartesian retreat along the grasp's -x by `approach_distance_m`,
   collision-free in GRASPING, whose end `q_pregrasp` is collision-free in FREE (the
   fingers clear of the object); its reverse is stored as `approach`; and `q_grasp`
   with the fingers closed on the object (`Situation.HOLDING_ON_TABLE`) is collision-free
   too (an obstacle between an open finger and the object would stop it short, and
   every slide or lift starts there);
3. for a high-quality grasp, the lift: straight up by `lift_height_m` holding the object
   (gripper closed on it), touching the table only at the first waypoint.

Cost: cheap vectorised tests (`pruning`) drop pairs the arm cannot reach before any IK;
IK is seeded with the same grasp's solution at the nearest placement already solved and
with nearby grasps' solutions at this placement; a hand that collides at T (wrist,
palm or fingers against the scene, or palm against the object) ends the pair at the
first IK solution, since no arm configuration can change that. Work is ordered so that a
budget cuts the least useful pairs: the start and goal placements first, then the other
placements nearest the start first with the grasps that can matter there (high-quality
ones and those reachable at the start), then the rest.

Grasp ids: the `max_grasps` selected grasps keep their selection order, followed (with
`flipped`) by the same grasps turned 180° about their approach axis (`perception.flipped`):
the same physical grasp with the wrist turned over, a different configuration for the
arm, and so a grasp of its own with its own manifolds. When none of them can be taken
at the start, up to `max_grasps` more variants clear of the hand there are tried at the
start and get the next ids: every plan begins with a grasp at the start.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..collision import CollisionChecker, Situation
from ..deadline import Deadline
from ..errors import InvalidArgumentError, KinematicsError
from ..geometry import RIGID_TOL, Transform, check_transform, real_array, yaw_of
from ..perception.predictors import flipped_poses
from ..kinematics import IkSettings, cartesian_path, solve_ik, translation
from ..scene import Scene
from .constraints import object_width_along
from .pruning import HandCheck, ReachModel, approach_ok, fits_between_fingers, select_grasps
from .records import GraspAtPlacement, IntersectionSet, IntersectionStats

log = logging.getLogger(__name__)

__all__ = ["IntersectionSampler", "IntersectionSettings", "sample_intersections"]

ProgressCallback = Callable[[int, int], None]
"""Called as ``progress(pairs_done, pairs_planned)`` after each pair that reached IK."""


@dataclass(frozen=True, kw_only=True)
class IntersectionSettings:
    """How `sample_intersections` samples (lengths in m, times in s).

    approach_distance_m: pre-grasp retreat along the grasp's -x.
    lift_height_m: how far a high-quality grasp lifts the object straight up.
    ik_solutions_per_pair: distinct collision-free IK solutions tried per pair until one
        passes the approach (and, high-quality, the lift); one intersection is kept.
    ik_restarts: random IK starts per solve, after the seeds and the reference.
    max_grasps: perception grasps considered (`pruning.select_grasps`).
    flipped: also consider each grasp turned 180° about its approach axis.
    max_pairs: most (grasp, placement) pairs that reach the IK stage (a fixed effort: a
        set cut by it is still the same for a seed).
    time_limit_s: wall-clock budget of the whole sampling (may be inf); a set it cuts
        depends on the clock (`stats.timed_out`), as does one a `Deadline` cuts.
    stop_without_start_or_goal: stop after the start and goal placements when no grasp
        is reachable at the start or none is liftable at the goal: every regrasp plan
        begins with a grasp at the start and ends lifting at the goal, so the other
        placements cannot help (`stats.stopped_early` says which).
    max_joint_step: largest joint change between path waypoints (rad or m); the plan
        format allows 0.05.
    cartesian_step_m: spacing of the IK-solved waypoints along approach and lift paths
        (joint-space interpolation fills in between: off the line by far under 1 mm).
    max_upward_approach: largest cosine between the approach axis and world up.
    reach_margin_m: slack added to the reach bound (it is already conservative).
    seeds_per_pair: most neighbouring solutions used as IK seeds.
    """

    approach_distance_m: float = 0.08
    lift_height_m: float = 0.08
    ik_solutions_per_pair: int = 2
    ik_restarts: int = 4
    max_grasps: int = 48
    flipped: bool = True
    max_pairs: int = 20000
    time_limit_s: float = 120.0
    max_joint_step: float = 0.045
    cartesian_step_m: float = 0.01
    max_upward_approach: float = 0.25
    reach_margin_m: float = 0.0
    seeds_per_pair: int = 3
    stop_without_start_or_goal: bool = False

    def __post_init__(self) -> None:
        for name in ("approach_distance_m", "lift_height_m", "max_joint_step", "cartesian_step_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InvalidArgumentError(name, "must be a positive finite number", value=v)
        v = self.time_limit_s
        if not (isinstance(v, (int, float)) and not math.isnan(v) and v > 0):
            raise InvalidArgumentError("time_limit_s", "must be a positive number of seconds (inf: none)", value=v)
        if self.max_joint_step > 0.05:
            raise InvalidArgumentError("max_joint_step", "must be at most 0.05 (the plan format's limit)",
                                       value=self.max_joint_step)
        for name in ("ik_solutions_per_pair", "max_grasps", "max_pairs"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1):
                raise InvalidArgumentError(name, "must be a positive integer", value=v)
        for name in ("ik_restarts", "seeds_per_pair"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 0):
                raise InvalidArgumentError(name, "must be a non-negative integer", value=v)
        if not (math.isfinite(self.max_upward_approach) and -1.0 <= self.max_upward_approach <= 1.0):
            raise InvalidArgumentError("max_upward_approach", "must be a cosine in [-1, 1]",
                                       value=self.max_upward_approach)
        if not (math.isfinite(self.reach_margin_m) and self.reach_margin_m >= 0):
            raise InvalidArgumentError("reach_margin_m", "must be a non-negative length (m)",
                                       value=self.reach_margin_m)


class _HandBlocked(Exception):
    """The hand collides at the target pose whatever the arm does."""


@dataclass
class _Counters:
    ik_attempts: int = 0
    ik_solutions: int = 0
    approach_failures: int = 0
    lift_failures: int = 0
    hand_blocked: int = 0
    time_ik_s: float = 0.0
    time_approach_s: float = 0.0
    time_lift_s: float = 0.0


@dataclass(eq=False)
class _PairSolver:
    """IK, approach and lift for one pair at a time; owns the workspaces (one per situation)."""

    scene: Scene
    settings: IntersectionSettings
    rng: np.random.Generator
    counters: _Counters = field(default_factory=_Counters)

    def __post_init__(self) -> None:
        scene, s = self.scene, self.settings
        self.robot = scene.robot
        self.data = scene.make_data()
        self.parts = scene.object.parts
        self.reference = np.asarray(scene.q_init if scene.q_init is not None else self.robot.q_default)
        self.free = scene.make_checker()
        self.grasping = self._clone(Situation.GRASPING)
        self.on_table = self._clone(Situation.HOLDING_ON_TABLE)
        self.lifted = self._clone(Situation.HOLDING_LIFTED)
        # Tight: the motion planner requires a manifold's start and goal to agree within
        # 1 mm / 1e-3 rad, and two IK solutions at the default tolerance can differ by twice it.
        self.ik = IkSettings(restarts=s.ik_restarts, tolerance_m=1e-5, tolerance_rad=1e-5)
        self.retreat = translation(-s.approach_distance_m, 0.0, 0.0)
        self.raise_ = translation(0.0, 0.0, s.lift_height_m)
        self.hand = HandCheck(self.robot, self.data, scene.table, scene.obstacles, self.parts)
        self.max_opening = self.robot.gripper.max_opening_m if self.robot.gripper else math.inf
        # What the checkers hold now: a pair's approach and lift (and the next pair at the
        # same placement, or with the same grasp) set them to the same poses again.
        self._placed: bytes | None = None
        self._held: bytes | None = None
        self._widths: dict[bytes, float] = {}  # a grasp's closing width, by its pose

    def _clone(self, situation: Situation) -> CollisionChecker:
        checker = self.free.clone()
        checker.set_object(self.parts, self.scene.object.name)
        checker.remove_object()
        checker.set_situation(situation)
        return checker

    def place(self, pose: Transform) -> None:
        """The object rests at `pose` for the following pairs."""
        key = np.ascontiguousarray(pose, dtype=float).tobytes()
        if key == self._placed:
            return
        self.free.place_object(pose)
        self.grasping.place_object(pose)
        self._placed = key

    # ---- the three steps
    def _accept(self, q: np.ndarray) -> bool:
        if self.grasping.is_valid(q):
            return True
        if any(c.first in self.hand.links and c.kind in ("robot-env", "robot-object")
               for c in self.grasping.contacts(q)):
            raise _HandBlocked
        return False

    def _ik(self, T: np.ndarray, seeds: Sequence[np.ndarray], count: int) -> list[np.ndarray]:
        t0 = time.perf_counter()
        self.counters.ik_attempts += 1
        try:
            found = solve_ik(self.robot, self.data, T, rng=self.rng, reference=self.reference, seeds=seeds,
                             max_solutions=count, settings=self.ik, accept=self._accept)
        finally:
            self.counters.time_ik_s += time.perf_counter() - t0
        self.counters.ik_solutions += len(found)
        return found

    def _approach(self, q: np.ndarray) -> np.ndarray | None:
        t0 = time.perf_counter()
        try:
            release = cartesian_path(self.robot, self.data, q, self.retreat, world_frame=False,
                                     step_m=self.settings.cartesian_step_m, max_joint_step=self.settings.max_joint_step,
                                     settings=self.ik)
        except KinematicsError:
            return None
        finally:
            self.counters.time_approach_s += time.perf_counter() - t0
        t0 = time.perf_counter()
        try:
            if not self.free.is_valid(release[-1]):
                return None
            approach = np.ascontiguousarray(release[::-1])
            return approach if self.grasping.is_path_valid(approach) else None
        finally:
            self.counters.time_approach_s += time.perf_counter() - t0

    def _hold_on_table(self, grasp: np.ndarray) -> None:
        """Set the holding checkers for `grasp`: object attached, fingers closed on it."""
        key = np.ascontiguousarray(grasp, dtype=float).tobytes()
        if key == self._held:
            return
        width = self._widths.get(key)
        if width is None:
            width = self._widths[key] = object_width_along(self.parts, grasp)
        opening = min(width, self.max_opening)
        for checker in (self.on_table, self.lifted):
            checker.attach_object(grasp)
            checker.set_gripper_opening(opening)
        self._held = key

    def _closes_clear(self, q: np.ndarray, grasp: np.ndarray) -> bool:
        """Whether the fingers, closed on the object, are clear of the scene at `q`: an
        obstacle between an open finger and the object would stop the finger short."""
        t0 = time.perf_counter()
        try:
            self._hold_on_table(grasp)
            return self.on_table.is_valid(q)
        finally:
            self.counters.time_approach_s += time.perf_counter() - t0

    def _lift(self, q: np.ndarray, grasp: np.ndarray) -> np.ndarray | None:
        t0 = time.perf_counter()
        try:
            self._hold_on_table(grasp)
            try:
                path = cartesian_path(self.robot, self.data, q, self.raise_, world_frame=True,
                                      step_m=self.settings.cartesian_step_m,
                                      max_joint_step=self.settings.max_joint_step, settings=self.ik)
            except KinematicsError:
                return None
            if not self.on_table.is_valid(path[0]):
                return None
            if not self.lifted.is_edge_valid(path[0], path[1], check_ends=False):
                return None
            return path if self.lifted.is_path_valid(path[1:]) else None
        finally:
            self.counters.time_lift_s += time.perf_counter() - t0

    def solve(self, grasp_id: int, placement_id: int, T: np.ndarray, grasp: np.ndarray, high: bool,
              seeds: Sequence[np.ndarray]) -> GraspAtPlacement | None:
        """The pair's intersection, or None when no tried IK solution passes."""
        try:
            candidates = self._ik(T, seeds, 1)
        except _HandBlocked:
            self.counters.hand_blocked += 1
            return None
        tried: list[np.ndarray] = []
        fallback: GraspAtPlacement | None = None
        approach_failed = lift_failed = False
        while candidates:
            for q in candidates:
                tried.append(q)
                approach = self._approach(q)
                if approach is None or not self._closes_clear(approach[-1], grasp):
                    approach_failed = True
                    continue
                item = GraspAtPlacement(grasp_id=grasp_id, placement_id=placement_id, q_pregrasp=approach[0].copy(),
                                        q_grasp=approach[-1].copy(), approach=approach)
                if not high:
                    return item
                lift = self._lift(approach[-1], grasp)
                if lift is not None:
                    return GraspAtPlacement(grasp_id=grasp_id, placement_id=placement_id,
                                            q_pregrasp=item.q_pregrasp, q_grasp=item.q_grasp, approach=approach,
                                            q_lifted=lift[-1].copy(), lift=lift)
                lift_failed = True
                fallback = fallback or item
            if len(tried) >= self.settings.ik_solutions_per_pair:
                break
            try:
                more = self._ik(T, (), self.settings.ik_solutions_per_pair + len(tried))
            except _HandBlocked:  # pragma: no cover - the first solve would have seen it
                break
            sep = self.ik.min_separation
            candidates = [q for q in more if all(np.max(np.abs(q - t)) >= sep for t in tried)]
            candidates = candidates[: self.settings.ik_solutions_per_pair - len(tried)]
        if fallback is None and approach_failed:
            self.counters.approach_failures += 1
        if lift_failed:
            self.counters.lift_failures += 1
        return fallback


# ---------------------------------------------------------------------------- validation

def _check_inputs(scene: Scene, grasps: np.ndarray, high_quality: np.ndarray, torques: np.ndarray,
                  placements: Sequence[Transform], rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
    if not isinstance(scene, Scene):
        raise InvalidArgumentError("scene", "must be a regrasp.Scene", value=type(scene).__name__)
    if scene.object is None or not scene.object.parts:
        raise InvalidArgumentError("scene", "has no object to grasp")
    if scene.table is None:
        raise InvalidArgumentError("scene", "has no table for the object to rest on")
    if not isinstance(rng, np.random.Generator):
        raise InvalidArgumentError("rng", "must be a numpy.random.Generator", value=type(rng).__name__)
    g = real_array(grasps, "grasps")
    if g.size == 0:
        g = g.reshape(0, 4, 4)
    if g.ndim != 3 or g.shape[1:] != (4, 4):
        raise InvalidArgumentError("grasps", "must be object-frame poses of shape (K, 4, 4)", value=g.shape)
    if not _plainly_rigid(g):  # the per-pose check names the first bad one
        g = np.array([check_transform(gk, f"grasps[{k}]") for k, gk in enumerate(g)]).reshape(-1, 4, 4)
    else:
        g = np.array(g, dtype=np.float64)
    k = len(g)
    hq = np.asarray(high_quality)
    if hq.shape != (k,) or hq.dtype != bool:
        raise InvalidArgumentError("high_quality", f"must be a bool array of shape ({k},)", value=hq.shape)
    tau = np.asarray(torques, dtype=float)
    if tau.shape != (k,) or not np.all(np.isfinite(tau)):
        raise InvalidArgumentError("torques", f"must be a finite array of shape ({k},) (N·m)", value=tau.shape)
    poses = [check_transform(p, f"placements[{i}]") for i, p in enumerate(placements)]
    if not poses:
        raise InvalidArgumentError("placements", "must hold at least the start placement")
    for p in poses:
        p.setflags(write=False)
    return g, hq, tau, poses


def _plainly_rigid(poses: np.ndarray) -> bool:
    """Whether every pose (K,4,4) passes `check_transform` with room to spare (one batched
    test for a thousand grasps; a pose near the tolerance goes through the exact check)."""
    if not np.all(np.isfinite(poses)):
        return False
    rot = poses[:, :3, :3]
    err = np.abs(np.matmul(rot.transpose(0, 2, 1), rot) - np.eye(3)).max(initial=0.0)
    bottom = np.abs(poses[:, 3] - (0.0, 0.0, 0.0, 1.0)).max(initial=0.0)
    return bool(err <= 0.5 * RIGID_TOL and bottom <= 0.5 * RIGID_TOL and np.all(np.linalg.det(rot) > 0))


def _placement_distance(a: np.ndarray, b: np.ndarray) -> float:
    """xy distance (m) plus heading difference weighted 0.1 m per rad."""
    dyaw = abs((yaw_of(a) - yaw_of(b) + math.pi) % (2 * math.pi) - math.pi)
    return float(np.linalg.norm(a[:2, 3] - b[:2, 3]) + 0.1 * dyaw)


# ---------------------------------------------------------------------------- sampling

def sample_intersections(scene: Scene, grasps: np.ndarray, high_quality: np.ndarray, torques: np.ndarray,
                         placements: Sequence[Transform], *, rng: np.random.Generator,
                         settings: IntersectionSettings = IntersectionSettings(),
                         progress: ProgressCallback | None = None, deadline: Deadline | None = None,
                         prior: IntersectionSet | None = None) -> IntersectionSet:
    """The reachable (grasp, placement) pairs and their intersection configurations.

    grasps: (K,4,4) grasp-frame poses in the object frame; high_quality (K,) bool and
    torques (K,) N·m for the predicted COM; placements: world poses, the start first and
    the goal second (a single placement serves as both). Only `rng` is drawn from, so a
    seed gives the same set unless the time limit cuts the work (`budget_exhausted`).

    The selected grasps (`settings.max_grasps` of them, and their flips) are sampled
    co-parameters, as the placements are; `budget_exhausted` says that
    `settings.max_pairs` (pairs that reach IK), `settings.time_limit_s` or `deadline` left
    some of their pairs unexamined, and `timed_out` that the clock did (then the set
    depends on the machine's speed, and proves nothing about the pairs left open).

    prior: a complete (not timed-out) earlier sampling of the same scene with the same
    geometric settings: a pair whose grasp and placement it holds, and which it solved
    in full (lifted, for a high-quality grasp), is taken from it instead of solved again;
    the others are solved afresh (with this call's IK effort). A seed and a prior give
    the same set.

    To stop at a deadline and go on later with exactly the same draws, use
    `IntersectionSampler` (this is its single `advance`).

    Stats: `pairs_tried` counts the pairs of selected grasp ids and placements answered:
    those the reach, approach and width tests rejected and those examined further;
    `ik_attempts` the IK solves; `ik_solutions` the collision-free solutions they found;
    `approach_failures` / `lift_failures` the pairs whose every solution failed the
    approach / whose high-quality grasp could not be lifted.
    """
    sampler = IntersectionSampler(scene, grasps, high_quality, torques, placements, rng=rng, settings=settings,
                                  progress=progress, prior=prior)
    return sampler.advance(deadline)


class IntersectionSampler:
    """`sample_intersections` in slices: `advance(deadline)` samples until the deadline (or
    the end) and returns the set so far; the next `advance` resumes at the very pair where
    the last one stopped, with the generator in the same state, so the complete set is the
    same however the work was sliced. `complete`: nothing is left to examine (the last set
    is then the one an uncut `sample_intersections` gives)."""

    def __init__(self, scene: Scene, grasps: np.ndarray, high_quality: np.ndarray, torques: np.ndarray,
                 placements: Sequence[Transform], *, rng: np.random.Generator,
                 settings: IntersectionSettings = IntersectionSettings(),
                 progress: ProgressCallback | None = None, prior: IntersectionSet | None = None) -> None:
        g_in, hq_in, tau_in, poses = _check_inputs(scene, grasps, high_quality, torques, placements, rng)
        self.settings = settings
        self.complete = False
        self._active_s = 0.0
        self._timed_out = False
        self._snapshot: IntersectionSet | None = None
        self._st: dict = {}
        self._work = self._pairs(scene, g_in, hq_in, tau_in, poses, rng, progress, _reusable(prior))

    def advance(self, deadline: Deadline | None = None, *, pairs: int | None = None) -> IntersectionSet:
        """Sample until `deadline` (None: no deadline; `settings.time_limit_s` still counts
        the time of every slice), until `pairs` more pairs were examined (a slice whose end
        does not depend on the clock), or to the end; the set so far."""
        if self.complete and self._snapshot is not None:
            return self._snapshot
        if pairs is not None and (isinstance(pairs, bool) or not isinstance(pairs, (int, np.integer)) or pairs < 1):
            raise InvalidArgumentError("pairs", "must be a positive integer or None", value=pairs)
        t = time.perf_counter()
        limit = self.settings.time_limit_s
        self._timed_out = False
        stop_at = None if pairs is None or not self._st else self._st["tally"]["examined"] + pairs
        for _ in self._work:  # each step is one pair (the first also the cheap tests)
            if self._active_s + (time.perf_counter() - t) > limit or (deadline is not None and deadline.expired()):
                self._timed_out = True
                break
            if stop_at is None and pairs is not None:
                stop_at = self._st["tally"]["examined"] + pairs
            elif stop_at is not None and self._st["tally"]["examined"] >= stop_at:
                break
        else:
            self.complete = True
        self._active_s += time.perf_counter() - t
        self._snapshot = self._result()
        return self._snapshot

    def _result(self) -> IntersectionSet:
        st = self._st
        items = sorted(st["items"], key=lambda it: (it.placement_id, it.grasp_id))
        c, tally = st["counters"], st["tally"]
        exhausted = st["exhausted"] or self._timed_out
        stats = IntersectionStats(pairs_tried=tally["examined"] + int((~st["feasible"]).sum()), ik_attempts=c.ik_attempts,
                                  ik_solutions=c.ik_solutions, approach_failures=c.approach_failures,
                                  lift_failures=c.lift_failures, time_s=self._active_s, budget_exhausted=exhausted,
                                  timed_out=self._timed_out, pairs_planned=st["planned"],
                                  pairs_examined=tally["examined"], pairs_reused=tally["reused"],
                                  stopped_early=st["stopped_early"])
        timings = {"total_s": self._active_s, "ik_s": c.time_ik_s, "approach_s": c.time_approach_s,
                   "lift_s": c.time_lift_s, "pairs_after_cheap_tests": st["planned"],
                   "pairs_examined": tally["examined"], "pairs_to_ik": tally["ik"],
                   "hand_blocked": tally["blocked"] + c.hand_blocked}
        log.info("intersections: %d reachable (%d liftable) of %d pairs examined, %d blocked at the hand, %d sent to "
                 "IK, in %.2f s (IK %.2f s, approach %.2f s, lift %.2f s)%s", len(items),
                 sum(it.liftable for it in items), tally["examined"], timings["hand_blocked"], tally["ik"],
                 self._active_s, c.time_ik_s, c.time_approach_s, c.time_lift_s,
                 "; budget exhausted (time ran out)" if self._timed_out else "; budget exhausted" if exhausted else
                 (f"; stopped: {st['stopped_early']}" if st["stopped_early"] else ""),
                 extra={"intersection_timings": timings})
        return IntersectionSet(placements=tuple(st["poses"]), grasps=st["ids_poses"], high_quality=st["ids_high"],
                               torques=st["ids_tau"], items=tuple(items), start_placement=0,
                               goal_placement=st["goal_id"], stats=stats)

    def _pairs(self, scene: Scene, g_in: np.ndarray, hq_in: np.ndarray, tau_in: np.ndarray, poses: list[np.ndarray],
               rng: np.random.Generator, progress: ProgressCallback | None, reuse: dict):
        """The whole sampling as a generator: it yields before every pair it examines."""
        t_start = time.perf_counter()
        s = self.settings
        st = self._st
        goal_id = 1 if len(poses) > 1 else 0
        solver = _PairSolver(scene, s, rng)
        hand, retreat = solver.hand, solver.retreat
        k = len(g_in)
        items: list[GraspAtPlacement] = []
        tally = {"examined": 0, "ik": 0, "blocked": 0, "reused": 0}
        st.update(items=items, tally=tally, counters=solver.counters, exhausted=False, stopped_early=None,
                  feasible=np.zeros((len(poses), 0), dtype=bool), planned=0, poses=poses, goal_id=goal_id,
                  ids_poses=np.zeros((0, 4, 4)), ids_high=np.zeros(0, dtype=bool), ids_tau=np.zeros(0))
        yield  # the first check comes before the cheap tests

        def hand_clear(T: np.ndarray, p: int) -> np.ndarray:
            """(N,) whether the hand is clear at grasps T (N,4,4) and their pre-grasps."""
            return ~(hand.blocked(T, poses[p], fingers_may_touch=True)
                     | hand.blocked(T @ retreat, poses[p], fingers_may_touch=False))

        # -- cheap tests over every grasp variant × placement; the hand at the start
        variants_in = np.concatenate([g_in, flipped_poses(g_in)]) if s.flipped else g_in
        world = np.einsum("pij,gjk->pgik", np.asarray(poses), variants_in)
        flat = world.reshape(-1, 4, 4)
        ok = (ReachModel.of(scene.robot, solver.data).slack_m(flat) + s.reach_margin_m >= 0)
        ok &= approach_ok(flat, scene.table.top_height, s.approach_distance_m, s.max_upward_approach)
        ok = ok.reshape(len(poses), len(variants_in))
        ok &= fits_between_fingers(scene.object.parts, variants_in, solver.max_opening)[None, :]
        start_clear = ok[0].copy()
        start_clear[start_clear] = hand_clear(world[0, start_clear], 0)

        def fold(per_variant: np.ndarray) -> np.ndarray:
            """Per input grasp: true when the grasp or its flip is."""
            return per_variant[:k] | per_variant[k:] if s.flipped else per_variant

        chosen = select_grasps(g_in, hq_in, tau_in, fold(ok.any(axis=0)), s.max_grasps, preferred=fold(start_clear))
        sel = np.concatenate([chosen, chosen + k]) if s.flipped else chosen
        n_ids = len(sel)
        ids_poses = variants_in[sel]
        ids_high = hq_in[sel % k] if k else np.zeros(0, dtype=bool)
        ids_tau = tau_in[sel % k] if k else np.zeros(0)
        feasible = ok[:, sel]                                  # (P, G) over the new grasp ids
        clear_at_start = start_clear[sel]
        st.update(ids_poses=ids_poses, ids_high=ids_high, ids_tau=ids_tau, feasible=feasible,
                  planned=int(feasible.sum()))
        log.info("intersections: %d grasps (%d high-quality) of %d (%d usable, %d clear at the start) selected%s, "
                 "%d placements; %d of %d pairs pass the reach, approach and width tests", len(chosen),
                 int(hq_in[chosen].sum()), k, int(fold(ok.any(axis=0)).sum()), int(fold(start_clear).sum()),
                 " with their flips" if s.flipped else "", len(poses), int(feasible.sum()), feasible.size)

        # -- work order: start and goal; others nearest the start, useful grasps first; the rest
        others = sorted(range(len(poses)), key=lambda p: (_placement_distance(poses[p], poses[0]), p))
        others = [p for p in others if p not in (0, goal_id)]
        gdist = _grasp_neighbours(ids_poses)
        pdist = np.array([[_placement_distance(a, b) for b in poses] for a in poses])
        solved: dict[tuple[int, int], np.ndarray] = {}

        def run(p: int, gids: Sequence[int]):
            """Examine the pairs of placement `p`, yielding before each; False: max_pairs reached."""
            before = len(items)
            solver.place(poses[p])
            T_all = np.einsum("ij,gjk->gik", poses[p], ids_poses[list(gids)]) if gids else np.zeros((0, 4, 4))
            clear = clear_at_start[list(gids)] if p == 0 else hand_clear(T_all, p)
            for g, T, free in zip(gids, T_all, clear):
                if tally["ik"] >= s.max_pairs:
                    st["exhausted"] = True
                    return False
                yield
                solver.place(poses[p])  # another slice's work may have come between
                tally["examined"] += 1
                known = reuse.get(_pair_key(ids_poses[g], poses[p])) if reuse else None
                if known is not None:
                    tally["reused"] += 1
                    item = replace(known, grasp_id=g, placement_id=p)
                    items.append(item)
                    solved[(g, p)] = item.q_grasp
                elif not free:
                    tally["blocked"] += 1
                else:
                    tally["ik"] += 1
                    seeds = _seeds(g, p, solved, gdist, pdist, s.seeds_per_pair)
                    item = solver.solve(g, p, T, ids_poses[g], bool(ids_high[g]), seeds)
                    if item is not None:
                        items.append(item)
                        solved[(g, p)] = item.q_grasp
                if progress is not None:
                    progress(tally["examined"], st["planned"])
            log.debug("placement %d: %d of %d pairs reachable (%.1f s so far)", p, len(items) - before, len(gids),
                      time.perf_counter() - t_start)
            return True

        go = yield from run(0, [g for g in range(n_ids) if feasible[0, g]])
        if go and not any(p == 0 for (_, p) in solved):
            # Nothing selected can be grasped where the object lies, and every plan starts
            # there: try the other grasp variants clear of the hand at the start as well.
            spare = np.flatnonzero(start_clear & ~np.isin(np.arange(len(variants_in)), sel))[:s.max_grasps]
            if len(spare):
                sel = np.concatenate([sel, spare])
                ids_poses, ids_high, ids_tau = variants_in[sel], hq_in[sel % k], tau_in[sel % k]
                feasible, clear_at_start = ok[:, sel], start_clear[sel]
                gdist = _grasp_neighbours(ids_poses)
                st.update(ids_poses=ids_poses, ids_high=ids_high, ids_tau=ids_tau, feasible=feasible,
                          planned=int(feasible.sum()))
                log.info("intersections: no selected grasp reachable at the start; trying %d more there", len(spare))
                go = yield from run(0, list(range(n_ids, len(sel))))
                n_ids = len(sel)
        if go and goal_id != 0:
            go = yield from run(goal_id, [g for g in range(n_ids) if feasible[goal_id, g]])
        if go and s.stop_without_start_or_goal:
            if not any(it.placement_id == 0 for it in items):
                st["stopped_early"] = "no grasp is reachable at the start placement"
            elif not any(it.placement_id == goal_id and it.liftable for it in items):
                st["stopped_early"] = "no high-quality grasp is reachable and liftable at the goal placement"
            go = st["stopped_early"] is None
        at_start = {g for (g, p) in solved if p == 0}
        useful = [g for g in range(n_ids) if ids_high[g] or g in at_start]
        rest = [g for g in range(n_ids) if not (ids_high[g] or g in at_start)]
        for group in (useful, rest):
            for p in others:
                if go:
                    go = yield from run(p, [g for g in group if feasible[p, g]])


def _pair_key(grasp: np.ndarray, placement: np.ndarray) -> bytes:
    """A (grasp pose, placement pose) pair as exact bytes (the same pose gives the same key)."""
    return np.ascontiguousarray(grasp, dtype=float).tobytes() + np.ascontiguousarray(placement, dtype=float).tobytes()


def _reusable(prior: IntersectionSet | None) -> dict[bytes, GraspAtPlacement]:
    """The fully solved pairs of a complete earlier sampling, by pose (empty without one).

    A timed-out prior is refused: which of its pairs were answered depends on the clock."""
    if prior is None:
        return {}
    if not isinstance(prior, IntersectionSet):
        raise InvalidArgumentError("prior", "must be an IntersectionSet", value=type(prior).__name__)
    if prior.stats.timed_out:
        raise InvalidArgumentError("prior", "was cut by the clock: reusing it would make the set depend on time")
    return {_pair_key(prior.grasps[it.grasp_id], prior.placements[it.placement_id]): it for it in prior.items
            if it.liftable or not prior.high_quality[it.grasp_id]}


def _grasp_neighbours(poses: np.ndarray) -> np.ndarray:
    """(G,G) distances between grasp variants (object frame), sign-aware: a flipped
    variant is far from its original, since its arm configuration is."""
    if len(poses) == 0:
        return np.zeros((0, 0))
    p, x, y = poses[:, :3, 3], poses[:, :3, 0], poses[:, :3, 1]
    return (np.linalg.norm(p[:, None] - p[None], axis=2) / 0.03 + np.linalg.norm(x[:, None] - x[None], axis=2)
            + np.linalg.norm(y[:, None] - y[None], axis=2))


def _seeds(g: int, p: int, solved: dict[tuple[int, int], np.ndarray], gdist: np.ndarray, pdist: np.ndarray,
           count: int) -> list[np.ndarray]:
    """IK seeds: this grasp at the nearest solved placement, then nearby grasps here."""
    if count == 0:
        return []
    out: list[np.ndarray] = []
    for q in np.argsort(pdist[p], kind="stable"):
        if int(q) != p and (g, int(q)) in solved:
            out.append(solved[(g, int(q))])
            break
    for h in np.argsort(gdist[g], kind="stable")[1:8]:
        if len(out) >= count:
            break
        if (int(h), p) in solved:
            out.append(solved[(int(h), p)])
    return out
