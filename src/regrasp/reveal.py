"""See more before giving up: slide a partly hidden object out into the camera's view.

When an obstacle hid part of the object (`visibility.occlusion`), nothing predicted from
the visible part can be trusted to lift it, but the table still carries it: a slide
with a grasp on what the camera did see can pull it out from behind the occluder, along
the occlusion's `direction_xy`, so that the next look sees the rest. `plan_reveal`
plans that slide — transit, approach, slide, release — on the perceived model, to the
first of a few pull distances that is reachable and clear.
"""

from __future__ import annotations

import time

import numpy as np

from .analysis import analyze
from .collision import Situation
from .errors import InvalidArgumentError
from .foliation.constraints import ManifoldConstraint
from .foliation.manifolds import ActionKind, Foliation
from .foliation.intersections import sample_intersections
from .motion import MotionPlanner
from .perception import ComPredictor, GraspPredictor
from .placements import footprint_from_cloud, obstacle_footprints, placements_clear
from .planner import RegraspSettings
from .planning.refine import make_segment
from .scene import Scene
from .specs import SceneSpec
from .trajectory import Plan, PlanStatus

__all__ = ["REVEAL_DISTANCES_M", "plan_reveal"]

REVEAL_DISTANCES_M: tuple[float, ...] = (0.2, 0.15, 0.25, 0.1, 0.3)
"""Pull distances tried, in order (m): the hidden part's length is unknown; 20 cm brings
out a hammer's head or a pan's body from under a board, shorter pulls are the fallback
where the table or the arm's reach ends sooner."""


def plan_reveal(spec: SceneSpec, direction_xy: np.ndarray, *, settings: RegraspSettings = RegraspSettings(),
                grasp_predictor: GraspPredictor | None = None, com_predictor: ComPredictor | None = None,
                seed: int = 0, time_limit_s: float = 30.0) -> Plan:
    """A plan that slides the object by one of `REVEAL_DISTANCES_M` along `direction_xy`
    (world, unit) and lets go; `infeasible` or `timeout` with the reason otherwise. The
    predictors are the planner's (the COM only keeps the pulled object over the table)."""
    t0 = time.perf_counter()
    direction = np.asarray(direction_xy, dtype=float).reshape(-1)
    if direction.shape != (2,) or not np.isfinite(direction).all() or np.linalg.norm(direction) < 1e-6:
        raise InvalidArgumentError("direction_xy", "must be a finite, non-zero 2-vector", value=direction_xy)
    direction = direction / np.linalg.norm(direction)
    rng = np.random.default_rng(seed)
    scene = Scene.from_spec(spec)
    analysis = analyze(scene, rng, settings=settings.perception(), grasp_predictor=grasp_predictor,
                       com_predictor=com_predictor)
    planning = scene.with_object(analysis.object_model.spec)
    start = spec.object.start
    targets = []
    for d in REVEAL_DISTANCES_M:
        pose = start.copy()
        pose[:2, 3] += d * direction
        targets.append(pose)
    clear = placements_clear(np.array(targets), footprint_from_cloud(analysis.object_cloud, analysis.table_plane),
                             spec.table, obstacle_footprints(spec.obstacles), com_object=analysis.com_object,
                             com_margin_m=settings.support_margin_m)
    targets = [t for t, ok in zip(targets, clear) if ok]
    name = spec.name

    def give_up(status: PlanStatus, reason: str) -> Plan:
        return Plan(scene=name, status=status, joint_names=scene.robot.planning_joints, reason=reason,
                    stats={"purpose": "reveal", "planning_time_s": round(time.perf_counter() - t0, 4)})

    if not targets:
        return give_up(PlanStatus.INFEASIBLE, "no clear place on the table to pull the object out to")
    placements = [start, *targets]
    inter = sample_intersections(planning, analysis.grasps.poses, np.zeros(len(analysis.grasps.poses), bool),
                                 analysis.torques, placements, rng=rng, settings=settings.intersections)
    motion = MotionPlanner(planning, settings.motion)
    data = planning.make_data()
    at_start = [i for i in inter.items if i.placement_id == 0]
    for k in range(1, len(placements)):
        for first in at_start:
            last = inter.at(first.grasp_id, k)
            if last is None:
                continue
            remaining = time_limit_s - (time.perf_counter() - t0)
            if remaining <= 0:
                return give_up(PlanStatus.TIMEOUT, "time ran out planning the slide that would show the object")
            limit = min(settings.motion_time_limit_s, remaining)
            transit = motion.plan(planning.q_init, first.q_pregrasp, object_pose=start, situation=Situation.FREE,
                                  time_limit_s=limit, seed=int(rng.integers(2**31)))
            if not transit.solved:
                continue
            grasp = inter.grasps[first.grasp_id]
            slid = Foliation.SLIDE
            slide_constraint = ManifoldConstraint.at(slid.constraint_kind, planning.robot, data, first.q_grasp, grasp)
            slide = motion.plan(first.q_grasp, last.q_grasp, constraint=slide_constraint,
                                held_object=planning.object, situation=slid.situation,
                                time_limit_s=max(1e-3, min(limit, time_limit_s - (time.perf_counter() - t0))),
                                seed=int(rng.integers(2**31)))
            if not slide.solved:
                continue
            segments = (
                make_segment(ActionKind.TRANSIT, transit.path, start, None),
                make_segment(ActionKind.APPROACH, first.approach, start, grasp),
                make_segment(ActionKind.SLIDE, slide.path, None, grasp),
                make_segment(ActionKind.RELEASE, last.approach[::-1].copy(), placements[k], grasp),
            )
            distance = float(np.linalg.norm(placements[k][:2, 3] - start[:2, 3]))
            return Plan(scene=name, status=PlanStatus.SOLVED, joint_names=scene.robot.planning_joints,
                        segments=segments,
                        stats={"purpose": "reveal", "reveal_distance_m": round(distance, 4),
                               "planning_time_s": round(time.perf_counter() - t0, 4),
                               "com_estimate": [float(v) for v in analysis.com_object], "mass": float(spec.object.mass)})
    return give_up(PlanStatus.INFEASIBLE, "no grasp on the visible part can pull the object out into view "
                   f"(tried {len(placements) - 1} pull distances up to {max(REVEAL_DISTANCES_M) * 100:.0f} cm)")
