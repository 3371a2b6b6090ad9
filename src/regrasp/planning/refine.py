"""One task action made a plan segment: a stored intersection motion, or a motion query on
the action's manifold; and the place and release that end every plan."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import InvalidArgumentError
from ..foliation.constraints import ManifoldConstraint, SupportRegion, object_pose
from ..foliation.manifolds import ActionKind
from ..foliation.records import IntersectionSet
from ..geometry import Transform
from ..scene import Scene
from ..specs import TableSpec
from ..straight import object_travel_xy, plan_held_motion
from ..task import Action, TaskMdp
from ..trajectory import PathStatus, Segment

if TYPE_CHECKING:
    from .loop import Run

log = logging.getLogger(__name__)

__all__ = ["SLIDE_DETOUR_SLACK_M", "make_segment", "place_and_release", "refine", "slide_detour", "slide_support"]

SLIDE_DETOUR_SLACK_M = 0.05
"""Added (m) to a slide's start-to-end distance when its travel is compared with it."""


def refine(run: Run, mdp: TaskMdp, inter: IntersectionSet, action: Action) -> tuple[Segment | None, bool]:
    """The plan segment of one action (a stored intersection motion or a motion query),
    or None and whether the failure is certain to repeat (an invalid start or goal)."""
    grasp = inter.grasps[action.grasp_id]
    start_q = mdp.states[action.start].q
    goal_q = mdp.states[action.goal].q
    placement = inter.placements[action.from_placement]
    item = inter.at(action.grasp_id, action.from_placement)
    limit = run.query_limit()
    seed = int(run.rng.integers(2**31))
    kind = action.kind
    if kind is ActionKind.APPROACH:
        return make_segment(kind, item.approach, placement, grasp), False
    if kind is ActionKind.RELEASE:
        return make_segment(kind, item.approach[::-1].copy(), placement, grasp), False
    if kind is ActionKind.LIFT:
        return make_segment(kind, item.lift, None, grasp), False
    run.motion_queries += 1
    foliation = kind.mode
    if kind is ActionKind.TRANSIT:
        result = run.motion.plan(start_q, goal_q, object_pose=placement, situation=foliation.situation,
                                  time_limit_s=limit, seed=seed)
    elif kind in (ActionKind.SLIDE, ActionKind.TRANSFER):
        # on a slide the table carries the object: the predicted COM stays over its top (inset)
        support = (slide_support(run.scene.table, run.stats["com_estimate"], run.support_margin_m)
                   if kind is ActionKind.SLIDE else None)
        c = ManifoldConstraint.at(foliation.constraint_kind, run.scene.robot, run.data, start_q, grasp,
                                  support=support)
        result = plan_held_motion(run.motion, start_q, goal_q, c, held_object=run.scene.object,
                                  situation=foliation.situation, time_limit_s=limit, seed=seed)
    else:  # pragma: no cover - the MDP makes no other action
        raise InvalidArgumentError("action", f"the task MDP makes no {kind.value} action", value=kind.value)
    if not result.solved:
        log.debug("%s %d: %s (%s)", kind.value, action.id, result.status.value, result.reason)
        return None, result.status in (PathStatus.INVALID_START, PathStatus.INVALID_GOAL)
    if (kind is ActionKind.SLIDE
            and slide_detour(run.scene, run.data, result.path, grasp) > run.settings.max_slide_detour):
        log.debug("slide %d: the object would travel %.2f times its distance (+5 cm): refused", action.id,
                  slide_detour(run.scene, run.data, result.path, grasp))
        return None, False
    return make_segment(kind, result.path, placement, grasp), False


def slide_detour(scene: Scene, data: pin.Data, path: np.ndarray, grasp: Transform) -> float:
    """The object's travel in the table plane over (its start-to-end distance + 5 cm)."""
    poses = np.array([object_pose(scene.robot, data, q, grasp) for q in path])
    ends = float(np.linalg.norm(poses[-1, :2, 3] - poses[0, :2, 3]))
    return object_travel_xy(poses) / (ends + SLIDE_DETOUR_SLACK_M)


def slide_support(table: TableSpec, com_object: Sequence[float], margin_m: float) -> SupportRegion:
    """The support rule of every slide: the table top inset by `support_margin_m`, for
    the centre of mass the grasp analysis predicted (`stats.com_estimate`)."""
    return SupportRegion.on_table(table, com_object, margin_m)


def place_and_release(inter: IntersectionSet, last: Action) -> list[Segment]:
    """After the last transfer (or a lift at the goal): straight down, then let go."""
    g, goal = last.grasp_id, inter.goal_placement
    item = inter.at(g, goal)
    grasp = inter.grasps[g]
    return [make_segment(ActionKind.PLACE, item.lift[::-1].copy(), None, grasp),
            make_segment(ActionKind.RELEASE, item.approach[::-1].copy(), inter.placements[goal], grasp)]


def make_segment(kind: ActionKind, path: np.ndarray, placement: Transform | None, grasp: Transform | None) -> Segment:
    """The plan segment of one motion: its mode and `holding` are the action's; a held
    object moves with the grasp, a resting one stays at `placement`."""
    holding = kind.holding
    return Segment(mode=kind.mode, action=kind, holding=holding, path=path,
                   object_pose=None if holding else placement,
                   grasp=grasp if holding or kind is not ActionKind.TRANSIT else None)
