"""regrasp's motion planner against OMPL, side by side, on the same queries in one run.

    PYTHONPATH=src python benchmarks/bench_motion.py [--families peer,table_pick,box,bookshelf_small]
        [--seeds N] [--time-limit 10] [--limit K] [--queries DIR] [--planners regrasp,ompl-rrtconnect,ompl-prm]
        [--workers 1] [--out runs.json] [--compare-src OTHER/src]

Queries: `tests/data/queries/peer/*.json` (one group per query: unconstrained, slide, transfer) and
`tests/data/queries/mbm/<family>/*.json` (one group per family); `--queries DIR` reads another copy. Planners:

* `regrasp`: `MotionPlanner(scene).plan(...)`, a fresh planner per run (so the first query builds
  its roadmap); then the same query again on the same planner with another seed (roadmap reused)
  for the second-query time.
* `ompl-rrtconnect`, `ompl-prm`: OMPL 2 (PyPI `ompl`) on the same Pinocchio + Coal model through
  Python callbacks: a `CollisionChecker` set up as regrasp's planner sets it up for the query
  (held object, gripper opening, allowed contacts); validity = joint limits + `is_valid`. Free
  queries plan in a `RealVectorStateSpace`; constrained ones in a `ProjectedStateSpace` with an
  `ob.Constraint` whose `function`/`jacobian` evaluate regrasp's slide/upright residuals with
  Pinocchio. PRM's second query keeps the roadmap (`clearQuery`).

Fairness rules: one process, one time limit for all, the planners interleaved on each query
(regrasp, then OMPL, seed by seed) so that machine load hits them alike; every solved path,
regrasp's and OMPL's, is verified with `regrasp.motion.check_path` on a checker built by this
script, and one that fails counts as a failure (reported as `failed_check`). A failed run counts
at the time limit in the medians and 90th percentiles. Times are the search only
(`planning_time_s`; OMPL: the wall time of `solve`); one-off setup is reported apart.

Motion-validity resolution, the one knob that must match:
* regrasp checks an edge so that no robot or held-object point moves more than
  `PlannerSettings.resolution_m` (1 cm) between checked states. On each query, this script
  measures the joint-space length per checked state regrasp uses on random edges (median,
  about 0.0046 rad on the Fetch) and gives OMPL's `DiscreteMotionValidator` that longest valid
  segment in free space: the same number of checked states per radian.
* On a manifold OMPL's `ConstrainedMotionValidator` checks only the states of its discrete
  geodesic, `delta` apart. `delta` is set to regrasp's constrained interpolation step
  (`PlannerSettings.interp_step`, 0.04 rad; OMPL's default is 0.05): the same projection density,
  but fewer collision checks per radian than regrasp makes, which favours OMPL; the path check at
  regrasp's resolution catches what that misses. `--ompl-delta` and `--ompl-resolution` override.

OMPL's random seed can be set once per process (`ou.RNG.setSeed`, before any sampling), so OMPL
runs draw from one stream seeded with 1; regrasp runs use seed = the run's seed.
OMPL paths are simplified after the timed solve (`simplifySolution`, `--ompl-simplify-s`, untimed,
reported as `simplify_time_s`) so that path lengths compare with regrasp's shortcut paths.

`--compare-src OTHER/src` runs regrasp's planner on the same queries and seeds once more with
another source tree (a subprocess of this script with that tree on PYTHONPATH), interleaved
query by query with this tree's runs (which goes first alternates), and prints both side by
side: solved runs, median time, length and checks, and how many runs gave a bit-identical path
(a SHA-256 of the path array; `path_digest` in each record).

`--workers N` (N > 1) runs problems in N processes. That is unfair for timing on a shared or
small machine (the processes compete for cores and caches); use it only for a quick survey.

The table gives, per group and planner: solved runs, runs whose path failed the check, median
and p90 time, median path length (rad, joint-space), median collision checks, median setup time,
median second-query time and the ratio of OMPL's median time to regrasp's. The last line printed
is one JSON object (see benchmarks/README.md); `--out` saves every run's record as well.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from _provenance import SAMPLES
from _provenance import machine as shared_machine

from regrasp.collision import CollisionChecker, Situation
from regrasp.foliation.constraints import ConstraintKind, ManifoldConstraint, object_width_along
from regrasp.geometry import invert
from regrasp.io import load_query
from regrasp.motion import MAX_JOINT_STEP, MotionPlanner, PlannerSettings, check_path
from regrasp.robots import RobotModel, load_robot
from regrasp.scene import Scene
from regrasp.specs import QuerySpec

try:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou
except ImportError:  # a regrasp-only run does not need OMPL
    ob = og = ou = None

QUERIES = SAMPLES / "queries"
MBM_FAMILIES = ("table_pick", "box", "bookshelf_small")
FAMILIES = ("peer",) + MBM_FAMILIES
PLANNERS = ("regrasp", "ompl-rrtconnect", "ompl-prm")
OMPL_PLANNERS = PLANNERS[1:]
PEER_SEEDS = 10
MBM_SEEDS = 1
SECOND_SEED_OFFSET = 10_000   # the second query's seed: run seed + this
OMPL_SEED = 1                 # OMPL's process-wide seed (must be > 0)
CALIBRATION_EDGES = 200       # random edges to measure regrasp's check spacing on
CALIBRATION_LENGTH_RAD = 0.3  # their joint-space length
LIMIT_SLACK = 1e-5            # as regrasp: values this close outside a limit are put on it
SETTINGS = PlannerSettings()


# ---------------------------------------------------------------------------------- problems

@dataclass(eq=False)
class Problem:
    """One query with everything both planners and the path check need, built once.

    `checker` is set up as regrasp's planner sets up its own for this query; it validates
    OMPL's states and verifies every path. `constraint` is None in free space.
    """

    group: str
    family: str
    path: Path
    query: QuerySpec
    scene: Scene
    q_start: np.ndarray
    q_goal: np.ndarray
    constraint: ManifoldConstraint | None
    checker: CollisionChecker
    check_step_rad: float


def query_files(families: Sequence[str], limit: int | None, queries: Path = QUERIES) -> list[tuple[str, Path]]:
    """(family, file) of every query of the chosen families under `queries`, the first `limit` of each."""
    out = []
    for family in families:
        folder = queries / "peer" if family == "peer" else queries / "mbm" / family
        files = sorted(folder.glob("*.json"))
        if not files:
            sys.exit(f"no queries in {folder} (--queries names the folder holding peer/ and mbm/)")
        out += [(family, f) for f in files[:limit]]
    return out


def snap_to_limits(q: np.ndarray, robot: RobotModel) -> np.ndarray:
    """Put values within LIMIT_SLACK outside a limit on it, as regrasp's planner does (MBM files
    hold ±π as 3.1415927, beyond the bound), so that both planners start from the same vector."""
    lo, hi = robot.lower, robot.upper
    near = ((q < lo) & (q >= lo - LIMIT_SLACK)) | ((q > hi) & (q <= hi + LIMIT_SLACK))
    out = q.copy()
    out[near] = np.clip(q[near], lo[near], hi[near])
    return out


def situation_of(kind: ConstraintKind) -> Situation:
    """The contacts regrasp allows on each manifold (MotionPlanner.plan's defaults)."""
    if kind is ConstraintKind.SLIDE:
        return Situation.HOLDING_ON_TABLE
    if kind is ConstraintKind.UPRIGHT:
        return Situation.HOLDING_LIFTED
    return Situation.FREE


def build_checker(scene: Scene, query: QuerySpec) -> CollisionChecker:
    """A checker configured exactly as MotionPlanner configures the manifold's: held object
    attached in its grasp, gripper closed on it (or the query's opening), allowed contacts."""
    robot = scene.robot
    checker = CollisionChecker(robot, scene.table, scene.obstacles, resolution_m=SETTINGS.resolution_m)
    spec = query.constraint
    opening = query.gripper_opening
    kind = ConstraintKind.NONE if spec is None else ConstraintKind(spec.type)
    if spec is not None and spec.object is not None:
        checker.set_object(spec.object.parts, spec.object.name)
        checker.attach_object(spec.grasp)
        if opening is None:
            opening = object_width_along(spec.object.parts, spec.grasp)
            if robot.gripper is not None:
                opening = min(opening, robot.gripper.max_opening_m)
    checker.set_gripper_opening(opening)
    checker.set_situation(situation_of(kind))
    return checker


def check_step_rad(checker: CollisionChecker, robot: RobotModel) -> float:
    """Median joint-space length between two states regrasp checks on an edge (rad).

    Measured on seeded random edges with the query's checker (a held object lengthens the
    lever arms and shortens the step), so OMPL gets the same density of checked states.
    """
    rng = np.random.default_rng(0)
    steps = []
    for _ in range(CALIBRATION_EDGES):
        a = rng.uniform(robot.lower, robot.upper)
        d = rng.normal(size=robot.nq)
        b = a + d / np.linalg.norm(d) * CALIBRATION_LENGTH_RAD
        steps.append(CALIBRATION_LENGTH_RAD / max(1, checker.world.edge_steps(a, b, checker.resolution_m)))
    return float(statistics.median(steps))


_ROBOTS: dict[str, RobotModel] = {}


def load_problem(family: str, path: Path) -> Problem:
    """Read one query and build its scene, endpoints, constraint and checker (robot loaded once)."""
    query = load_query(path)
    robot = _ROBOTS.get(query.robot.name)
    if robot is None:
        robot = _ROBOTS[query.robot.name] = load_robot(query.robot)
    scene = Scene.from_query(query, robot=robot)
    q0 = snap_to_limits(scene.joint_vector(query.start, "start"), robot)
    q1 = snap_to_limits(scene.joint_vector(query.goal, "goal"), robot)
    constraint = None
    if query.constraint is not None:
        constraint = ManifoldConstraint.at(query.constraint.type, robot, scene.make_data(), q0, query.constraint.grasp)
    checker = build_checker(scene, query)
    group = query.name if family == "peer" else family
    return Problem(group=group, family=family, path=path, query=query, scene=scene, q_start=q0, q_goal=q1,
                   constraint=constraint, checker=checker, check_step_rad=check_step_rad(checker, robot))


# ---------------------------------------------------------------------------------- records

@dataclass
class RunRecord:
    """One planner on one query with one seed. `solved` means: the planner said solved, within
    the time limit, and the path passed `check_path`; `time_s` is the raw measured time."""

    group: str
    query: str
    planner: str
    seed: int
    status: str
    solved: bool
    time_s: float
    setup_time_s: float
    collision_checks: int
    path_length: float | None = None
    waypoints: int = 0
    check_problems: list[str] = field(default_factory=list)
    simplify_time_s: float | None = None
    roadmap_nodes: int | None = None
    motion_step_rad: float | None = None
    second_time_s: float | None = None
    second_solved: bool | None = None
    second_collision_checks: int | None = None
    path_digest: str | None = None  # SHA-256 (16 hex digits) of the first query's path array


def path_digest(path: np.ndarray) -> str:
    """A fingerprint of a path's exact float64 values: equal only for bit-identical paths."""
    return hashlib.sha256(np.ascontiguousarray(path, dtype=np.float64).tobytes()).hexdigest()[:16]


def path_length(path: np.ndarray) -> float:
    """Sum of joint-space Euclidean segment lengths (rad, the torso's metres counted as such)."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def densify(path: np.ndarray, max_step: float = MAX_JOINT_STEP) -> np.ndarray:
    """Split segments linearly so no joint moves more than `max_step` between waypoints.

    Only for the path format's step rule: free-space segments are straight anyway, and on a
    manifold OMPL's geodesic interpolation has already made steps shorter than that.
    """
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, math.ceil(float(np.abs(b - a).max()) / (max_step * 0.999)))
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return np.asarray(out)


def verify(problem: Problem, path: np.ndarray) -> list[str]:
    """The path rules checked by regrasp's independent checker, the same for both planners."""
    return check_path(problem.scene, path, constraint=problem.constraint, checker=problem.checker)


# ---------------------------------------------------------------------------------- regrasp

def run_regrasp(problem: Problem, seed: int, time_limit_s: float) -> RunRecord:
    """A fresh MotionPlanner (the first query builds the roadmap), then the same query again
    with another seed on the same planner: the second query reuses the roadmap."""
    q = problem.query
    planner = MotionPlanner(problem.scene)

    def plan(s: int):
        return planner.plan(q.start, q.goal, constraint=q.constraint, gripper_opening_m=q.gripper_opening,
                            time_limit_s=time_limit_s, seed=s)

    first = plan(seed)
    problems = verify(problem, first.path) if first.solved else []
    solved = first.solved and not problems and first.stats.planning_time_s <= time_limit_s
    second = plan(seed + SECOND_SEED_OFFSET)
    second_ok = second.solved and not verify(problem, second.path) and second.stats.planning_time_s <= time_limit_s
    return RunRecord(
        group=problem.group, query=q.name, planner="regrasp", seed=seed, status=first.status.value, solved=solved,
        time_s=first.stats.planning_time_s, setup_time_s=first.stats.setup_time_s,
        collision_checks=first.stats.collision_checks,
        path_length=path_length(first.path) if solved else None, waypoints=len(first.path), check_problems=problems,
        roadmap_nodes=first.stats.roadmap_nodes, second_time_s=second.stats.planning_time_s, second_solved=second_ok,
        second_collision_checks=second.stats.collision_checks, path_digest=path_digest(first.path))


# ---------------------------------------------------------------------------------- OMPL

class _Configuration:
    """Planning vector -> Pinocchio configuration without a Python loop per joint (continuous
    joints are (cos, sin) pairs), so OMPL's callbacks are not slowed by our bookkeeping."""

    def __init__(self, robot: RobotModel, opening_m: float | None) -> None:
        self.base = robot.configuration(robot.q_default, opening_m)
        joints = [robot.model.joints[j] for j in robot.joint_ids()]
        self.linear = np.array([i for i, j in enumerate(joints) if j.nq == 1], dtype=int)
        self.linear_q = np.array([j.idx_q for j in joints if j.nq == 1], dtype=int)
        self.angle = np.array([i for i, j in enumerate(joints) if j.nq == 2], dtype=int)
        self.cos_q = np.array([j.idx_q for j in joints if j.nq == 2], dtype=int)
        self.columns = [j.idx_v for j in joints]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        qp = self.base.copy()
        qp[self.linear_q] = x[self.linear]
        qp[self.cos_q] = np.cos(x[self.angle])
        qp[self.cos_q + 1] = np.sin(x[self.angle])
        return qp


_ConstraintBase = ob.Constraint if ob is not None else object


class ObjectConstraint(_ConstraintBase):  # type: ignore[misc, valid-type]
    """regrasp's slide / upright constraint as an OMPL `Constraint`, evaluated with Pinocchio.

    Mirrors the compiled core: F = [z - z0, (R u)_x, (R u)_y] (slide) or [(R u)_x, (R u)_y]
    (upright), R the held object's world rotation, u the world up axis in the object frame on
    the manifold, both from `ManifoldConstraint.at(kind, robot, data, q_start, grasp)`. The object
    rides on the end effector's parent joint at T_body_object = placement · T_ee_grasp · grasp⁻¹.
    OMPL's default tolerance (1e-4) and Newton iteration limit (50) are kept.
    """

    def __init__(self, robot: RobotModel, constraint: ManifoldConstraint, opening_m: float | None) -> None:
        self.slide = constraint.kind is ConstraintKind.SLIDE
        super().__init__(robot.nq, 3 if self.slide else 2)
        self.model = robot.model
        self.data = robot.model.createData()
        ee = robot.model.frames[robot.ee_frame_id]
        self.joint = int(ee.parentJoint)
        self.T_body_object = np.asarray(ee.placement.homogeneous) @ robot.T_ee_grasp @ invert(constraint.grasp)
        self.z0 = constraint.z0
        self.up = np.asarray(constraint.up_in_object, dtype=float)
        self.configuration = _Configuration(robot, opening_m)

    def _object(self) -> tuple[np.ndarray, np.ndarray]:
        """(object pose 4x4, world position of the carrying joint) from the current data."""
        oMi = self.data.oMi[self.joint]
        return oMi.homogeneous @ self.T_body_object, oMi.translation

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, self.configuration(np.asarray(x)))
        T, _ = self._object()
        w = T[:3, :3] @ self.up
        if self.slide:
            out[0], out[1], out[2] = T[2, 3] - self.z0, w[0], w[1]
        else:
            out[0], out[1] = w[0], w[1]

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        qp = self.configuration(np.asarray(x))
        pin.computeJointJacobians(self.model, self.data, qp)
        J = pin.getJointJacobian(self.model, self.data, self.joint,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, self.configuration.columns]
        T, origin = self._object()
        w = T[:3, :3] @ self.up
        Jv, Jw = J[:3], J[3:]
        row = 0
        if self.slide:  # z of v + ω × r at the object origin
            r = T[:3, 3] - origin
            out[0, :] = Jv[2] + Jw[0] * r[1] - Jw[1] * r[0]
            row = 1
        out[row, :] = Jw[1] * w[2] - Jw[2] * w[1]      # d(Ru) = ω × (Ru)
        out[row + 1, :] = Jw[2] * w[0] - Jw[0] * w[2]


class CountingValidity:
    """OMPL's state validity: inside the joint limits (projected states can leave them) and
    collision-free by regrasp's checker; counts every call as one collision check."""

    def __init__(self, checker: CollisionChecker, robot: RobotModel) -> None:
        self.checker = checker
        self.lower, self.upper = robot.lower, robot.upper
        self.n = robot.nq
        self.calls = 0

    def __call__(self, state) -> bool:
        self.calls += 1
        x = np.fromiter((state[i] for i in range(self.n)), dtype=float, count=self.n)
        if np.any(x < self.lower) or np.any(x > self.upper):
            return False
        return self.checker.is_valid(x)


@dataclass(frozen=True, kw_only=True)
class OmplConfig:
    """OMPL knobs this benchmark sets (everything else is OMPL's default).

    resolution_rad: longest valid segment in free space (None: regrasp's measured check step).
    delta_rad: geodesic step on a manifold. simplify_s: untimed simplification budget (0: none).
    """

    resolution_rad: float | None
    delta_rad: float
    simplify_s: float


@dataclass(eq=False)
class OmplSetup:
    """The objects of one OMPL run; kept together so they live exactly as long as the run."""

    ss: object
    planner: object
    space: object
    validity: CountingValidity
    constraint: ObjectConstraint | None


def ompl_space(problem: Problem, cfg: OmplConfig):
    """(state space, space information, constraint) for the query: a bounded RealVectorStateSpace
    over the planning joints, wrapped in a ProjectedStateSpace on a manifold."""
    robot = problem.scene.robot
    ambient = ob.RealVectorStateSpace(robot.nq)
    bounds = ob.RealVectorBounds(robot.nq)
    for i in range(robot.nq):
        bounds.setLow(i, float(robot.lower[i]))
        bounds.setHigh(i, float(robot.upper[i]))
    ambient.setBounds(bounds)
    if problem.constraint is None:
        return ambient, ob.SpaceInformation(ambient), None
    constraint = ObjectConstraint(robot, problem.constraint, problem.query.gripper_opening)
    space = ob.ProjectedStateSpace(ambient, constraint)
    space.setDelta(cfg.delta_rad)
    return space, ob.ConstrainedSpaceInformation(space), constraint


def ompl_state(space, q: np.ndarray):
    """An OMPL state holding `q`. The bindings differ by state type: a RealVectorState takes
    item assignment, a constrained (wrapper) state only `copy(list)`."""
    state = space.allocState()
    if hasattr(state, "copy"):
        state.copy([float(v) for v in q])
    else:
        for i, v in enumerate(q):
            state[i] = float(v)
    return state


def motion_step_rad(problem: Problem, cfg: OmplConfig) -> float:
    """Joint-space distance between the states OMPL's motion validator checks on this query."""
    if problem.constraint is not None:
        return cfg.delta_rad
    return cfg.resolution_rad or problem.check_step_rad


def ompl_setup(problem: Problem, planner_name: str, cfg: OmplConfig) -> OmplSetup:
    """SimpleSetup with start, goal, validity, resolution and the planner, set up (untimed)."""
    space, si, constraint = ompl_space(problem, cfg)
    ss = og.SimpleSetup(si)
    validity = CountingValidity(problem.checker, problem.scene.robot)
    ss.setStateValidityChecker(validity)
    # on a manifold the motion validator steps by delta; the fraction only spaces path interpolation
    step = motion_step_rad(problem, cfg) if constraint is None else 0.9 * MAX_JOINT_STEP
    si.setStateValidityCheckingResolution(step / space.getMaximumExtent())
    ss.setStartAndGoalStates(ompl_state(space, problem.q_start), ompl_state(space, problem.q_goal))
    planner = og.RRTConnect(si) if planner_name == "ompl-rrtconnect" else og.PRM(si)
    ss.setPlanner(planner)
    ss.setup()
    return OmplSetup(ss=ss, planner=planner, space=space, validity=validity, constraint=constraint)


def ompl_path(run: OmplSetup) -> np.ndarray:
    """The solution as an (N, nq) array, interpolated by OMPL (geodesically on a manifold)."""
    path = run.ss.getSolutionPath()
    path.interpolate()
    n = run.validity.n
    return densify(np.array([[s[i] for i in range(n)] for s in path.getStates()]))


def ompl_solve(run: OmplSetup, time_limit_s: float) -> tuple[bool, str, float, int]:
    """(exact solution found, OMPL status, wall time of solve in s, validity calls during it)."""
    calls = run.validity.calls
    t0 = time.perf_counter()
    status = run.ss.solve(time_limit_s)
    elapsed = time.perf_counter() - t0
    exact = status.getStatus() == ob.PlannerStatus.EXACT_SOLUTION and run.ss.haveExactSolutionPath()
    return exact, status.asString(), elapsed, run.validity.calls - calls


def run_ompl(problem: Problem, planner_name: str, seed: int, time_limit_s: float, cfg: OmplConfig) -> RunRecord:
    """One OMPL run: set up (untimed), solve (timed), simplify (untimed), verify; for PRM, a
    second query on the kept roadmap (`clearQuery`) when the first one solved."""
    t0 = time.perf_counter()
    run = ompl_setup(problem, planner_name, cfg)
    setup_s = time.perf_counter() - t0
    exact, status, elapsed, checks = ompl_solve(run, time_limit_s)
    record = RunRecord(group=problem.group, query=problem.query.name, planner=planner_name, seed=seed,
                       status=status, solved=False, time_s=elapsed, setup_time_s=setup_s, collision_checks=checks,
                       motion_step_rad=motion_step_rad(problem, cfg))
    if exact:
        if cfg.simplify_s > 0:
            t1 = time.perf_counter()
            run.ss.simplifySolution(cfg.simplify_s)
            record.simplify_time_s = time.perf_counter() - t1
        path = ompl_path(run)
        record.check_problems = verify(problem, path)
        record.solved = not record.check_problems and elapsed <= time_limit_s
        record.waypoints = len(path)
        record.path_length = path_length(path) if record.solved else None
    if planner_name == "ompl-prm":
        record.roadmap_nodes = int(run.planner.milestoneCount())
        if exact:
            run.planner.clearQuery()
            run.ss.getProblemDefinition().clearSolutionPaths()
            exact2, _, elapsed2, checks2 = ompl_solve(run, time_limit_s)
            record.second_time_s, record.second_collision_checks = elapsed2, checks2
            record.second_solved = exact2 and not verify(problem, ompl_path(run)) and elapsed2 <= time_limit_s
    run.ss.clear()
    return record


# ---------------------------------------------------------------------------------- runs

@dataclass(frozen=True, kw_only=True)
class RunPlan:
    """What to run: planners, seeds per family, time limit and OMPL's knobs."""

    planners: tuple[str, ...]
    seeds: int | None
    time_limit_s: float
    ompl: OmplConfig

    def seeds_for(self, family: str) -> range:
        return range(self.seeds if self.seeds is not None else (PEER_SEEDS if family == "peer" else MBM_SEEDS))


def run_problem(family: str, path: Path, plan: RunPlan, progress: Callable[[RunRecord], None]) -> list[RunRecord]:
    """Every seed of one query, the planners interleaved seed by seed."""
    problem = load_problem(family, path)
    records = []
    for seed in plan.seeds_for(family):
        for name in plan.planners:
            if name == "regrasp":
                rec = run_regrasp(problem, seed, plan.time_limit_s)
            else:
                rec = run_ompl(problem, name, seed, plan.time_limit_s, plan.ompl)
            progress(rec)
            records.append(rec)
    return records


def _progress_line(rec: RunRecord) -> None:
    """One line per run on stderr, so a long sweep shows where it is without touching stdout."""
    flag = "ok" if rec.solved else ("CHECK" if rec.check_problems else "fail")
    print(f"  {rec.query:<24} {rec.planner:<16} seed {rec.seed:<3} {flag:<5} {rec.time_s:8.3f} s "
          f"{rec.collision_checks:>9} checks", file=sys.stderr, flush=True)


def _worker(args: tuple[str, str, RunPlan]) -> list[dict]:
    family, path, plan = args
    init_ompl()
    return [asdict(r) for r in run_problem(family, Path(path), plan, _progress_line)]


def init_ompl() -> None:
    """Quiet OMPL's log and seed its process-wide generator (effective before any sampling only)."""
    if ou is not None:
        ou.setLogLevel(ou.LOG_ERROR)
        ou.RNG.setSeed(OMPL_SEED)


def run_all(files: Sequence[tuple[str, Path]], plan: RunPlan, workers: int) -> list[RunRecord]:
    """All problems, in this process (the default, for fair timing) or in `workers` processes."""
    if workers <= 1:
        init_ompl()
        return [r for family, path in files for r in run_problem(family, path, plan, _progress_line)]
    print(f"warning: {workers} worker processes; times are not comparable with a one-process run",
          file=sys.stderr)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = pool.map(_worker, [(family, str(path), plan) for family, path in files])
        return [RunRecord(**d) for chunk in results for d in chunk]


# ---------------------------------------------------------------------------------- summary

def censored_times(records: Iterable[RunRecord], time_limit_s: float, second: bool = False) -> list[float]:
    """Times with every failed run counted at the time limit."""
    if second:
        return [r.second_time_s if r.second_solved else time_limit_s for r in records if r.second_time_s is not None]
    return [r.time_s if r.solved else time_limit_s for r in records]


def _median(values: Sequence[float]) -> float | None:
    return float(statistics.median(values)) if values else None


def planner_stats(records: list[RunRecord], time_limit_s: float) -> dict:
    """Success, median / p90 time (failures at the limit), median length, checks, setup, second query."""
    times = censored_times(records, time_limit_s)
    seconds = censored_times(records, time_limit_s, second=True)
    firsts = [r.time_s if r.solved else time_limit_s for r in records if r.second_time_s is not None]
    stats = {
        "runs": len(records),
        "solved": sum(r.solved for r in records),
        "failed_check": sum(bool(r.check_problems) for r in records),
        "median_s": _median(times),
        "p90_s": float(np.percentile(times, 90)) if times else None,
        "median_path_length": _median([r.path_length for r in records if r.path_length is not None]),
        "median_checks": _median([r.collision_checks for r in records]),
        "median_setup_s": _median([r.setup_time_s for r in records]),
        "second_runs": len(seconds),
        "second_solved": sum(bool(r.second_solved) for r in records if r.second_time_s is not None),
        "second_median_s": _median(seconds),
        "first_median_s_of_second_runs": _median(firsts),
    }
    if seconds and stats["second_median_s"]:
        stats["second_speedup"] = stats["first_median_s_of_second_runs"] / stats["second_median_s"]
    return stats


def group_summary(records: list[RunRecord], time_limit_s: float) -> dict:
    """Per planner stats of one group and OMPL's median time over regrasp's.

    A ratio is a lower bound (`*_lower_bound`) when OMPL's median sits at the time limit.
    """
    by_planner: dict[str, list[RunRecord]] = {}
    for r in records:
        by_planner.setdefault(r.planner, []).append(r)
    out: dict = {p: planner_stats(rs, time_limit_s) for p, rs in by_planner.items()}
    base = out.get("regrasp", {}).get("median_s")
    ratios: dict = {}
    if base:
        for p in OMPL_PLANNERS:
            if p in out:
                ratios[p] = out[p]["median_s"] / base
                ratios[p + "_lower_bound"] = out[p]["median_s"] >= time_limit_s
        present = [p for p in OMPL_PLANNERS if p in out]
        if present:
            fastest = min(present, key=lambda p: out[p]["median_s"])
            ratios["fastest_ompl"] = fastest
            ratios["vs_fastest_ompl"] = ratios[fastest]
            ratios["vs_fastest_ompl_lower_bound"] = ratios[fastest + "_lower_bound"]
    out["ratio_ompl_over_regrasp"] = ratios
    return out


def _target(value: float | None, target: float) -> dict:
    return {"value": value, "target": target, "met": None if value is None else bool(value >= target)}


def targets(groups: dict, seeds_peer: int) -> dict:
    """The issue's targets, measured from the summary (null where this run lacks the data)."""
    out: dict = {}
    for name, g in groups.items():
        rg = g.get("regrasp")
        ratio = g["ratio_ompl_over_regrasp"].get("vs_fastest_ompl")
        if name.startswith("peer-"):
            if rg:
                out[f"{name}: regrasp solves every seed"] = {
                    "value": f"{rg['solved']}/{rg['runs']}", "target": f"{seeds_peer}/{seeds_peer}",
                    "met": rg["solved"] == rg["runs"] == seeds_peer}
            need = 3.0 if name == "peer-unconstrained" else 10.0
            out[f"{name}: median vs faster OMPL"] = _target(ratio, need)
        elif rg:
            rate = rg["solved"] / rg["runs"] if rg["runs"] else None
            out[f"{name}: regrasp success"] = _target(rate, 19 / 20)
            out[f"{name}: median vs OMPL RRTConnect"] = _target(g["ratio_ompl_over_regrasp"].get("ompl-rrtconnect"), 5.0)
        if rg and "second_speedup" in rg:
            out[f"{name}: second query speedup"] = _target(rg["second_speedup"], 5.0)
    return out


def machine() -> dict:
    """Where the numbers came from: cores, load, Python and library versions."""
    info = shared_machine(("ompl", "pin", "coal"))
    info["platform"] = platform.platform()
    if hasattr(os, "sched_getaffinity"):
        info["usable_cpus"] = len(os.sched_getaffinity(0))
    return info


def _fmt(value: float | None, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def print_table(groups: dict) -> None:
    """One readable block per group: a row per planner."""
    header = (f"{'planner':<16} {'solved':>7} {'badpath':>7} {'median_s':>9} {'p90_s':>8} {'length':>7} "
              f"{'checks':>9} {'setup_s':>7} {'2nd_s':>8} {'1st/2nd':>7} {'ompl/rg':>8}")
    for name, g in groups.items():
        print(f"\n{name}")
        print(header)
        ratios = g["ratio_ompl_over_regrasp"]
        for planner in PLANNERS:
            s = g.get(planner)
            if s is None:
                continue
            ratio = "-"
            if planner in ratios:
                ratio = (">=" if ratios[planner + "_lower_bound"] else "") + f"{ratios[planner]:.1f}"
            print(f"{planner:<16} {s['solved']:>3}/{s['runs']:<3} {s['failed_check']:>7} {_fmt(s['median_s']):>9} "
                  f"{_fmt(s['p90_s']):>8} {_fmt(s['median_path_length'], '.2f'):>7} "
                  f"{_fmt(s['median_checks'], '.0f'):>9} {_fmt(s['median_setup_s'], '.2f'):>7} "
                  f"{_fmt(s['second_median_s'], '.4f'):>8} {_fmt(s.get('second_speedup'), '.1f'):>7} {ratio:>8}")


# ---------------------------------------------------------------------------------- main

def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", default=",".join(FAMILIES), help=f"comma-separated, from {','.join(FAMILIES)}")
    parser.add_argument("--seeds", type=int, default=None,
                        help=f"seeds per query (default: {PEER_SEEDS} for peer, {MBM_SEEDS} for MBM)")
    parser.add_argument("--time-limit", type=float, default=10.0, help="seconds per run, for every planner")
    parser.add_argument("--limit", type=int, default=None, help="only the first K queries of each family")
    parser.add_argument("--queries", type=Path, default=QUERIES,
                        help=f"the folder holding peer/ and mbm/<family>/ (default: {QUERIES})")
    parser.add_argument("--planners", default=",".join(PLANNERS), help=f"comma-separated, from {','.join(PLANNERS)}")
    parser.add_argument("--workers", type=int, default=1,
                        help="processes (default 1; more makes times unfair, for quick surveys only)")
    parser.add_argument("--out", type=Path, default=None, help="write every run's record and the summary here")
    parser.add_argument("--ompl-resolution", type=float, default=None,
                        help="OMPL's longest valid segment in free space, rad (default: regrasp's measured step)")
    parser.add_argument("--ompl-delta", type=float, default=SETTINGS.interp_step,
                        help="OMPL's geodesic step on a manifold, rad (default: regrasp's interp_step)")
    parser.add_argument("--ompl-simplify-s", type=float, default=1.0,
                        help="untimed OMPL path simplification budget, s (0: keep the raw path)")
    parser.add_argument("--compare-src", type=Path, default=None,
                        help="also run regrasp on the same queries and seeds with this other source tree (its "
                             "src/ folder), in a subprocess, and show both side by side")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.families = [f for f in args.families.split(",") if f]
    args.planners = [p for p in args.planners.split(",") if p]
    bad = [f for f in args.families if f not in FAMILIES] + [p for p in args.planners if p not in PLANNERS]
    if bad:
        parser.error(f"unknown families or planners: {bad}")
    if any(p in OMPL_PLANNERS for p in args.planners) and ob is None:
        parser.error("OMPL planners need the `ompl` package (pip install ompl)")
    if not (args.time_limit > 0 and (args.seeds is None or args.seeds >= 1) and args.workers >= 1):
        parser.error("--time-limit must be > 0, --seeds and --workers >= 1")
    return args


class OtherTree:
    """regrasp from another source tree, in a subprocess of this script (`--serve`): it
    plans one problem when asked, so that the two trees' runs interleave query by query
    and machine load hits them alike."""

    def __init__(self, src: Path, args: argparse.Namespace) -> None:
        self.src = src.resolve()
        cmd = [sys.executable, str(Path(__file__).resolve()), "--serve", "--planners", "regrasp",
               "--time-limit", str(args.time_limit)]
        cmd += [] if args.seeds is None else ["--seeds", str(args.seeds)]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(self.src), str(Path(__file__).resolve().parent)]))
        self.proc = subprocess.Popen(cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def run(self, family: str, path: Path) -> list[RunRecord]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps([family, str(path)]) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the run on {self.src} ended early (exit code {self.proc.wait()})")
        return [RunRecord(**r) for r in json.loads(line)]

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self.proc.wait()


def serve(plan: RunPlan) -> None:
    """The subprocess of `--compare-src`: one JSON line of records per problem asked on stdin."""
    for line in sys.stdin:
        family, path = json.loads(line)
        records = run_problem(family, Path(path), plan, _progress_line)
        sys.stdout.write(json.dumps([asdict(r) for r in records]) + "\n")
        sys.stdout.flush()


def run_compared(files: Sequence[tuple[str, Path]], plan: RunPlan,
                 other: OtherTree) -> tuple[list[RunRecord], list[RunRecord]]:
    """Every problem with this tree and the other, alternating which goes first."""
    init_ompl()
    mine: list[RunRecord] = []
    theirs: list[RunRecord] = []
    for k, (family, path) in enumerate(files):
        if k % 2 == 0:
            mine += run_problem(family, path, plan, _progress_line)
            theirs += other.run(family, path)
        else:
            theirs += other.run(family, path)
            mine += run_problem(family, path, plan, _progress_line)
    return mine, theirs


def compare(src: Path, records: Sequence[RunRecord], others: Sequence[RunRecord], time_limit_s: float) -> dict:
    """regrasp's runs on the other tree beside this tree's: per group, solved runs, median
    time, length and checks for both, and how many runs gave a bit-identical path."""
    other = {(r.query, r.seed): r for r in others}
    mine = [r for r in records if r.planner == "regrasp"]
    groups: dict = {}
    print(f"\nregrasp, other tree ({src}) | this tree: solved, median s, median length, median checks; "
          "identical paths (interleaved query by query)")
    for group in dict.fromkeys(r.group for r in mine):
        now = [r for r in mine if r.group == group]
        then = [other[(r.query, r.seed)] for r in now if (r.query, r.seed) in other]
        same = sum(1 for r in now if (r.query, r.seed) in other and other[(r.query, r.seed)].path_digest == r.path_digest
                   and other[(r.query, r.seed)].status == r.status)
        a, b = planner_stats(then, time_limit_s), planner_stats(now, time_limit_s)
        groups[group] = {"other": a, "this": b, "identical_paths": same, "runs": len(now)}
        print(f"{group:<20} {a['solved']:>3}/{a['runs']:<3} {_fmt(a['median_s']):>8} {_fmt(a['median_path_length'], '.2f'):>6}"
              f" {_fmt(a['median_checks'], '.0f'):>7} | {b['solved']:>3}/{b['runs']:<3} {_fmt(b['median_s']):>8}"
              f" {_fmt(b['median_path_length'], '.2f'):>6} {_fmt(b['median_checks'], '.0f'):>7}   identical {same}/{len(now)}")
    return {"source": str(src), "groups": groups}


def main(argv: Sequence[str] | None = None) -> dict:
    args = parse_args(argv)
    plan = RunPlan(planners=tuple(args.planners), seeds=args.seeds, time_limit_s=args.time_limit,
                   ompl=OmplConfig(resolution_rad=args.ompl_resolution, delta_rad=args.ompl_delta,
                                   simplify_s=args.ompl_simplify_s))
    if args.serve:  # the subprocess of --compare-src
        serve(plan)
        return {}
    if args.compare_src is not None and args.workers > 1:
        sys.exit("--compare-src runs in one process: drop --workers")
    files = query_files(args.families, args.limit, args.queries)
    info = machine()
    print(f"bench_motion: {len(files)} queries, planners {','.join(plan.planners)}, time limit {plan.time_limit_s:g} s; "
          f"machine: {info['nproc']} cpus, load {info['load_avg_1m']}, python {info['python']}, "
          f"ompl {info.get('ompl', '-')}", flush=True)
    t0 = time.perf_counter()
    others: list[RunRecord] = []
    if args.compare_src is not None:
        other = OtherTree(args.compare_src, args)
        try:
            records, others = run_compared(files, plan, other)
        finally:
            other.close()
    else:
        records = run_all(files, plan, args.workers)
    order = list(dict.fromkeys(r.group for r in records))
    groups = {g: group_summary([r for r in records if r.group == g], plan.time_limit_s) for g in order}
    print_table(groups)
    summary = {
        "benchmark": "bench_motion", "time_limit_s": plan.time_limit_s,
        "seeds": {"peer": len(plan.seeds_for("peer")), "mbm": len(plan.seeds_for("mbm"))},
        "limit": args.limit, "planners": list(plan.planners), "workers": args.workers,
        "ompl": {"resolution_rad": plan.ompl.resolution_rad or "regrasp's measured step",
                 "delta_rad": plan.ompl.delta_rad, "simplify_s": plan.ompl.simplify_s, "seed": OMPL_SEED},
        "machine": info, "wall_s": round(time.perf_counter() - t0, 1),
        "max_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "groups": groups, "targets": targets(groups, len(plan.seeds_for("peer"))),
    }
    if args.compare_src is not None:
        summary["compare"] = compare(args.compare_src.resolve(), records, others, plan.time_limit_s)
    if args.out is not None:
        args.out.write_text(json.dumps({"summary": summary, "runs": [asdict(r) for r in records]}, indent=1))
    print(json.dumps(summary, sort_keys=False), flush=True)
    return summary


if __name__ == "__main__":
    main()
