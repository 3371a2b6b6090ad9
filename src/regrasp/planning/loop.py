"""One planning run: perception, the ladder of sampling levels, and the task ⇄ motion loop.

`RegraspPlanner.plan` makes a `Run` (all the mutable state of one call) and executes it
in a worker thread; see `regrasp.planner` for the levels, the proofs and the deadline.
Each level samples intersections in slices; over what is sampled so far the task planner
proposes a sequence, `refine` turns its actions into segments one by one, and a failure
is reported back so that the next sequence avoids it.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ..analysis import GraspAnalysis, analyze
from ..deadline import Deadline, DeadlineExceeded
from ..errors import InvalidArgumentError
from ..foliation.intersections import IntersectionSampler, IntersectionSettings
from ..foliation.manifolds import ActionKind
from ..foliation.records import IntersectionSet
from ..geometry import Transform
from ..motion import MotionPlanner
from ..perception.visibility import occlusion
from ..stages import StageClock
from ..task import CombinedShaping, LiftTorqueShaping, MdpSettings, SlideShaping, make_task_planner
from ..trajectory import Plan, PlanStatus, Segment
from .direct import direct_candidates, step_direct
from .goal_check import goal_obstructions
from .near_placements import near_placements
from .refine import place_and_release, refine

if TYPE_CHECKING:
    from ..planner import ProgressCallback, RegraspPlanner

log = logging.getLogger(__name__)

__all__ = ["NO_SEQUENCE", "PARTIAL_VIEW", "Level", "Run"]

PARTIAL_VIEW = "the camera saw only part of the object"
"""Start of the reason of a plan refused because an obstacle hid part of the object."""
NO_SEQUENCE = "the task planner has no sequence left"
"""Start of the reason of a plan whose sampled foliations do not connect start and goal."""


@dataclass(eq=False)
class Level:
    """One rung of the sampling ladder: its intersections, task planner and progress."""

    index: int
    placements: list[Transform]
    sampler: IntersectionSampler | None = None
    inter: IntersectionSet | None = None
    task: object | None = None
    refined: dict[int, Segment] = field(default_factory=dict)
    failures_in_a_row: int = 0
    stalled: bool = False
    proof: str | None = None
    """Why no plan exists over this level's samples (a clock-independent fact)."""
    dead: str | None = None
    """Why the level has nothing more to try, though nothing was proven."""
    cursor: int = 0
    """The direct baseline: the next candidate grasp to try."""
    last_failure: str = ""
    slices: int = 0
    candidates: list | None = None
    """The direct baseline: (start item, goal item, lift, drop) to try, best first."""

    def describe(self) -> str:
        if self.inter is None:
            return f"level {self.index}: intersection sampling not finished"
        s = self.inter.stats
        if not s.pairs_planned and self.sampler is not None and not self.sampler.complete:
            return f"level {self.index} ({len(self.placements)} placements): the reach and width tests were running"
        what = f"level {self.index} ({len(self.placements)} placements, {len(self.inter.grasps)} grasps"
        plans = getattr(getattr(self.task, "stats", None), "plans", 0)
        tail = f", last failure: {self.last_failure}" if self.last_failure else ""
        sampled = "" if self.sampler is None or self.sampler.complete else \
            f", intersection sampling at {s.pairs_examined} of {s.pairs_planned} pairs"
        return f"{what}): {plans} task plans tried{tail}{sampled}"


class Run:
    """One call of `RegraspPlanner.plan` (all its mutable state)."""

    def __init__(self, owner: RegraspPlanner, seed: int, deadline: Deadline, say: ProgressCallback) -> None:
        self.owner = owner
        self.scene = owner.scene
        self.settings = owner.settings
        # Independent streams: the co-parameters a level samples never depend on how many
        # motion seeds were drawn before it (which depends on the clock).
        self.seeds = np.random.SeedSequence(seed)
        perception_seq, motion_seq = self.seeds.spawn(2)
        self.perception_rng = np.random.default_rng(perception_seq)
        self.rng = np.random.default_rng(motion_seq)  # motion query seeds
        self.deadline = deadline
        self.say = say
        self.data = self.scene.make_data()
        self.motion = MotionPlanner(self.scene, self.settings.motion)  # re-made on the perceived object
        self.motion_queries = 0
        self.stats: dict = {}
        self.clock = StageClock()
        self.best: Plan | None = None
        """With `improve`, the best plan found so far: what the run answers when time runs out,
        even in the middle of a stage the watchdog had to abandon."""
        self.activity = "perception"
        self.levels: list[Level] = []
        self.support_margin_m = self.settings.support_margin_m
        """The slides' support margin (m): the grasp analysis's, from the COM predictor's σ when it reports one."""

    def remaining(self) -> float:
        return self.deadline.remaining()

    def level_rng(self, index: int) -> np.random.Generator:
        """The generator of level `index`'s placements and IK (a function of the seed alone)."""
        return np.random.default_rng(np.random.SeedSequence(self.seeds.entropy, spawn_key=(1000 + index,)))

    def open_work(self) -> str:
        """What was still open: one phrase per level not proven empty."""
        parts = [lv.describe() for lv in self.levels if lv.proof is None]
        return "; ".join(parts) if parts else "no grasp or placement examined yet"

    # ---- stages
    def execute(self, t0: float) -> Plan:
        obj = self.scene.object
        try:
            with self.clock("perception"):
                analysis = analyze(self.scene, self.perception_rng, settings=self.settings.perception(),
                                   grasp_predictor=self.owner.grasp_predictor, com_predictor=self.owner.com_predictor,
                                   deadline=self.deadline)
        except DeadlineExceeded as exc:
            return self.finish(t0, PlanStatus.TIMEOUT, (), f"time ran out during {exc.stage}, before any "
                               "grasp or placement was examined")
        self.stats.update(com_estimate=[float(v) for v in analysis.com_object], mass=float(obj.mass),
                          grasps=int(len(analysis.grasps.poses)), high_quality_grasps=int(analysis.high_quality.sum()),
                          perception_time_s={k: round(v, 4) for k, v in analysis.timings_s.items()})
        if analysis.support_margin_m is not None:
            self.support_margin_m = analysis.support_margin_m
        if analysis.com_sigma_m is not None:
            self.stats.update(com_sigma_m=round(analysis.com_sigma_m, 5),
                              com_disc_radius_m=round(analysis.com_disc_radius_m, 5),
                              support_margin_m=round(self.support_margin_m, 5))
        self.say(f"grasp analysis: {len(analysis.grasps.poses)} grasps, {int(analysis.high_quality.sum())} high-quality")
        # A view that an obstacle cut short predicts nothing that can lift the object.
        hidden = occlusion(self.scene.spec, analysis.object_model, analysis.camera_pose)
        if hidden.partial:
            self.stats["occlusion"] = {"hidden_border_m": round(hidden.hidden_length_m, 4),
                                       "occluders": list(hidden.occluders),
                                       "reveal_direction_xy": [round(float(v), 4) for v in hidden.direction_xy]}
            return self.finish(t0, PlanStatus.INFEASIBLE, (), f"{PARTIAL_VIEW}: {hidden.describe()}; grasps and the "
                               "centre of mass predicted from what is visible cannot be trusted to lift it. Slide it "
                               "into view and look again (regrasp execute does)")
        # From here on the planner knows the object only as perception modelled it
        # (or, for a benchmark's comparison, as the scene's parts say it is).
        if self.settings.object_model == "perceived":
            self.scene = self.scene.with_object(analysis.object_model.spec)
        elif not obj.parts:
            raise InvalidArgumentError("object_model", "'oracle' plans on the true parts, and this scene gives only "
                                       "an observation", value=self.settings.object_model)
        self.motion = MotionPlanner(self.scene, self.settings.motion)
        if len(analysis.grasps.poses) == 0:
            opening = self.scene.robot.gripper.max_opening_m if self.scene.robot.gripper else float("nan")
            return self.finish(t0, PlanStatus.INFEASIBLE, (), "the grasp predictor found no grasp on the object "
                               f"(nothing fits the gripper's {opening * 100:.1f} cm opening with friction "
                               f"{obj.friction})")
        self.activity = "the goal check"
        blocked = goal_obstructions(self.scene, self.motion)
        if blocked:
            return self.finish(t0, PlanStatus.INFEASIBLE, (), "the goal placement overlaps "
                               f"{', '.join(sorted(blocked))}: the object cannot rest there")
        return self.search(t0, analysis)

    # ---- the ladder of levels
    def search(self, t0: float, analysis: GraspAnalysis) -> Plan:
        """Build and work the levels until a plan, a proof over the whole ladder, or the deadline."""
        ladder = self.settings.densify_rounds + 1
        while not self.deadline.expired():
            runnable = [lv for lv in self.levels if lv.task is not None and lv.proof is None and lv.dead is None
                        and not lv.stalled]
            if runnable:
                level = max(runnable, key=lambda lv: lv.index)  # the newest level first
                plan = self.step(t0, level)
                if plan is not None:
                    if not self.settings.improve:
                        return plan
                    self.best = self.better(self.best, plan)
                    level.dead = "solved"
                continue
            unfinished = [lv for lv in self.levels if not lv.sampler.complete]
            if unfinished:  # what is sampled so far gave no plan: sample on
                self.sample(analysis, unfinished[0])
                continue
            if len(self.levels) >= ladder and all(lv.proof is not None for lv in self.levels[:ladder]):
                return self.finish(t0, PlanStatus.INFEASIBLE, (), self.infeasible_reason(ladder))
            self.new_level(analysis)
        if self.best is not None:  # improve: the best plan found, timed at its return
            return self.finish(t0, PlanStatus.SOLVED, self.best.segments, None, self.last_task())
        return self.finish(t0, PlanStatus.TIMEOUT, (), "no complete plan within the time limit; still open: "
                           f"{self.open_work()}", self.last_task())

    def new_level(self, analysis: GraspAnalysis) -> None:
        """The next level: more placements and grasps, its own generator; its first sampling slice."""
        index = len(self.levels)
        with self.clock("intersections"):
            level = Level(index, self.level_placements(analysis, index))
        settings = self.level_settings(index)
        prior = self.levels[-1].inter if self.levels else None  # complete: levels are built one after another
        if index:
            self.say(f"level {index}: sampling {settings.max_grasps} grasps over {len(level.placements)} placements")
        with self.clock("intersections"):
            level.sampler = IntersectionSampler(self.scene, analysis.grasps.poses, analysis.high_quality,
                                                analysis.effective_torques, level.placements,
                                                rng=self.level_rng(index), settings=settings, prior=prior)
        self.levels.append(level)
        self.sample(analysis, level)

    def infeasible_reason(self, ladder: int) -> str:
        proofs = list(dict.fromkeys(lv.proof for lv in self.levels[:ladder]))
        last = self.levels[ladder - 1]
        return (f"{'; '.join(proofs)} (every one of {ladder} sampling levels examined in full, the last with "
                f"{len(last.inter.grasps)} grasps and {len(last.placements)} placements)")

    def last_task(self):
        tasks = [lv.task for lv in self.levels if lv.task is not None and lv.task != "direct"]
        return tasks[-1] if tasks else None

    def level_placements(self, analysis: GraspAnalysis, index: int) -> list[Transform]:
        """Level 0: start, goal, near placements, far ones; each later level adds near ones."""
        rng = self.level_rng(index)
        if self.settings.planner == "direct":  # no rearrangement: only the start and the goal matter
            return [self.scene.spec.object.start, self.scene.spec.object.goal]
        if index == 0:
            spec = self.scene.spec
            far = list(analysis.placements[2:2 + self.settings.far_placements])
            near = near_placements(self.scene, analysis, self.settings, rng, self.support_margin_m)
            return [spec.object.start, spec.object.goal] + near + far
        return self.levels[index - 1].placements + near_placements(self.scene, analysis, self.settings, rng,
                                                                      self.support_margin_m)

    def level_settings(self, index: int) -> IntersectionSettings:
        """A fixed effort per level (the ladder's last level's effort for the levels after it)."""
        base, st = self.settings.intersections, self.settings
        e = min(index, st.densify_rounds)
        return replace(base, max_grasps=base.max_grasps * 2 ** e, ik_restarts=base.ik_restarts + st.ik_restarts_step * e,
                       time_limit_s=math.inf, stop_without_start_or_goal=st.planner != "direct")

    def sample(self, analysis: GraspAnalysis, level: Level) -> None:
        """One slice of the level's sampling; then its proof (complete and no plan possible)
        or its task planner over what is sampled so far."""
        self.activity = f"intersection sampling (level {level.index})"
        with self.clock("intersections"):
            inter = level.sampler.advance(self.deadline,
                                          pairs=self.settings.first_slice_pairs * 2 ** min(level.slices, 20))
        level.slices += 1
        level.inter, level.task, level.refined, level.candidates = inter, None, {}, None
        for lv in self.levels:  # every open level gets another turn with the new samples
            lv.stalled, lv.failures_in_a_row = False, 0
        level.dead = None
        s = inter.stats
        complete = level.sampler.complete
        self.stats["intersections"] = {"placements": len(level.placements), "pairs_tried": s.pairs_tried,
                                       "reachable": len(inter.items), "ik_attempts": s.ik_attempts,
                                       "time_s": round(s.time_s, 3), "budget_exhausted": s.budget_exhausted,
                                       "complete": complete, "reused": s.pairs_reused, "rounds": level.index + 1}
        self.say(f"intersections (level {level.index}): {len(inter.items)} reachable pairs over "
                 f"{len(level.placements)} placements" + ("" if complete else
                                                          f", {s.pairs_examined} of {s.pairs_planned} pairs so far"))
        if self.deadline.expired():
            return
        direct = self.settings.planner == "direct"
        if s.stopped_early:  # complete: the sampler stops early only when it has examined start and goal
            level.proof = f"direct: {s.stopped_early}" if direct else s.stopped_early
            return
        if direct:
            level.candidates = direct_candidates(self, inter)
            if level.candidates:
                level.task = "direct"
            elif complete:
                level.proof = ("direct: no grasp is reachable at the start placement"
                               if not any(i.placement_id == inter.start_placement for i in inter.items) else
                               "direct: no reachable grasp at the start can be lifted there and set down at the goal")
            return
        if not any(i.liftable and i.placement_id == inter.goal_placement for i in inter.items):
            if complete:
                level.proof = "no high-quality grasp is reachable and liftable at the goal placement"
            return
        self.activity = f"building the task MDP (level {level.index})"
        kind = "mtg" if self.settings.planner == "mtg" else "mdp"
        mdp_settings = self.settings.mdp or MdpSettings(shaping=CombinedShaping(
            (SlideShaping(penalty_per_rad=0.5), LiftTorqueShaping(max_holding_torque=self.scene.gripper.max_holding_torque))))
        try:
            with self.clock("task_planning"):
                task = make_task_planner(inter, self.scene.q_init, planner=kind, mdp_settings=mdp_settings,
                                         deadline=self.deadline)
                first = task.next_sequence()
        except DeadlineExceeded:  # the search loop sees the deadline and reports the open work
            return
        self.stats["mdp"] = {"states": task.mdp.n_states, "actions": task.mdp.n_actions}
        if not first.solved and not first.actions:
            # structural, before any motion was tried: over complete samples, a proof
            if complete:
                level.proof = f"{NO_SEQUENCE}: {first.reason}"
            return
        level.task = task

    @staticmethod
    def better(best: Plan | None, plan: Plan) -> Plan:
        """The plan with fewer segments, then shorter slides (joint-space path length)."""
        def key(p: Plan) -> tuple[int, float]:
            slides = sum(float(np.abs(np.diff(s.path, axis=0)).sum()) for s in p.segments if s.action is ActionKind.SLIDE)
            return len(p.segments), slides
        return plan if best is None or key(plan) < key(best) else best

    # ---- working one level
    def step(self, t0: float, level: Level) -> Plan | None:
        """Work `level` until a plan (returned), it stalls, it is dead, or the deadline."""
        if self.settings.planner == "direct":
            return step_direct(self, t0, level)
        task, inter = level.task, level.inter
        self.activity = f"the task and motion loop (level {level.index})"
        while not self.deadline.expired():
            try:
                with self.clock("task_planning"):
                    sequence = task.next_sequence()
            except DeadlineExceeded:  # value iteration over a big level ran into the deadline
                return None
            if not sequence.actions or not sequence.solved:
                # only after motion failures: not a proof (which failures were seen depends on the clock)
                level.dead = f"no sequence left after motion failures ({sequence.reason})"
                return None
            self.say(f"task plan {task.stats.plans} (level {level.index}): {' '.join(sequence.kinds)}")
            complete = True
            for action in sequence.actions:
                if action.id in level.refined:
                    continue
                if self.deadline.expired():
                    return None
                self.activity = f"a {action.kind.value} motion query (level {level.index})"
                with self.clock("motion"):
                    segment, impossible = refine(self, task.mdp, inter, action)
                if segment is None:
                    with self.clock("task_planning"):
                        task.report(action, False, impossible=impossible)
                    level.last_failure = f"{action.kind.value} {action.id}"
                    self.say(f"  {action.kind.value} {action.id} failed{' (impossible)' if impossible else ''}: "
                             "re-planning")
                    level.failures_in_a_row += 1
                    complete = False
                    break
                with self.clock("task_planning"):
                    task.report(action, True)
                level.failures_in_a_row = 0
                level.refined[action.id] = segment
            if complete:
                with self.clock("motion"):
                    ending = place_and_release(inter, sequence.actions[-1])
                segments = [level.refined[a.id] for a in sequence.actions] + ending
                self.stats["level"] = level.index
                return self.finish(t0, PlanStatus.SOLVED, tuple(segments), None, task)
            if level.failures_in_a_row >= self.settings.stall_failures:
                level.stalled = True
                return None
        return None

    def query_limit(self) -> float:
        """The time limit of the next motion query (s): its own limit, or what is left of the plan's."""
        return min(self.settings.motion_time_limit_s, max(self.remaining(), 1e-3))

    # ---- output
    def finish(self, t0: float, status: PlanStatus, segments: tuple[Segment, ...], reason: str | None,
               task=None) -> Plan:
        stats = dict(self.stats)
        stats["planning_time_s"] = round(time.perf_counter() - t0, 4)
        stats["stage_time_s"] = self.clock.breakdown(time.perf_counter() - t0)
        stats["motion_queries"] = self.motion_queries
        stats["task_replans"] = 0 if task is None else int(task.replans)
        stats["planner"] = self.settings.planner
        if status is not PlanStatus.SOLVED:
            segments = ()
        log.info("plan %s: %s in %.2f s%s", self.scene.name, status.value, stats["planning_time_s"],
                 f" ({reason})" if reason else "")
        return Plan(scene=self.scene.name, status=status, joint_names=self.scene.robot.planning_joints,
                    segments=segments, stats=stats, reason=reason)
