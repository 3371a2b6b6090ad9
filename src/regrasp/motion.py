"""Motion planning on one manifold at a time, with one roadmap per manifold reused.

`MotionPlanner(scene).plan(start, goal, constraint=..., time_limit_s=..., seed=...)`
answers one query with a typed `MotionResult`. The planner keeps a compiled
`LazyPRM` (and its own collision world) per manifold — a constraint plus the
situation it holds in (object pose or grasp, gripper opening) — so that re-planning
on the same manifold reuses the roadmap, as the task planner does again and again.
"""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from . import _lazyprm
from .collision import CollisionChecker, Situation, built_checker
from .errors import InvalidArgumentError
from .foliation.constraints import ConstraintKind, ManifoldConstraint, UserConstraint, object_width_along
from .geometry import Transform, invert
from .scene import Scene
from .specs import ConstraintSpec, ObjectSpec
from .trajectory import PathResult, PathStatus

log = logging.getLogger(__name__)

START_TOLERANCE_M = 1e-3     # FORMATS: start/goal on the manifold, height within 1 mm
START_TOLERANCE_RAD = 1e-3   # and angles within 1e-3 rad
PATH_TOLERANCE_M = 2e-3      # every waypoint: height within 2 mm
PATH_TOLERANCE_RAD = math.radians(1.0)  # and tilt within 1 degree
MAX_JOINT_STEP = 0.05        # rad or m between waypoints, in every joint


@dataclass(frozen=True, kw_only=True)
class PlannerSettings:
    """LazyPRM settings: the one definition of their defaults. The compiled core has none of
    its own; it receives these, every field, in one struct.

    resolution_m: largest motion of any robot or held-object point between two checked
        states of an edge, in metres.
    max_step: largest change of any joint between two path waypoints (rad or m).
    interp_step: constrained-interpolation step, joint-space norm (rad).
    stray_factor: a projected step longer than `stray_factor * interp_step` is rejected.
    tolerance: projection tolerance on |F| (metres, or the sine of the tilt).
    max_newton: Newton iterations per projection.
    k_neighbors: roadmap connections per new vertex.
    max_edge: longest roadmap edge, joint-space norm (rad).
    batch: samples added to the roadmap in each densification round when it has no path
        yet; multiplied by `batch_growth` after each round (the default 1.0 keeps it
        constant), capped at 4096.
    shortcut_rounds: shortcut attempts on a found path whose route is all new; a route
        partly proven by earlier queries gets its new share of them.
    tree_range: longest tree extension in free space, joint-space norm (rad).
    tree_range_constrained: longest tree extension on a manifold (rad).
    tree_rounds: tree extensions per round before the roadmap is densified.
    min_extension: shortest partial tree extension kept (rad, joint-space norm).
    partial_extension: keep the free part of a blocked tree extension (free space).
    batch_growth: factor applied to `batch` after each densification round (>= 1).
    lazy_routes_per_round: candidate roadmap routes validated per round before the
        trees grow again.
    escape_distance_m: length of the Cartesian escapes of the grasp frame (back along
        its approach axis, up, and both) seeded from the query's ends; 0 turns them off.
    escape_step_m: their step (m).
    lazy_trees: tree edges are collision-checked only when a route between the trees
        uses them (as the roadmap's edges are); False checks each as it is added.
    unknown_edge_factor: search cost of an unchecked edge per unit length (>= 1), so
        that routes already proven are reused before new ones are tried.
    absorb_spacing: a solved path enters the roadmap as validated edges with a vertex
        about this often (rad), for the next query on the manifold.
    local_fraction: share of tree extensions grown from a vertex drawn uniformly from the
        tree toward a Gaussian sample around it (the rest go from the nearest vertex toward
        a uniform sample), so that a tree shut in a pocket keeps growing from inside it.
    probe_midpoints: before a route's edges are checked in full, the midpoint of each of its
        unchecked straight edges is checked (each edge once), so that the edge that blocks
        the route costs one check, not the full checks of the free edges before it; with
        `lazy_trees`, a new free-space tree edge has its midpoint checked as it is grown.
        The paths change (another edge may be found blocked first), their rules do not.
    domain_factor: a dynamic domain for the trees' extensions toward uniform samples: once
        an extension from a tree vertex is blocked, the vertex is extended toward a uniform
        sample (whose nearest tree vertex it is) only when the sample lies within
        `domain_factor` tree ranges of it; a farther sample is dropped without a collision
        check; so is a tree's connection toward the other tree's new vertex when its
        first step would leave from such a vertex farther than that from the target. A
        vertex on a tree's frontier facing an obstacle then stops spending a blocked
        check on most samples; it still grows by local growth. Free space only (on a
        manifold, a sample drawn again costs a projection). 0 turns it off.

    Every field's allowed range is `regrasp._lazyprm.SETTINGS` (what the compiled core
    accepts); `max_step` lies in [1e-4, 0.05], `resolution_m` in [1e-5, 10] m,
    `interp_step` and `escape_step_m` >= 1e-4, the integer fields within caps that
    keep the core's arithmetic in range (`batch` and `k_neighbors` <= 4096,
    `tree_rounds` <= 2^20, `max_newton` <= 10^4).
    """

    resolution_m: float = 0.01
    max_step: float = MAX_JOINT_STEP
    interp_step: float = 0.04
    stray_factor: float = 2.0
    tolerance: float = 1e-5
    max_newton: int = 50
    k_neighbors: int = 12
    max_edge: float = 1.5
    batch: int = 64
    shortcut_rounds: int = 20
    tree_range: float = 1.0
    tree_range_constrained: float = 0.6
    tree_rounds: int = 256
    min_extension: float = 0.05
    partial_extension: bool = False
    batch_growth: float = 1.0
    lazy_routes_per_round: int = 8
    escape_distance_m: float = 0.6
    escape_step_m: float = 0.01
    lazy_trees: bool = True
    unknown_edge_factor: float = 6.0
    absorb_spacing: float = 0.3
    local_fraction: float = 0.3
    probe_midpoints: bool = True
    domain_factor: float = 4.0

    def __post_init__(self) -> None:
        # one table of ranges, the core's (`_lazyprm.SETTINGS`): integers that fit its C
        # ints without overflow, and step lower bounds that keep every edge's waypoint
        # count within 2^24 (max_step >= 1e-4 rad or m; 1e-12 once wrapped the count and
        # returned waypoints 0.96 rad apart). The core checks the same table when it
        # receives these settings (`LazyPRM(world, lower, upper, settings)`).
        _lazyprm.check_settings(self)
        if self.max_step > MAX_JOINT_STEP:
            raise InvalidArgumentError("max_step", f"must be <= {MAX_JOINT_STEP} (the path format's limit)",
                                       value=self.max_step)


@dataclass(frozen=True, kw_only=True)
class MotionStats:
    """Counters of one query. `planning_time_s` is the search itself (endpoint checks
    and LazyPRM); `setup_time_s` the one-off cost of a new manifold's collision world."""

    planning_time_s: float = 0.0
    setup_time_s: float = 0.0
    collision_checks: int = 0
    clearance_certificates: int = 0
    roadmap_nodes: int = 0
    roadmap_edges: int = 0
    samples: int = 0
    projections_failed: int = 0
    searches: int = 0
    roadmap_reused: bool = False


@dataclass(frozen=True, kw_only=True, eq=False)
class MotionResult:
    """Outcome of one motion query. `path` is (N, nq); empty unless solved. `core_stats` is the
    compiled core's own account of the query (where its time and checks went, for profiling;
    None when the query ended before the core ran)."""

    status: PathStatus
    path: np.ndarray
    stats: MotionStats
    reason: str | None = None
    core_stats: _lazyprm.CoreStats | None = None

    @property
    def solved(self) -> bool:
        return self.status is PathStatus.SOLVED

    def to_path_result(self, name: str, joint_names: Sequence[str]) -> PathResult:
        """The `regrasp.path/1` document of this result."""
        return PathResult(name=name, status=self.status, joint_names=tuple(joint_names), path=self.path,
                          stats={k: v for k, v in asdict(self.stats).items()}, reason=self.reason)


@dataclass(eq=False)
class _Roadmap:
    """What the planner keeps per manifold it has planned on (a foliation leaf, or a
    user constraint's manifold): its collision world, its compiled roadmap and the
    constraint that defines it."""

    checker: CollisionChecker
    prm: _lazyprm.LazyPRM
    constraint: ManifoldConstraint | UserConstraint
    queries: int = 0


DEFAULT_MAX_ROADMAPS = 512
"""Roadmaps a `MotionPlanner` keeps by default: a hundred times what one regrasp plan builds (4 or
5 on the sample scenes, with either task planner), so a plan never loses one to eviction; the
bound only caps the memory of a planner that lives through many plans."""


class MotionPlanner:
    """Plans single motions in a scene; one roadmap per manifold, reused across queries.

    `max_roadmaps` bounds how many manifolds keep their roadmap (and collision world): past
    it, the least recently used one is dropped and rebuilt if it is asked for again.
    """

    def __init__(self, scene: Scene, settings: PlannerSettings = PlannerSettings(), *,
                 max_roadmaps: int = DEFAULT_MAX_ROADMAPS) -> None:
        if isinstance(max_roadmaps, bool) or not isinstance(max_roadmaps, (int, np.integer)) or max_roadmaps < 1:
            raise InvalidArgumentError("max_roadmaps", "must be an integer >= 1", value=max_roadmaps)
        self.scene = scene
        self.settings = settings
        self.max_roadmaps = int(max_roadmaps)
        self.data = scene.make_data()
        self._manifolds: OrderedDict[tuple, _Roadmap] = OrderedDict()
        self._template: CollisionChecker | None = None

    def fresh_checker(self) -> CollisionChecker:
        """A checker of this planner's scene, cloned from one built per planner (meshes built once);
        public because the planning loop checks goals and lifts against the same world."""
        if self._template is None:
            self._template = built_checker(self.scene.robot, self.scene.table, self.scene.obstacles,
                                           resolution_m=self.settings.resolution_m)
        return self._template.clone()

    # ---------------------------------------------------------------- manifolds
    def clear(self) -> None:
        """Drop every roadmap."""
        self._manifolds.clear()

    @property
    def manifold_count(self) -> int:
        return len(self._manifolds)

    def _manifold(self, key: tuple, constraint: ManifoldConstraint | UserConstraint, *, held: ObjectSpec | None,
                  grasp: Transform | None, object_pose: Transform | None, situation: Situation,
                  opening_m: float | None) -> tuple[_Roadmap, bool]:
        found = self._manifolds.get(key)
        if found is not None:
            self._manifolds.move_to_end(key)
            return found, True
        robot = self.scene.robot
        checker = self.fresh_checker()
        obj = held if held is not None else self.scene.object
        if obj is not None:
            checker.set_object(obj.parts, obj.name)
            if held is not None and grasp is not None:
                checker.attach_object(grasp)
            elif object_pose is not None:
                checker.place_object(object_pose)
            else:
                checker.remove_object()
        checker.set_gripper_opening(opening_m)
        checker.set_situation(situation)
        prm = _lazyprm.LazyPRM(checker.world, robot.lower, robot.upper, self.settings)
        ee = robot.model.frames[robot.ee_frame_id]
        prm.set_grasp_frame(int(ee.parentJoint), np.asarray(ee.placement.homogeneous) @ robot.T_ee_grasp)
        if isinstance(constraint, ManifoldConstraint):
            if constraint.kind is not ConstraintKind.NONE:
                ee = robot.model.frames[robot.ee_frame_id]
                T_body_object = np.asarray(ee.placement.homogeneous) @ robot.T_ee_grasp @ invert(constraint.grasp)
                kind = _lazyprm.SLIDE if constraint.kind is ConstraintKind.SLIDE else _lazyprm.UPRIGHT
                support = None if constraint.support is None else constraint.support.core_args()
                prm.set_constraint(kind, int(ee.parentJoint), T_body_object, constraint.z0, constraint.up_in_object,
                                   support=support)
        else:
            prm.set_constraint(_lazyprm.USER, user=constraint)
        manifold = _Roadmap(checker=checker, prm=prm, constraint=constraint)
        self._manifolds[key] = manifold
        while len(self._manifolds) > self.max_roadmaps:
            self._manifolds.popitem(last=False)
        return manifold, False

    # ---------------------------------------------------------------- queries
    def plan(self, start: Mapping[str, float] | Sequence[float], goal: Mapping[str, float] | Sequence[float], *,
             constraint: ConstraintSpec | ManifoldConstraint | UserConstraint | None = None,
             object_pose: Transform | None = None, held_object: ObjectSpec | None = None,
             situation: Situation | None = None, gripper_opening_m: float | None = None,
             time_limit_s: float = 10.0, seed: int = 0) -> MotionResult:
        """Plan from `start` to `goal` on one manifold.

        constraint: None (free motion), a query's `ConstraintSpec` (object held in a grasp,
            slide or upright, reference values taken at `start`), a `ManifoldConstraint`
            with explicit reference values, or a `UserConstraint` written in Python.
        object_pose: in free motion, where the scene's object rests (an obstacle); default
            its start pose if the scene has an object.
        held_object: with a `ManifoldConstraint`, the object held in its grasp (default:
            none — the constraint applies to the grasp frame and nothing is attached).
        situation: which contacts are allowed (default: FREE for free motion,
            HOLDING_ON_TABLE for slide, HOLDING_LIFTED for upright).
        gripper_opening_m: pad distance; default open in free motion, closed on the held
            object's width while holding.
        time_limit_s: wall-clock limit in seconds; `seed`: the random seed.
        """
        t0 = time.perf_counter()
        robot = self.scene.robot
        if (isinstance(time_limit_s, bool) or not isinstance(time_limit_s, (int, float, np.integer, np.floating))
                or not time_limit_s > 0):
            raise InvalidArgumentError("time_limit_s", "must be a positive number of seconds", value=time_limit_s)
        # a limit beyond the core's (~31 years, infinity included) is "no practical limit"
        time_limit_s = min(time_limit_s, _lazyprm.MAX_TIME_LIMIT_S) + 0.0
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= seed <= _lazyprm.UINT64_MAX:
            raise InvalidArgumentError("seed", "must be an integer in [0, 2**64 - 1]", value=seed)
        q0 = self.scene.joint_vector(start, "start")
        q1 = self.scene.joint_vector(goal, "goal")
        q0 = _snap_to_limits(q0, robot.lower, robot.upper)
        q1 = _snap_to_limits(q1, robot.lower, robot.upper)

        held, grasp = None, None
        if isinstance(constraint, ConstraintSpec):
            held = constraint.object
            grasp = constraint.grasp
            kind = ConstraintKind(constraint.type)
            manifold_constraint: ManifoldConstraint | UserConstraint = ManifoldConstraint.at(kind, robot, self.data, q0, grasp)
        elif constraint is None:
            manifold_constraint = ManifoldConstraint.free()
        else:
            manifold_constraint = constraint
            if isinstance(constraint, ManifoldConstraint) and constraint.kind is not ConstraintKind.NONE:
                grasp = constraint.grasp
                held = held_object
                if held is None and self.scene.object is not None:
                    raise InvalidArgumentError(
                        "held_object", "the scene has an object: say whether it is held (held_object=scene.object) "
                        "— a constrained motion with the object left behind is ambiguous")
        constrained = not (isinstance(manifold_constraint, ManifoldConstraint) and manifold_constraint.kind is ConstraintKind.NONE)
        if situation is None:
            if isinstance(manifold_constraint, ManifoldConstraint) and manifold_constraint.kind is ConstraintKind.SLIDE:
                situation = Situation.HOLDING_ON_TABLE
            elif constrained:
                situation = Situation.HOLDING_LIFTED
            else:
                situation = Situation.FREE
        if gripper_opening_m is None and held is not None and grasp is not None:
            gripper_opening_m = self._closed_on(held, grasp)
        if object_pose is None and held is None and self.scene.object is not None:
            object_pose = self.scene.object.start

        key = _manifold_key(manifold_constraint, held, grasp, object_pose, situation, gripper_opening_m)
        manifold, reused = self._manifold(key, manifold_constraint, held=held, grasp=grasp, object_pose=object_pose,
                                          situation=situation, opening_m=gripper_opening_m)
        setup = time.perf_counter() - t0
        t0 = time.perf_counter()

        problem = self._endpoint_problem(manifold, q0, "start")
        if problem:
            return self._early(PathStatus.INVALID_START, problem, t0)
        problem = self._endpoint_problem(manifold, q1, "goal")
        if problem:
            return self._early(PathStatus.INVALID_GOAL, problem, t0)

        remaining = time_limit_s - setup - (time.perf_counter() - t0)
        if remaining <= 0:
            return self._early(PathStatus.TIMEOUT, "time limit reached before planning", t0)
        core = manifold.prm.plan(q0, q1, remaining, int(seed))
        manifold.queries += 1
        stats = core.stats
        reason = None
        if core.status is PathStatus.TIMEOUT:
            reason = f"no path found within {time_limit_s:g} s ({stats.roadmap_nodes} roadmap nodes)"
        elif core.status is not PathStatus.SOLVED:
            reason = f"{core.status.value} (collision)"
        log.debug("motion query on manifold %s: %s in %.3f s, %d nodes%s", key[0][0], core.status.value,
                  stats.planning_time_s, stats.roadmap_nodes, " (roadmap reused)" if reused else "")
        return MotionResult(
            status=core.status, path=core.path if core.solved else np.zeros((0, robot.nq)),
            stats=MotionStats(planning_time_s=time.perf_counter() - t0, setup_time_s=setup,
                              collision_checks=stats.collision_checks,
                              clearance_certificates=stats.clearance_certificates,
                              roadmap_nodes=stats.roadmap_nodes, roadmap_edges=stats.roadmap_edges,
                              samples=stats.samples, projections_failed=stats.projections_failed,
                              searches=stats.searches, roadmap_reused=reused and manifold.queries > 1),
            reason=reason, core_stats=stats)

    def _closed_on(self, held: ObjectSpec, grasp: Transform) -> float:
        """The pad opening that closes on the held object (at most the gripper's)."""
        opening = object_width_along(held.parts, grasp)
        gripper = self.scene.robot.gripper
        return opening if gripper is None else min(opening, gripper.max_opening_m)

    def held_path_problems(self, path: np.ndarray, constraint: ManifoldConstraint, *, held_object: ObjectSpec,
                           situation: Situation) -> list[str]:
        """Violations of the path rules (`check_path`: steps, limits, the constraint and its
        support rule, collisions) of a path that holds `held_object` on `constraint`'s
        manifold, checked with the manifold's own collision world (made if new)."""
        grasp = constraint.grasp
        opening = self._closed_on(held_object, grasp)
        key = _manifold_key(constraint, held_object, grasp, None, situation, opening)
        manifold, _ = self._manifold(key, constraint, held=held_object, grasp=grasp, object_pose=None,
                                     situation=situation, opening_m=opening)
        return check_path(self.scene, path, constraint=constraint, checker=manifold.checker,
                          max_step=self.settings.max_step)

    def _endpoint_problem(self, manifold: _Roadmap, q: np.ndarray, name: str) -> str | None:
        robot = self.scene.robot
        try:
            robot.check_vector(q, name)
        except InvalidArgumentError as exc:
            return str(exc)
        c = manifold.constraint
        if isinstance(c, ManifoldConstraint):
            height, tilt = c.deviation(robot, self.data, q)
            if height > START_TOLERANCE_M or tilt > START_TOLERANCE_RAD:
                return (f"{name} is off the {c.kind.value} manifold: height error {height * 1000:.2f} mm "
                        f"(limit {START_TOLERANCE_M * 1000:g}), tilt error {tilt:.2e} rad (limit {START_TOLERANCE_RAD:g})")
            slack = c.support_slack(robot, self.data, q)
            if slack < 0:
                return (f"{name} leaves the object unsupported: its predicted centre of mass is "
                        f"{-slack * 1000:.1f} mm outside the table top inset by {c.support.margin_m * 1000:g} mm")
        else:
            r = manifold.prm.residual(q)
            if r > START_TOLERANCE_M:
                return f"{name} is off the user constraint: |F| = {r:.3g} (limit {START_TOLERANCE_M:g})"
        if manifold.checker.is_valid(q):
            return None
        pairs = ", ".join(f"{k.first}/{k.second}" for k in manifold.checker.contacts(q)[:4])
        return f"{name} is in collision: {pairs}"

    def _early(self, status: PathStatus, reason: str, t0: float) -> MotionResult:
        return MotionResult(status=status, path=np.zeros((0, self.scene.robot.nq)),
                            stats=MotionStats(planning_time_s=time.perf_counter() - t0), reason=reason)


def _snap_to_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, slack: float = 1e-5) -> np.ndarray:
    """Values within `slack` outside a limit (files round ±π to 3.1415927) are put on it."""
    out = q.copy()
    near = (q < lower) & (q >= lower - slack) | (q > upper) & (q <= upper + slack)
    out[near] = np.clip(q[near], lower[near], upper[near])
    return out


def _array_key(a: np.ndarray | None) -> tuple | None:
    return None if a is None else tuple(np.round(np.asarray(a, dtype=float), 6).ravel())


def _constraint_key(c: ManifoldConstraint | UserConstraint) -> tuple:
    # A user constraint is keyed by identity: its manifold holds it, so the id stays its own
    # for as long as the roadmap is cached.
    return c.key() if isinstance(c, ManifoldConstraint) else ("user", id(c))


def _manifold_key(constraint: ManifoldConstraint | UserConstraint, held: ObjectSpec | None, grasp: Transform | None,
                  object_pose: Transform | None, situation: Situation, opening_m: float | None) -> tuple:
    """What makes two queries share a roadmap: the constraint, the held object and its
    grasp (or, in free motion, where the object rests), the situation and the opening."""
    return (_constraint_key(constraint), _object_key(held), _array_key(grasp) if held is not None else None,
            _array_key(object_pose) if held is None else None, situation.value,
            None if opening_m is None else round(float(opening_m), 6))


def _object_key(obj: ObjectSpec | None) -> tuple | None:
    """What a held object changes in a manifold (its name and parts' shapes and poses), as a
    value: equal objects share a roadmap, and a new object never inherits a dead one's."""
    if obj is None:
        return None
    return (obj.name, tuple((p.shape, _array_key(p.pose)) for p in obj.parts))


def check_path(scene: Scene, path: np.ndarray, *, constraint: ManifoldConstraint | None = None,
               checker: CollisionChecker | None = None, max_step: float = MAX_JOINT_STEP) -> list[str]:
    """Violations of the path rules (FORMATS.md), found independently of the planner.

    Waypoints at most `max_step` apart in every joint, within the joint limits,
    collision-free including the motion between waypoints (with `checker` as set up for
    the situation), and on the constraint within 2 mm / 1° at every waypoint (and its
    support rule, if any), measured with Pinocchio rather than the compiled core.
    """
    path = np.asarray(path, dtype=float)
    robot = scene.robot
    problems: list[str] = []
    if path.ndim != 2 or path.shape[1] != robot.nq or len(path) == 0:
        return [f"path must be (N>=1, {robot.nq}), got {path.shape}"]
    steps = np.abs(np.diff(path, axis=0))
    if steps.size and steps.max() > max_step + 1e-9:
        i = int(np.argmax(steps.max(axis=1)))
        problems.append(f"waypoints {i} and {i + 1} are {steps[i].max():.4f} apart (limit {max_step})")
    bad = np.flatnonzero(np.any((path < robot.lower - 1e-9) | (path > robot.upper + 1e-9), axis=1))
    if bad.size:
        problems.append(f"waypoint {int(bad[0])} is outside the joint limits")
    data = scene.make_data()
    if constraint is not None and constraint.kind is not ConstraintKind.NONE:
        for i, q in enumerate(path):
            height, tilt = constraint.deviation(robot, data, q)
            if height > PATH_TOLERANCE_M or tilt > PATH_TOLERANCE_RAD:
                problems.append(f"waypoint {i} is off the {constraint.kind.value} manifold: "
                                f"{height * 1000:.2f} mm, {math.degrees(tilt):.2f} deg")
                break
        if constraint.support is not None:
            for i, q in enumerate(path):
                slack = constraint.support_slack(robot, data, q)
                if slack < -1e-9:
                    problems.append(f"waypoint {i} leaves the object unsupported: the predicted centre of mass is "
                                    f"{-slack * 1000:.1f} mm outside the inset table top")
                    break
    if checker is not None and not checker.is_path_valid(path):
        for i, q in enumerate(path):
            if not checker.is_valid(q):
                problems.append(f"waypoint {i} is in collision: {checker.contacts(q)[:3]}")
                break
        else:
            problems.append("the motion between two waypoints is in collision")
    return problems


def result_dict(result: MotionResult) -> dict[str, Any]:
    """Stats of a result as plain JSON values."""
    return {k: v for k, v in asdict(result.stats).items()}
