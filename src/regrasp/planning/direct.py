"""The paper's baseline (`planner="direct"`): no rearrangement.

The best reachable grasp at the start placement (high-quality first, then least torque)
is lifted and carried to the goal directly, even when it is low-quality; the plan then
says so in `stats.grasp_quality` and `stats.warnings`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..foliation.constraints import ManifoldConstraint
from ..foliation.manifolds import ActionKind
from ..foliation.records import IntersectionSet
from ..trajectory import Plan, PlanStatus
from .lifts import straight_lift
from .refine import make_segment

if TYPE_CHECKING:
    from .loop import Level, Run

__all__ = ["direct_candidates", "step_direct"]


def direct_candidates(run: Run, inter: IntersectionSet) -> list[tuple]:
    """(start item, goal item, lift, drop) per grasp reachable at both, best first (high-quality,
    then least torque): a fixed list for a level's samples."""
    lift_height = run.settings.intersections.lift_height_m
    at_start = [i for i in inter.items if i.placement_id == inter.start_placement]
    at_start.sort(key=lambda i: (not inter.high_quality[i.grasp_id], float(inter.torques[i.grasp_id])))
    out = []
    for item in at_start:
        goal_item = inter.at(item.grasp_id, inter.goal_placement)
        if goal_item is None:
            continue
        grasp = inter.grasps[item.grasp_id]
        # the lift at the start, then the drop at the goal (reversed when placing)
        lift, drop = (it.lift if it.lift is not None
                      else straight_lift(run.scene, run.data, run.motion, it.q_grasp, grasp, lift_height)
                      for it in (item, goal_item))
        if lift is not None and drop is not None:
            out.append((item, goal_item, lift, drop))
    return out


def step_direct(run: Run, t0: float, level: Level) -> Plan | None:
    """One pass over the level's candidates: transit to the grasp, carry to the goal."""
    inter = level.inter
    obj = run.scene.object
    run.activity = f"a direct motion query (level {level.index})"
    while level.cursor < len(level.candidates):
        if run.deadline.expired():
            return None
        item, goal_item, lift, drop = level.candidates[level.cursor]
        level.cursor += 1
        grasp = inter.grasps[item.grasp_id]
        run.motion_queries += 1
        with run.clock("motion"):
            transit = run.motion.plan(run.scene.q_init, item.q_pregrasp,
                                      object_pose=inter.placements[inter.start_placement],
                                      situation=ActionKind.TRANSIT.mode.situation, time_limit_s=run.query_limit(),
                                      seed=int(run.rng.integers(2**31)))
        if not transit.solved:
            level.last_failure = f"transit to grasp {item.grasp_id}"
            continue
        if run.deadline.expired():
            return None
        carried = ActionKind.TRANSFER.mode
        c = ManifoldConstraint.at(carried.constraint_kind, run.scene.robot, run.data, lift[-1], grasp)
        run.motion_queries += 1
        with run.clock("motion"):
            carry = run.motion.plan(lift[-1], drop[-1], constraint=c, held_object=obj, situation=carried.situation,
                                    time_limit_s=run.query_limit(), seed=int(run.rng.integers(2**31)))
        if not carry.solved:
            level.last_failure = f"carry with grasp {item.grasp_id}"
            continue
        start_pose = inter.placements[inter.start_placement]
        segments = (
            make_segment(ActionKind.TRANSIT, transit.path, start_pose, None),
            make_segment(ActionKind.APPROACH, item.approach, start_pose, grasp),
            make_segment(ActionKind.LIFT, lift, None, grasp),
            make_segment(ActionKind.TRANSFER, carry.path, None, grasp),
            make_segment(ActionKind.PLACE, drop[::-1].copy(), None, grasp),
            make_segment(ActionKind.RELEASE, goal_item.approach[::-1].copy(), inter.placements[inter.goal_placement],
                     grasp),
        )
        quality = "high" if inter.high_quality[item.grasp_id] else "low"
        run.stats["grasp_quality"] = quality
        run.stats["grasp_torque_nm"] = round(float(inter.torques[item.grasp_id]), 6)
        if quality == "low":
            run.stats["warnings"] = [
                f"direct: lifted with a low-quality grasp (torque {float(inter.torques[item.grasp_id]):.4f} N·m "
                f"> limit {run.scene.gripper.max_holding_torque} N·m): the object will swing in the gripper"]
        return run.finish(t0, PlanStatus.SOLVED, segments, None)
    level.cursor = 0  # every candidate failed once: try them again later with new seeds
    level.stalled = True
    return None
