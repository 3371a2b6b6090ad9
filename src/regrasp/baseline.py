"""The paper's uni-modal baseline: lift the grasp predictor's top-scored reachable grasp.

Hu et al.'s baseline does what a pick-and-place pipeline without regrasping does: take
the grasp the grasp predictor scores highest among those the arm can reach at the
start, and lift it directly. It never looks at the centre of mass. (`planner="direct"`
is a stronger baseline: it prefers a grasp the COM says is high-quality.)

`plan_unimodal` keeps that choice apart from the planner's own ordering: it ranks the
predictor's grasps by score alone and hands the planner's direct mode one grasp at a
time (`SingleGraspPredictor`: the best-scored one inverse kinematics reaches), until one
is reachable at the start (collision-free approach and lift) and can be carried to the
goal. The COM the planner is given then decides nothing: with
a single grasp there is nothing to order.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np

from .errors import InvalidArgumentError
from .perception import AntipodalGraspPredictor, AntipodalSettings, Grasps, PointCloud, table_plane_from_spec
from .planner import RegraspPlanner, RegraspSettings
from .specs import SceneSpec
from .trajectory import Plan, PlanStatus

log = logging.getLogger(__name__)

__all__ = ["SingleGraspPredictor", "plan_unimodal", "MAX_RANKS"]

MAX_RANKS = 200
"""Grasps considered, best score first, before the baseline gives up."""


class _SameCloudsSameGrasps:
    """The antipodal predictor, remembering its answer for the clouds it last saw: the
    baseline plans once per grasp it tries, from the same look each time."""

    def __init__(self, spec: SceneSpec, seed: int) -> None:
        self.predictor = AntipodalGraspPredictor(settings=AntipodalSettings(friction=spec.object.friction),
                                                 table_plane=table_plane_from_spec(spec.table), seed=seed)
        self._key: tuple | None = None
        self._grasps: Grasps | None = None

    def __call__(self, scene_cloud: PointCloud, object_cloud: PointCloud) -> Grasps:
        key = tuple(hash(np.ascontiguousarray(a).tobytes()) for a in (scene_cloud.points, object_cloud.points,
                                                                      object_cloud.object_pose))
        if key != self._key or self._grasps is None:
            self._grasps, self._key = self.predictor(scene_cloud, object_cloud), key
        return self._grasps


class SingleGraspPredictor:
    """The default antipodal predictor's best-scored grasp, from score rank `from_rank` on,
    that inverse kinematics reaches where the object lies; alone (`rank` says which).

    `base` shares one predictor (and its remembered grasps) between the ranks tried."""

    def __init__(self, spec: SceneSpec, from_rank: int, *, seed: int, max_ranks: int = MAX_RANKS,
                 base: _SameCloudsSameGrasps | None = None) -> None:
        from .robots import load_robot  # noqa: PLC0415

        if not isinstance(from_rank, int) or from_rank < 0:
            raise InvalidArgumentError("from_rank", "must be a non-negative integer", value=from_rank)
        self.from_rank, self.max_ranks, self.seed = from_rank, max_ranks, seed
        self.base = base or _SameCloudsSameGrasps(spec, seed)
        self.gripper = self.base.predictor.gripper
        self.robot = load_robot(spec.robot)
        self.rank: int | None = None
        self.available = 0

    def __call__(self, scene_cloud: PointCloud, object_cloud: PointCloud) -> Grasps:
        from .foliation.pruning import ReachModel  # noqa: PLC0415
        from .kinematics import solve_ik  # noqa: PLC0415

        grasps = self.base(scene_cloud, object_cloud)
        self.available = len(grasps)
        order = np.argsort(-grasps.scores, kind="stable")
        data = self.robot.model.createData()
        rng = np.random.default_rng(self.seed)
        world = grasps.in_world(object_cloud.object_pose)
        # a grasp beyond the arm's reach bound has no IK solution: skip it without searching
        in_reach = ReachModel.of(self.robot, data).slack_m(world[order]) >= 0 if len(order) else np.zeros(0, bool)
        for rank in range(self.from_rank, min(len(order), self.max_ranks)):
            if not in_reach[rank]:
                continue
            if solve_ik(self.robot, data, world[order[rank]], rng=rng, reference=self.robot.q_default, max_solutions=1):
                self.rank = rank
                return grasps.take(order[rank:rank + 1])
        self.rank = None
        return Grasps.empty()


def plan_unimodal(spec: SceneSpec, *, settings: RegraspSettings = RegraspSettings(), seed: int = 0,
                  time_limit_s: float = 60.0, max_ranks: int = MAX_RANKS) -> Plan:
    """The baseline's plan: transit, approach, lift, carry, place, release with the
    top-scored grasp that the direct planner can reach at the start (module docstring).

    The plan's stats gain `baseline_rank` (the lifted grasp's score rank).
    """
    if not isinstance(max_ranks, int) or not 1 <= max_ranks <= 10000:
        raise InvalidArgumentError("max_ranks", "must be an integer in [1, 10000]", value=max_ranks)
    direct = replace(settings, planner="direct")
    deadline = time.perf_counter() + time_limit_s
    last: Plan | None = None
    rank, tried = 0, 0
    base = _SameCloudsSameGrasps(spec, seed)
    while rank < max_ranks:
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            break
        predictor = SingleGraspPredictor(spec, rank, seed=seed, max_ranks=max_ranks, base=base)
        plan = RegraspPlanner(spec, grasp_predictor=predictor, settings=direct).plan(seed=seed, time_limit_s=remaining)
        last = plan
        tried += predictor.rank is not None
        if predictor.rank is None:
            break
        if plan.status is PlanStatus.SOLVED:
            log.info("baseline: the grasp of score rank %d is reachable and lifted", predictor.rank)
            return replace(plan, stats={**plan.stats, "baseline_rank": predictor.rank})
        rank = predictor.rank + 1
    if last is None:
        from .scene import Scene  # noqa: PLC0415

        return Plan(scene=spec.name, status=PlanStatus.TIMEOUT, joint_names=Scene.from_spec(spec).robot.planning_joints,
                    stats={}, reason="baseline: no time to plan")
    ran_out = time.perf_counter() >= deadline
    return replace(last, status=PlanStatus.TIMEOUT if ran_out else last.status,
                   reason=f"baseline: {tried} grasps tried in score order ({'the time limit ended the search' if ran_out else f'all IK-reachable ones among the top {max_ranks}'}), "
                   "none reachable, liftable and carried to the goal" + (f"; last: {last.reason}" if last.reason else ""))
